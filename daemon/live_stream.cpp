#include "live_stream.h"

#include <pthread.h>


#include <turbojpeg.h>

#include "component_log.h"
#include "thread_priority.h"

namespace calibd {

LiveStream::LiveStream(Options options)
	: options_(options)
{
	jpeg_ = tjInitCompress();
	if (!jpeg_)
		logs::web().error("cannot set up the JPEG encoder: {}", tjGetErrorStr2(nullptr));
	thread_ = std::thread([this] { run(); });
}

LiveStream::~LiveStream()
{
	stop();
	if (jpeg_)
		tjDestroy(jpeg_);
}

void LiveStream::stop()
{
	{
		std::lock_guard lock(mutex_);
		stopping_ = true;
	}
	changed_.notify_all();
	if (thread_.joinable())
		thread_.join();
}

void LiveStream::setCameras(const std::vector<std::pair<std::string, std::shared_ptr<Pipeline>>> &cameras)
{
	std::lock_guard lock(mutex_);
	std::map<std::string, Slot> next;
	for (const auto &[name, pipeline] : cameras) {
		Slot s;
		auto it = slots_.find(name);
		if (it != slots_.end() && it->second.pipeline == pipeline)
			s = std::move(it->second);
		s.pipeline = pipeline;
		next.emplace(name, std::move(s));
	}
	slots_ = std::move(next);
	changed_.notify_all();
}

bool LiveStream::hasCamera(const std::string &name) const
{
	std::lock_guard lock(mutex_);
	return !stopping_ && slots_.count(name) > 0;
}

uint64_t LiveStream::encodedFrames() const
{
	std::lock_guard lock(mutex_);
	return encodedFrames_;
}

LiveStream::FramePtr LiveStream::next(const std::string &camera, uint64_t after, std::chrono::milliseconds timeout)
{
	std::unique_lock lock(mutex_);
	const auto deadline = std::chrono::steady_clock::now() + timeout;
	for (;;) {
		if (stopping_)
			return nullptr;
		auto it = slots_.find(camera);
		if (it == slots_.end())
			return nullptr;
		it->second.wanted = std::chrono::steady_clock::now();
		if (it->second.frame && it->second.frame->sequence != after)
			return it->second.frame;
		// Wake at least every second so that demand stays fresh while we wait.
		const auto wake = std::min(deadline, std::chrono::steady_clock::now() + std::chrono::seconds(1));
		if (changed_.wait_until(lock, wake) == std::cv_status::timeout && std::chrono::steady_clock::now() >= deadline)
			return nullptr;
	}
}

// The cameras someone watches, whose last encode is at least one frame interval
// old and whose pipeline has processed a frame since. Under the lock.
std::vector<LiveStream::Work> LiveStream::due(std::chrono::steady_clock::time_point now)
{
	const auto interval = std::chrono::microseconds(1000000 / std::max(1, options_.fps));
	std::vector<Work> work;
	for (auto &[name, s] : slots_) {
		if (!s.pipeline || now - s.wanted > options_.idleAfter || now - s.encoded < interval)
			continue;
		work.push_back({ name, s.pipeline, s.frame ? s.frame->sequence : 0 });
	}
	return work;
}

void LiveStream::run()
{
	pthread_setname_np(pthread_self(), "calibd-live");
	lowerThisThreadPriority(); // JPEG encoding waits behind the capture threads
	std::unique_lock lock(mutex_);
	while (!stopping_) {
		changed_.wait_for(lock, options_.poll, [this] { return stopping_; });
		if (stopping_)
			break;
		const auto now = std::chrono::steady_clock::now();
		for (Work &w : due(now)) {
			auto hint = slots_[w.name].processedHint;
			lock.unlock();
			// A cheap look first: the picture is drawn and encoded only for a new frame.
			const uint64_t processed = w.pipeline->counters().frames.processed;
			FramePtr frame = processed != hint ? encode(*w.pipeline, w.sequence) : nullptr;
			lock.lock();
			auto it = slots_.find(w.name);
			if (it == slots_.end() || it->second.pipeline != w.pipeline)
				continue; // the camera went away meanwhile
			it->second.processedHint = processed;
			if (frame) {
				it->second.frame = std::move(frame);
				it->second.encoded = now;
				encodedFrames_++;
				changed_.notify_all();
			}
		}
	}
}

LiveStream::FramePtr LiveStream::encode(const Pipeline &pipeline, uint64_t lastSequence)
{
	if (!jpeg_)
		return nullptr;
	auto f = std::make_shared<Frame>();
	const std::optional<cv::Mat> bgr = pipeline.liveImage(options_.maxWidth, &f->sequence, &f->timestampNs);
	if (!bgr || bgr->empty() || bgr->type() != CV_8UC3 || f->sequence == lastSequence)
		return nullptr;
	unsigned char *out = nullptr;
	unsigned long size = 0;
	const int rc = tjCompress2(static_cast<tjhandle>(jpeg_), bgr->data, bgr->cols, int(bgr->step), bgr->rows, TJPF_BGR,
				   &out, &size, TJSAMP_420, options_.quality, TJFLAG_FASTDCT);
	if (rc == 0 && out)
		f->jpeg.assign(reinterpret_cast<const char *>(out), size);
	tjFree(out);
	if (rc != 0) {
		logs::web().warn("JPEG encoding failed: {}", tjGetErrorStr2(static_cast<tjhandle>(jpeg_)));
		return nullptr;
	}
	f->width = bgr->cols;
	f->height = bgr->rows;
	f->encodedNs = monotonicNs();
	return f;
}

} // namespace calibd
