#include "virtual_camera.h"

#include <algorithm>
#include <chrono>

namespace calibd::testing {

namespace {

Renderer rendererFor(const CameraModel &camera, const RenderOptions &options)
{
	// A fisheye renders through its lens' rays, which reach beyond 90 degrees.
	return camera.kind == LensKind::Fisheye ? Renderer(camera.lens(), options) : Renderer(camera, options);
}

} // namespace

VirtualCamera::VirtualCamera(const CameraModel &camera, const PatternSpec &pattern, const Options &options,
			     Script script)
	: camera_(camera), pattern_(pattern), still_(rendererFor(camera, options.still)),
	  moving_(rendererFor(camera, options.moving)), texture_(still_.texture(pattern)), smearPx_(options.smearPx),
	  script_(std::move(script))
{
}

VirtualCamera::~VirtualCamera()
{
	stop();
}

int VirtualCamera::open()
{
	return 0;
}

int VirtualCamera::start(FrameCallback onFrame, EventCallback onEvent)
{
	if (thread_.joinable())
		return -EBUSY;
	stop_ = false;
	thread_ = std::thread([this, onFrame = std::move(onFrame), onEvent = std::move(onEvent)] {
		run(onFrame, onEvent);
	});
	return 0;
}

void VirtualCamera::stop()
{
	stop_ = true;
	if (thread_.joinable())
		thread_.join();
}

void VirtualCamera::close()
{
	stop();
}

void VirtualCamera::run(FrameCallback onFrame, EventCallback onEvent)
{
	const int64_t framePeriodNs = static_cast<int64_t>(1e9 / kFps + 0.5);
	while (!stop_ && !ended_) {
		Exposure e;
		if (!script_(next_, &e)) {
			ended_ = true;
			break;
		}
		const auto t0 = std::chrono::steady_clock::now();
		const RenderedView rv = render(e, 7000 + next_);
		renderNs_ += std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::steady_clock::now() - t0)
				     .count();
		Frame f;
		f.sequence = next_;
		f.timestampNs = static_cast<int64_t>(next_) * framePeriodNs; // the simulated clock
		f.format = PixelFormat::Grey;
		f.grey = rv.image;
		f.name = "sim:" + std::to_string(next_);
		onFrame(f); // blocks until the pipeline took the previous frame
		next_++;
		delivered_++;
	}
	if (ended_ && !stop_)
		onEvent(Event::EndOfStream, "the simulated operator is done");
}

RenderedView VirtualCamera::render(const Exposure &e, uint64_t seed) const
{
	const auto draw = [&](const Renderer &r, const RtCamBoard *end) {
		return texture_ ? r.renderTexture(*texture_, pattern_, e.start, seed, end)
				: r.render(pattern_, e.start, seed, end);
	};
	if (!e.moving)
		return draw(still_, nullptr);
	const std::vector<cv::Point2f> a = projectBoard(camera_, pattern_, e.start);
	const std::vector<cv::Point2f> b = projectBoard(camera_, pattern_, e.end);
	double travel = 0.0;
	for (size_t k = 0; k < a.size() && k < b.size(); k++)
		travel = std::max<double>(travel, cv::norm(a[k] - b[k]));
	// NaN (a corner the camera cannot project) counts as smeared.
	const bool smeared = !(travel <= smearPx_);
	return draw(smeared ? moving_ : still_, &e.end);
}

SourceIdentity VirtualCamera::identity() const
{
	SourceIdentity id;
	id.driver = "virtual";
	id.card = "rendered board, simulated operator";
	id.busInfo = "virtual:0";
	return id;
}

std::string VirtualCamera::describe() const
{
	return "virtual camera " + std::to_string(camera_.imageSize.width) + "x" +
	       std::to_string(camera_.imageSize.height) + " " + lensKindName(camera_.kind) + " at 30 fps (simulated clock)";
}

std::map<std::string, std::string> VirtualCamera::provenance() const
{
	namespace key = provenance_key;
	return { { key::kDevice, "virtual" },
		 { key::kFormat, "GREY" },
		 { key::kWidth, std::to_string(camera_.imageSize.width) },
		 { key::kHeight, std::to_string(camera_.imageSize.height) },
		 { key::kFps, "30" },
		 { key::kRealtime, "0" },
		 { key::kFramesDelivered, std::to_string(delivered_.load()) } };
}

} // namespace calibd::testing
