#include "libcamera_source.h"

#include "component_log.h"
#include "uri_query.h"

#include <sys/mman.h>

#include <algorithm>
#include <cerrno>
#include <charconv>
#include <chrono>
#include <cstdlib>
#include <cstring>

#include <libcamera/libcamera.h>
#include <opencv2/imgproc.hpp>

namespace calibd {

namespace {

// One CameraManager per process, shared by every libcamera source and stopped
// when the last one lets go.
std::mutex managerMutex;
std::weak_ptr<libcamera::CameraManager> managerWeak;

std::shared_ptr<libcamera::CameraManager> acquireManager(std::string *error)
{
	std::lock_guard lock(managerMutex);
	if (auto m = managerWeak.lock())
		return m;
	// libcamera logs at INFO to stderr by default; keep a user's choice.
	::setenv("LIBCAMERA_LOG_LEVELS", "*:WARN", 0);
	auto owned = std::make_unique<libcamera::CameraManager>();
	if (int r = owned->start(); r < 0) {
		if (error)
			*error = std::string("libcamera: camera manager did not start: ") + std::strerror(-r);
		return nullptr;
	}
	std::shared_ptr<libcamera::CameraManager> m(owned.release(), [](libcamera::CameraManager *cm) {
		cm->stop();
		std::unique_ptr<libcamera::CameraManager> destroy(cm);
	});
	managerWeak = m;
	return m;
}

bool parseUnsigned(const std::string &s, unsigned max, unsigned *out)
{
	unsigned v = 0;
	const auto [p, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
	if (s.empty() || ec != std::errc() || p != s.data() + s.size() || v > max)
		return false;
	*out = v;
	return true;
}

std::string listText(const std::vector<std::shared_ptr<libcamera::Camera>> &cams)
{
	if (cams.empty())
		return "none";
	std::string out;
	for (size_t i = 0; i < cams.size(); ++i)
		out += (i ? ", " : "") + std::string("[") + std::to_string(i) + "] '" + cams[i]->id() + "'";
	return out;
}

bool supported(const libcamera::PixelFormat &f)
{
	using namespace libcamera;
	return f == formats::BGR888 || f == formats::RGB888 || f == formats::YUYV || f == formats::NV12 ||
	       f == formats::R8;
}

} // namespace

std::optional<LibcameraOptions> LibcameraOptions::parse(const std::string &rest, std::string *error)
{
	auto fail = [&](const std::string &why) -> std::optional<LibcameraOptions> {
		if (error)
			*error = "libcamera source '" + rest + "': " + why;
		return std::nullopt;
	};
	LibcameraOptions o;
	std::vector<std::pair<std::string, std::string>> items;
	std::string why;
	const bool parsed = splitUri(rest, &o.camera, &items, &why);
	if (o.camera.empty())
		return fail("no camera (want an id or an index, e.g. libcamera:0)");
	if (!parsed)
		return fail(why);
	for (const auto &[key, value] : items) {
		if (key == "width") {
			if (!parseUnsigned(value, 16384, &o.width) || !o.width)
				return fail("width '" + value + "' is not a size in 1..16384");
		} else if (key == "height") {
			if (!parseUnsigned(value, 16384, &o.height) || !o.height)
				return fail("height '" + value + "' is not a size in 1..16384");
		} else if (key == "format") {
			if (!supported(libcamera::PixelFormat::fromString(value)))
				return fail("format '" + value + "' is not one of BGR888, RGB888, YUYV, NV12, R8");
			o.format = value;
		} else if (key == "role") {
			if (value != "viewfinder" && value != "video")
				return fail("role '" + value + "' is neither 'viewfinder' nor 'video'");
			o.videoRole = value == "video";
		} else if (key == "stall_ms") {
			if (!parseUnsigned(value, 600000, &o.stallMs) || o.stallMs < 10)
				return fail("stall_ms '" + value + "' is not in 10..600000");
		} else {
			return fail("unknown query key '" + key + "' (width, height, format, role, stall_ms)");
		}
	}
	if ((o.width == 0) != (o.height == 0))
		return fail("give both width and height, or neither");
	return o;
}

std::unique_ptr<FrameSource> LibcameraSource::create(const std::string &rest, std::string *error)
{
	std::optional<LibcameraOptions> o = LibcameraOptions::parse(rest, error);
	if (!o)
		return nullptr;
	return std::make_unique<LibcameraSource>(std::move(*o));
}

std::vector<std::string> LibcameraSource::listCameras(std::string *error)
{
	std::vector<std::string> ids;
	if (auto m = acquireManager(error))
		for (const auto &c : m->cameras())
			ids.push_back(c->id());
	return ids;
}

LibcameraSource::LibcameraSource(LibcameraOptions options) : options_(std::move(options))
{
	frame_.name.reserve(32);
}

LibcameraSource::~LibcameraSource()
{
	close();
}

int LibcameraSource::fail(int err, const std::string &message)
{
	// The caller (the source supervisor) logs it, once, where it handles it.
	lastError_ = message;
	return err < 0 ? err : -err;
}

int LibcameraSource::open()
{
	if (camera_)
		return 0;
	lastError_.clear();
	if (int r = findCamera(); r < 0)
		return r;
	auto bail = [&](int r) {
		close();
		return r;
	};
	if (int r = camera_->acquire(); r < 0)
		return bail(fail(r, "libcamera: camera '" + camera_->id() + "' is busy (" + std::strerror(-r) + ")"));
	acquired_ = true;
	if (int r = configureStream(); r < 0)
		return bail(r);
	takeStreamFormat(config_->at(0));

	allocator_ = std::make_unique<libcamera::FrameBufferAllocator>(camera_);
	if (int r = allocator_->allocate(stream_); r < 0)
		return bail(fail(r, "libcamera: allocating buffers for '" + camera_->id() + "' failed: " +
					    std::strerror(-r)));
	if (int r = mapBuffers(); r < 0)
		return bail(r);
	manager_->cameraRemoved.connect(this, &LibcameraSource::cameraRemoved);
	logs::libcamera().info("opened {}", describe());
	return 0;
}

int LibcameraSource::findCamera()
{
	std::string why;
	manager_ = acquireManager(&why);
	if (!manager_)
		return fail(-ENODEV, why);
	std::shared_ptr<libcamera::Camera> cam = manager_->get(options_.camera);
	if (!cam) {
		// Camera references must be gone before the manager can stop.
		std::vector<std::shared_ptr<libcamera::Camera>> cams = manager_->cameras();
		unsigned index = 0;
		if (parseUnsigned(options_.camera, 1000, &index) && index < cams.size())
			cam = cams[index];
		if (!cam) {
			const std::string known = listText(cams);
			cams.clear();
			manager_.reset();
			return fail(-ENODEV, "libcamera: no camera '" + options_.camera + "'; cameras there are: " + known);
		}
	}
	camera_ = std::move(cam);
	return 0;
}

int LibcameraSource::configureStream()
{
	config_ = camera_->generateConfiguration(
		{ options_.videoRole ? libcamera::StreamRole::VideoRecording : libcamera::StreamRole::Viewfinder });
	if (!config_ || config_->size() != 1)
		return fail(-EINVAL, "libcamera: camera '" + camera_->id() + "' gave no configuration");
	libcamera::StreamConfiguration &sc = config_->at(0);
	const auto offered = sc.formats().pixelformats();
	auto offeredText = [&] {
		std::string out;
		for (const auto &pf : offered) {
			out += (out.empty() ? "" : "; ") + pf.toString() + " " + sc.formats().range(pf).toString();
		}
		return out.empty() ? std::string("nothing") : out;
	};
	if (!options_.format.empty()) {
		sc.pixelFormat = libcamera::PixelFormat::fromString(options_.format);
		if (std::find(offered.begin(), offered.end(), sc.pixelFormat) == offered.end())
			return fail(-EINVAL, "libcamera: camera '" + camera_->id() + "' does not offer " +
						     options_.format + "; it offers: " + offeredText());
	} else if (!supported(sc.pixelFormat)) {
		for (const auto &pf : offered)
			if (supported(pf)) {
				sc.pixelFormat = pf;
				break;
			}
	}
	if (options_.width)
		sc.size = libcamera::Size(options_.width, options_.height);
	const libcamera::PixelFormat askedFormat = sc.pixelFormat;
	const libcamera::Size askedSize = sc.size;
	const auto status = config_->validate();
	if (status == libcamera::CameraConfiguration::Invalid)
		return fail(-EINVAL, "libcamera: camera '" + camera_->id() + "' rejects " + askedFormat.toString() + " " +
					     askedSize.toString() + "; it offers: " + offeredText());
	if (status == libcamera::CameraConfiguration::Adjusted &&
	    ((options_.width && sc.size != askedSize) || (!options_.format.empty() && sc.pixelFormat != askedFormat)))
		return fail(-EINVAL, "libcamera: camera '" + camera_->id() + "' cannot do " + askedFormat.toString() +
					     " " + askedSize.toString() + " (would use " + sc.toString() +
					     "); it offers: " + offeredText());
	if (!supported(sc.pixelFormat))
		return fail(-EINVAL, "libcamera: camera '" + camera_->id() +
					     "' offers no format calibd converts to grey; it offers: " + offeredText());
	if (int r = camera_->configure(config_.get()); r < 0)
		return fail(r, "libcamera: configuring '" + camera_->id() + "' as " + sc.toString() +
				       " failed: " + std::strerror(-r));
	return 0;
}

void LibcameraSource::takeStreamFormat(const libcamera::StreamConfiguration &sc)
{
	stream_ = sc.stream();
	width_ = sc.size.width;
	height_ = sc.size.height;
	stride_ = sc.stride;
	fourcc_ = sc.pixelFormat.fourcc();
	formatName_ = sc.pixelFormat.toString();
	using namespace libcamera;
	frameFormat_ = sc.pixelFormat == formats::BGR888   ? calibd::PixelFormat::BGR888
		       : sc.pixelFormat == formats::RGB888 ? calibd::PixelFormat::RGB888
		       : sc.pixelFormat == formats::YUYV   ? calibd::PixelFormat::YUYV
		       : sc.pixelFormat == formats::NV12   ? calibd::PixelFormat::NV12
							   : calibd::PixelFormat::Grey;
	grey_.create(static_cast<int>(height_), static_cast<int>(width_), CV_8UC1);
}

int LibcameraSource::mapBuffers()
{
	for (const auto &buffer : allocator_->buffers(stream_)) {
		std::vector<PlaneView> views;
		std::map<int, const uint8_t *> bases; // planes of one buffer often share a dmabuf
		for (const libcamera::FrameBuffer::Plane &plane : buffer->planes()) {
			const int fd = plane.fd.get();
			const off_t fdLength = ::lseek(fd, 0, SEEK_END);
			if (plane.offset == libcamera::FrameBuffer::Plane::kInvalidOffset || fdLength < 0 ||
			    static_cast<off_t>(plane.offset) + plane.length > fdLength)
				return fail(-EINVAL, "libcamera: a buffer plane lies outside its dmabuf");
			auto it = bases.find(fd);
			if (it == bases.end()) {
				void *addr = ::mmap(nullptr, fdLength, PROT_READ, MAP_SHARED, fd, 0);
				if (addr == MAP_FAILED) {
					const int err = errno;
					return fail(-err, std::string("libcamera: mmap failed: ") + std::strerror(err));
				}
				mappings_.push_back({ addr, static_cast<size_t>(fdLength) });
				it = bases.emplace(fd, static_cast<const uint8_t *>(addr)).first;
			}
			views.push_back({ it->second + plane.offset, plane.length });
		}
		planes_[buffer.get()] = std::move(views);
	}
	return 0;
}

void LibcameraSource::unmapBuffers()
{
	for (const Mapping &m : mappings_)
		::munmap(m.addr, m.length);
	mappings_.clear();
	planes_.clear();
}

int LibcameraSource::start(FrameCallback onFrame, EventCallback onEvent)
{
	if (!camera_)
		return fail(-EBADF, "libcamera: start() before open()");
	if (streaming_)
		return fail(-EBUSY, "libcamera: " + describe() + " is already started");
	lastError_.clear();
	requests_.clear();
	for (const auto &buffer : allocator_->buffers(stream_)) {
		std::unique_ptr<libcamera::Request> req = camera_->createRequest();
		if (!req || req->addBuffer(stream_, buffer.get()) < 0)
			return fail(-ENOMEM, "libcamera: cannot create a request for '" + camera_->id() + "'");
		requests_.push_back(std::move(req));
	}
	completed_.clear();
	completed_.reserve(requests_.size() + 1);
	work_.clear();
	work_.reserve(requests_.size() + 1);
	quit_ = false;
	frames_ = errorFrames_ = 0;
	onFrame_ = std::move(onFrame);
	onEvent_ = std::move(onEvent);

	camera_->requestCompleted.connect(this, &LibcameraSource::requestComplete);
	if (int r = camera_->start(); r < 0) {
		camera_->requestCompleted.disconnect(this);
		return fail(r, "libcamera: starting '" + camera_->id() + "' failed: " + std::strerror(-r));
	}
	streaming_ = true;
	worker_ = std::thread([this] { workLoop(); });
	for (auto &req : requests_) {
		if (int r = camera_->queueRequest(req.get()); r < 0) {
			stop();
			return fail(r, "libcamera: queueing a request failed: " + std::string(std::strerror(-r)));
		}
	}
	return 0;
}

void LibcameraSource::requestComplete(libcamera::Request *request)
{
	// libcamera's thread: hand over and return at once.
	{
		std::lock_guard lock(mutex_);
		if (completed_.size() < completed_.capacity())
			completed_.push_back(request);
	}
	wake_.notify_one();
}

void LibcameraSource::cameraRemoved(std::shared_ptr<libcamera::Camera> camera)
{
	if (camera != camera_)
		return;
	{
		std::lock_guard lock(mutex_);
		removed_ = true;
	}
	wake_.notify_one();
}

void LibcameraSource::workLoop()
{
	auto lastFrame = std::chrono::steady_clock::now();
	bool stalled = false;
	for (;;) {
		bool removed = false;
		{
			std::unique_lock lock(mutex_);
			wake_.wait_for(lock, std::chrono::milliseconds(100),
				       [&] { return quit_ || removed_ || !completed_.empty(); });
			if (quit_)
				return;
			std::swap(work_, completed_);
			removed = removed_;
			removed_ = false;
		}
		for (libcamera::Request *req : work_) {
			process(req);
			lastFrame = std::chrono::steady_clock::now();
			stalled = false;
		}
		work_.clear();
		if (removed) {
			if (onEvent_)
				onEvent_(Event::Disconnected, "libcamera: camera '" + options_.camera + "' was removed");
			return;
		}
		if (!stalled && std::chrono::steady_clock::now() - lastFrame > std::chrono::milliseconds(options_.stallMs)) {
			stalled = true;
			if (onEvent_)
				onEvent_(Event::Stall, "libcamera: no frame for " + std::to_string(options_.stallMs) + " ms");
		}
	}
}

void LibcameraSource::process(libcamera::Request *request)
{
	if (request->status() == libcamera::Request::RequestCancelled || !streaming_)
		return;
	libcamera::FrameBuffer *buffer = request->findBuffer(stream_);
	auto it = buffer ? planes_.find(buffer) : planes_.end();
	bool ok = it != planes_.end() && buffer->metadata().status == libcamera::FrameMetadata::FrameSuccess;
	if (ok) {
		const std::vector<PlaneView> &planes = it->second;
		const int h = static_cast<int>(height_), w = static_cast<int>(width_);
		using namespace libcamera;
		const libcamera::PixelFormat pf(fourcc_);
		const size_t need = size_t(stride_) * height_;
		if (planes.empty() || planes[0].length < need) {
			ok = false;
		} else {
			uint8_t *data = const_cast<uint8_t *>(planes[0].data);
			if (pf == formats::BGR888) { // memory order R G B
				cv::cvtColor(cv::Mat(h, w, CV_8UC3, data, stride_), grey_, cv::COLOR_RGB2GRAY);
				frame_.grey = grey_;
			} else if (pf == formats::RGB888) { // memory order B G R
				cv::cvtColor(cv::Mat(h, w, CV_8UC3, data, stride_), grey_, cv::COLOR_BGR2GRAY);
				frame_.grey = grey_;
			} else if (pf == formats::YUYV) {
				cv::extractChannel(cv::Mat(h, w, CV_8UC2, data, stride_), grey_, 0);
				frame_.grey = grey_;
			} else { // NV12 (Y plane first) and R8: zero-copy views
				frame_.grey = cv::Mat(h, w, CV_8UC1, data, stride_);
			}
		}
	}
	if (ok) {
		frame_.sequence = buffer->metadata().sequence;
		frame_.timestampNs = static_cast<int64_t>(buffer->metadata().timestamp);
		frame_.format = frameFormat_;
		char name[32] = "seq:";
		const auto res = std::to_chars(name + 4, name + sizeof(name), frame_.sequence);
		frame_.name.assign(name, res.ptr);
		if (onFrame_)
			onFrame_(frame_);
		frames_.fetch_add(1);
	} else {
		errorFrames_.fetch_add(1);
	}
	if (!streaming_)
		return;
	request->reuse(libcamera::Request::ReuseBuffers);
	if (int r = camera_->queueRequest(request); r < 0 && streaming_)
		logs::libcamera().warn("re-queueing a request failed: {}", std::strerror(-r));
}

void LibcameraSource::stop()
{
	if (!streaming_ && !worker_.joinable())
		return;
	streaming_ = false;
	if (camera_)
		camera_->stop(); // completes the queued requests as cancelled
	{
		std::lock_guard lock(mutex_);
		quit_ = true;
	}
	wake_.notify_one();
	if (worker_.joinable())
		worker_.join();
	if (camera_)
		camera_->requestCompleted.disconnect(this);
	completed_.clear();
	requests_.clear();
}

void LibcameraSource::close()
{
	stop();
	if (manager_)
		manager_->cameraRemoved.disconnect(this);
	unmapBuffers();
	if (allocator_ && stream_)
		allocator_->free(stream_);
	allocator_.reset();
	config_.reset();
	stream_ = nullptr;
	if (camera_ && acquired_)
		camera_->release();
	acquired_ = false;
	camera_.reset();
	manager_.reset();
}

SourceIdentity LibcameraSource::identity() const
{
	SourceIdentity id;
	id.driver = "libcamera";
	if (camera_) {
		id.busInfo = camera_->id();
		const auto model = camera_->properties().get(libcamera::properties::Model);
		id.card = model ? *model : camera_->id();
	}
	return id;
}

std::string LibcameraSource::describe() const
{
	std::string d = "libcamera:" + (camera_ ? camera_->id() : options_.camera);
	if (width_)
		d += " " + formatName_ + " " + std::to_string(width_) + "x" + std::to_string(height_);
	return d;
}

std::map<std::string, std::string> LibcameraSource::provenance() const
{
	namespace key = provenance_key;
	std::map<std::string, std::string> p;
	p[key::kDevice] = camera_ ? camera_->id() : options_.camera;
	p[key::kFormat] = formatName_;
	p[key::kWidth] = std::to_string(width_);
	p[key::kHeight] = std::to_string(height_);
	p[key::kLibraryVersion] = libcamera::CameraManager::version();
	return p;
}

} // namespace calibd
