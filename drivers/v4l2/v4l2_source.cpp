#include "v4l2_source.h"

#include <dirent.h>
#include <poll.h>
#include <sys/eventfd.h>
#include <sys/mman.h>
#include <time.h>

#include <algorithm>
#include <cerrno>
#include <charconv>
#include <cstring>


#include "component_log.h"
#include "v4l2_controls.h"

namespace calibd {

namespace {

int64_t timestampNs(const v4l2_buffer &buf)
{
	if ((buf.flags & V4L2_BUF_FLAG_TIMESTAMP_MASK) == V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC)
		return int64_t(buf.timestamp.tv_sec) * 1000000000 + int64_t(buf.timestamp.tv_usec) * 1000;
	return monotonicNs();
}

std::string errnoText(int err)
{
	return std::strerror(err < 0 ? -err : err);
}

std::string capsText(uint32_t caps)
{
	static const std::pair<uint32_t, const char *> names[] = {
		{ V4L2_CAP_VIDEO_CAPTURE, "video-capture" },
		{ V4L2_CAP_VIDEO_CAPTURE_MPLANE, "video-capture-mplane" },
		{ V4L2_CAP_VIDEO_OUTPUT, "video-output" },
		{ V4L2_CAP_VIDEO_OUTPUT_MPLANE, "video-output-mplane" },
		{ V4L2_CAP_VIDEO_M2M, "m2m" },
		{ V4L2_CAP_VBI_CAPTURE, "vbi-capture" },
		{ V4L2_CAP_VBI_OUTPUT, "vbi-output" },
		{ V4L2_CAP_SDR_CAPTURE, "sdr-capture" },
		{ V4L2_CAP_META_CAPTURE, "meta-capture" },
		{ V4L2_CAP_META_OUTPUT, "meta-output" },
		{ V4L2_CAP_TOUCH, "touch" },
		{ V4L2_CAP_RADIO, "radio" },
		{ V4L2_CAP_STREAMING, "streaming" },
		{ V4L2_CAP_READWRITE, "read/write" },
	};
	std::string out;
	for (const auto &[bit, name] : names)
		if (caps & bit)
			out += (out.empty() ? "" : ", ") + std::string(name);
	return out.empty() ? "nothing" : out;
}

std::vector<std::string> videoNodes()
{
	std::vector<std::string> nodes;
	if (DIR *d = ::opendir("/dev")) {
		while (dirent *e = ::readdir(d))
			if (std::strncmp(e->d_name, "video", 5) == 0)
				nodes.push_back(std::string("/dev/") + e->d_name);
		::closedir(d);
	}
	// /dev/video2 before /dev/video10.
	std::sort(nodes.begin(), nodes.end(), [](const std::string &a, const std::string &b) {
		return a.size() != b.size() ? a.size() < b.size() : a < b;
	});
	return nodes;
}

} // namespace

std::unique_ptr<FrameSource> V4l2Source::create(const std::string &rest, std::string *error)
{
	std::optional<V4l2Options> options = V4l2Options::parse(rest, error);
	if (!options)
		return nullptr;
	return std::make_unique<V4l2Source>(std::move(*options));
}

V4l2Source::V4l2Source(V4l2Options options) : options_(std::move(options))
{
	frame_.name.reserve(32);
}

V4l2Source::~V4l2Source()
{
	close();
}

int V4l2Source::fail(int err, const std::string &message)
{
	// The caller (the source supervisor) logs it, once, where it handles it.
	lastError_ = message;
	return err < 0 ? err : -err;
}

void V4l2Source::setExpectedIdentity(const SourceIdentity &identity)
{
	expected_ = identity;
	haveExpected_ = true;
}

int V4l2Source::openNode(const std::string &path, V4l2Caps *caps)
{
	if (int r = device_.open(path); r < 0)
		return r;
	if (int r = device_.queryCaps(caps); r < 0) {
		device_.close();
		return r == -ENOTTY || r == -EINVAL ? -ENOTTY : r;
	}
	return 0;
}

int V4l2Source::resolveAndOpen()
{
	// After a first open, find the same camera again unless told to stick to the path.
	if (!haveExpected_ && options_.matchIdentity && !identity_.busInfo.empty())
		setExpectedIdentity(identity_);

	auto matches = [&](const V4l2Caps &c) {
		if (!c.canCapture() || !c.canStream())
			return false;
		if (haveExpected_ && options_.matchIdentity)
			return c.busInfo == expected_.busInfo && c.card == expected_.card &&
			       "v4l2:" + c.driver == expected_.driver;
		return c.busInfo == options_.busInfo;
	};
	const bool byIdentity = (haveExpected_ && options_.matchIdentity) || options_.busInfo.size();

	V4l2Caps caps;
	int firstErr = 0;
	if (!options_.device.empty()) {
		int r = openNode(options_.device, &caps);
		if (r == 0 && (!byIdentity || matches(caps))) {
			caps_ = caps;
			return 0;
		}
		device_.close();
		firstErr = r;
		if (!byIdentity) {
			const std::string &p = options_.device;
			if (r == -ENOENT)
				return fail(r, "v4l2 device " + p + ": no such device node");
			if (r == -ENOTTY)
				return fail(r, "v4l2 device " + p + " is not a video device");
			if (r == -EBUSY)
				return fail(r, "v4l2 device " + p + " is busy (another process holds it)");
			if (r == -EACCES)
				return fail(r, "v4l2 device " + p + ": permission denied (video group?)");
			return fail(r, "v4l2 device " + p + ": cannot open: " + errnoText(r));
		}
	}

	// Scan for the camera by bus info (and card/driver when we knew it).
	std::string seen;
	for (const std::string &node : videoNodes()) {
		if (node == options_.device)
			continue;
		V4l2Caps c;
		if (openNode(node, &c) < 0)
			continue;
		if (matches(c)) {
			if (!options_.device.empty())
				logs::v4l2().info("camera '{}' ({}) found at {} instead of {}", c.card, c.busInfo,
					          node, options_.device);
			caps_ = c;
			return 0;
		}
		device_.close();
		seen += (seen.empty() ? "" : ", ") + node + " ('" + c.card + "' " + c.busInfo + ")";
	}
	const std::string want = haveExpected_ && options_.matchIdentity
					 ? "camera '" + expected_.card + "' at " + expected_.busInfo
					 : "capture device with bus info " + options_.busInfo;
	return fail(firstErr ? firstErr : -ENODEV,
		    "v4l2: " + want + " not found (video nodes: " + (seen.empty() ? "none" : seen) + ")");
}

int V4l2Source::open()
{
	if (device_.isOpen())
		return 0;
	lastError_.clear();
	if (int r = resolveAndOpen(); r < 0)
		return r;

	const std::string node = device_.path();
	const std::string who = "v4l2 device " + node + " ('" + caps_.card + "', driver " + caps_.driver + ")";
	if (!caps_.canCapture()) {
		const int r = fail(-ENOTSUP, who + (caps_.canCaptureMplane()
							     ? " offers only the multi-planar capture API, which "
							       "calibd does not support"
							     : " cannot capture video; it offers: " +
								       capsText(caps_.deviceCaps)));
		device_.close();
		return r;
	}
	if (!caps_.canStream()) {
		const int r = fail(-ENOTSUP, who + " does not support streaming I/O (offers: " +
						     capsText(caps_.deviceCaps) + ")");
		device_.close();
		return r;
	}

	identity_ = {};
	identity_.driver = "v4l2:" + caps_.driver;
	identity_.card = caps_.card;
	identity_.busInfo = caps_.busInfo;
	V4l2Device::usbIdentity(node, &identity_.vendorProduct, &identity_.serial);

	if (int r = configureFormat(); r < 0) {
		device_.close();
		return r;
	}
	logs::v4l2().info("opened {}", describe());
	return 0;
}

int V4l2Source::configureFormat()
{
	const std::string who = "v4l2 device " + device_.path() + " ('" + caps_.card + "')";
	if (int r = device_.enumFormats(&offered_); r < 0)
		return fail(r, who + ": cannot list formats: " + errnoText(r));
	v4l2_pix_format current {};
	device_.getFormat(&current);

	std::string why;
	std::optional<FormatChoice> choice =
		selectFormat(offered_, options_.format, &why, current.width, current.height);
	if (!choice)
		return fail(-EINVAL, who + ": " + why);

	v4l2_pix_format pix {};
	pix.width = choice->width;
	pix.height = choice->height;
	pix.pixelformat = choice->fourcc;
	pix.field = V4L2_FIELD_NONE;
	if (int r = device_.setFormat(&pix); r < 0) {
		if (r == -EBUSY)
			return fail(r, who + " is busy: another process is streaming from it");
		return fail(r, who + ": setting " + fourccToString(choice->fourcc) + " " +
				       std::to_string(choice->width) + "x" + std::to_string(choice->height) +
				       " failed: " + errnoText(r));
	}
	if (pix.pixelformat != choice->fourcc || pix.width != choice->width || pix.height != choice->height)
		return fail(-EINVAL, who + ": asked for " + fourccToString(choice->fourcc) + " " +
					     std::to_string(choice->width) + "x" + std::to_string(choice->height) +
					     ", device set " + fourccToString(pix.pixelformat) + " " +
					     std::to_string(pix.width) + "x" + std::to_string(pix.height) +
					     "; device offers: " + describeOffered(offered_));
	fourcc_ = pix.pixelformat;
	width_ = pix.width;
	height_ = pix.height;
	bytesPerLine_ = pix.bytesperline ? pix.bytesperline
					 : (fourcc_ == kFourccYuyv ? 2 * width_ : width_);
	if (fourcc_ == kFourccYuyv && bytesPerLine_ < 2 * width_)
		return fail(-EINVAL, who + ": YUYV line of " + std::to_string(bytesPerLine_) + " bytes is too short");
	if ((fourcc_ == kFourccGrey || fourcc_ == kFourccNv12) && bytesPerLine_ < width_)
		return fail(-EINVAL, who + ": line of " + std::to_string(bytesPerLine_) + " bytes is too short");

	fps_ = 0.0;
	if (choice->fps > 0) {
		double actual = 0.0;
		int r = device_.setFrameRate(choice->fps, &actual);
		if (r == -ENOTSUP || r == -ENOTTY)
			logs::v4l2().warn("{} cannot set the frame rate; keeping its own", who);
		else if (r < 0)
			logs::v4l2().warn("{}: setting {} fps failed: {}", who, choice->fps, errnoText(r));
	}
	device_.getFrameRate(&fps_);

	// Conversion target, allocated once per configuration (never per frame); the
	// MJPEG decode thread has its own.
	if (fourcc_ == kFourccYuyv)
		grey_.assign(size_t(width_) * height_, 0);
	else
		grey_.clear();
	return 0;
}

void V4l2Source::setControls(const std::map<std::string, std::string> &controls)
{
	{
		std::lock_guard lock(mutex_);
		for (const auto &[k, v] : controls)
			options_.controls[normalizeControlName(k)] = v;
	}
	if (device_.isOpen())
		applyControls();
}

void V4l2Source::applyControls()
{
	std::map<std::string, std::string> wanted;
	{
		std::lock_guard lock(mutex_);
		wanted = options_.controls;
	}
	std::map<std::string, std::string> values =
		applyV4l2Controls(device_, wanted, "v4l2 device " + device_.path() + " ('" + caps_.card + "')");
	std::lock_guard lock(mutex_);
	controlValues_ = std::move(values);
}

int V4l2Source::allocateBuffers()
{
	const std::string who = "v4l2 device " + device_.path() + " ('" + caps_.card + "')";
	const uint32_t asked = options_.buffers ? options_.buffers : defaultBufferCount(fps_);
	uint32_t count = asked;
	if (int r = device_.requestBuffers(&count); r < 0) {
		if (r == -EBUSY)
			return fail(r, who + " is busy: another process is streaming from it");
		return fail(r, who + ": REQBUFS failed: " + errnoText(r));
	}
	if (count < 2) {
		releaseBuffers();
		return fail(-ENOMEM, who + ": device granted only " + std::to_string(count) + " buffer(s)");
	}
	if (count < asked)
		logs::v4l2().warn("{} granted {} buffers (asked for {})", who, count, asked);
	buffers_.assign(count, {});
	for (uint32_t i = 0; i < count; ++i) {
		v4l2_buffer buf {};
		if (int r = device_.queryBuffer(i, &buf); r < 0) {
			releaseBuffers();
			return fail(r, who + ": QUERYBUF failed: " + errnoText(r));
		}
		void *p = ::mmap(nullptr, buf.length, PROT_READ | PROT_WRITE, MAP_SHARED, device_.fd(), buf.m.offset);
		if (p == MAP_FAILED) {
			const int err = -errno;
			releaseBuffers();
			return fail(err, who + ": mmap failed: " + errnoText(err));
		}
		buffers_[i] = { p, buf.length };
	}
	for (uint32_t i = 0; i < count; ++i) {
		if (int r = device_.queueBuffer(i); r < 0) {
			releaseBuffers();
			return fail(r, who + ": QBUF failed: " + errnoText(r));
		}
	}
	return 0;
}

void V4l2Source::releaseBuffers()
{
	for (Buffer &b : buffers_)
		if (b.data)
			::munmap(b.data, b.length);
	buffers_.clear();
	if (device_.isOpen()) {
		uint32_t zero = 0;
		device_.requestBuffers(&zero); // fails with ENODEV after an unplug; nothing to do then
	}
}

int V4l2Source::start(FrameCallback onFrame, EventCallback onEvent)
{
	if (thread_.joinable())
		return fail(-EBUSY, "v4l2: " + describe() + " is already started");
	if (!device_.isOpen())
		return fail(-EBADF, "v4l2: start() before open()");
	lastError_.clear();
	applyControls();
	if (int r = allocateBuffers(); r < 0)
		return r;
	const int efd = ::eventfd(0, EFD_CLOEXEC | EFD_NONBLOCK);
	if (efd < 0) {
		const int err = -errno;
		releaseBuffers();
		return fail(err, "v4l2: eventfd failed: " + errnoText(err));
	}
	wakeFd_.reset(efd);
	if (int r = device_.streamOn(); r < 0) {
		releaseBuffers();
		if (r == -EBUSY)
			return fail(r, "v4l2 device " + device_.path() + " is busy: another process is streaming");
		return fail(r, "v4l2 device " + device_.path() + ": STREAMON failed: " + errnoText(r));
	}
	frames_ = errorFrames_ = gaps_ = stalls_ = 0;
	deviceGaps_ = starvedGaps_ = 0;
	accounting_.reset(uint32_t(buffers_.size()));
	emptyMin_ = accounting_.emptyMin();
	handlingNsTotal_ = handlingNsMax_ = handled_ = 0;
	onEvent_ = std::move(onEvent);
	if (isMjpeg()) {
		// Slots as large as the largest V4L2 buffer: any frame the driver fills fits.
		size_t capacity = 0;
		for (const Buffer &b : buffers_)
			capacity = std::max(capacity, b.length);
		if (int r = mjpeg_.start(width_, height_, capacity, std::move(onFrame), device_.path()); r < 0) {
			device_.streamOff();
			releaseBuffers();
			wakeFd_.reset();
			return fail(r, "v4l2 device " + device_.path() + ": cannot start the MJPEG decode thread: " +
					       errnoText(r));
		}
		onFrame_ = nullptr;
	} else {
		onFrame_ = std::move(onFrame);
	}
	running_ = true;
	thread_ = std::thread([this] { captureLoop(); });
	return 0;
}

void V4l2Source::stop()
{
	if (thread_.joinable()) {
		running_ = false;
		const uint64_t one = 1;
		if (::write(wakeFd_.get(), &one, sizeof(one)) < 0)
			logs::v4l2().debug("waking the capture thread failed: {}", errnoText(errno));
		thread_.join();
		// After the capture thread: nothing pushes any more. The decode thread owns
		// its copies, so it may finish a callback while the buffers go.
		mjpeg_.stop();
		device_.streamOff(); // ENODEV after an unplug
		releaseBuffers();
		wakeFd_.reset();
		const V4l2Counters c = v4l2Counters();
		logs::v4l2().info("{} stopped: {} frames delivered, {} sequence gaps ({} the device's, {} starved "
			          "of buffers), {} error, {} corrupt, {} replaced before decoding",
			          device_.path(), c.frames, c.sequenceGaps, c.deviceGaps, c.starvedGaps, c.errorFrames,
			          c.corruptFrames, c.replacedFrames);
	}
	running_ = false;
}

void V4l2Source::close()
{
	stop();
	device_.close();
}

void V4l2Source::emit(Event e, const std::string &message)
{
	// Reported, not logged: whoever handles the event logs it.
	if (onEvent_)
		onEvent_(e, message);
}

bool V4l2Source::isMjpeg() const
{
	return fourcc_ == kFourccMjpeg || fourcc_ == kFourccJpeg;
}

bool V4l2Source::deliver(const v4l2_buffer &buf)
{
	const Buffer &b = buffers_[buf.index];
	const size_t used = buf.bytesused ? std::min<size_t>(buf.bytesused, b.length) : b.length;
	const uint8_t *data = static_cast<const uint8_t *>(b.data);
	const int h = static_cast<int>(height_), w = static_cast<int>(width_);

	if (const size_t need = minimumFrameBytes(fourcc_, bytesPerLine_, height_); used < need) {
		if (errorFrames_.fetch_add(1) == 0)
			logs::v4l2().warn("{}: short frame ({} of {} bytes) skipped", device_.path(), used, need);
		return false;
	}
	switch (fourcc_) {
	case kFourccGrey:
	case kFourccNv12: // the Y plane comes first: a zero-copy view
		frame_.grey = cv::Mat(h, w, CV_8UC1, const_cast<uint8_t *>(data), bytesPerLine_);
		break;
	case kFourccYuyv:
		yuyvToGrey(data, bytesPerLine_, width_, height_, grey_.data());
		frame_.grey = cv::Mat(h, w, CV_8UC1, grey_.data(), width_);
		break;
	case kFourccMjpeg:
	case kFourccJpeg:
		// Copy and hand over; the decode thread decodes, counts corrupt frames and
		// calls the callback.
		mjpeg_.push(data, used, buf.sequence, timestampNs(buf));
		return true;
	default:
		return false;
	}
	frame_.sequence = buf.sequence;
	frame_.timestampNs = timestampNs(buf);
	frame_.format = *pixelFormatFor(fourcc_);
	char name[32] = "seq:";
	const auto res = std::to_chars(name + 4, name + sizeof(name), buf.sequence);
	frame_.name.assign(name, res.ptr);
	if (onFrame_)
		onFrame_(frame_);
	frames_.fetch_add(1);
	return true;
}

void V4l2Source::captureLoop()
{
	const int64_t periodNs = fps_ > 0 ? int64_t(1e9 / fps_) : 0;
	const int64_t stallNs = std::max<int64_t>(int64_t(options_.stallMs) * 1000000, 5 * periodNs);
	int64_t lastFrameNs = monotonicNs();
	bool stalled = false;
	bool first = true;
	pollfd fds[2] = { { device_.fd(), POLLIN | POLLPRI, 0 }, { wakeFd_.get(), POLLIN, 0 } };

	while (running_) {
		const int pr = ::poll(fds, 2, 100);
		if (pr < 0) {
			if (errno == EINTR)
				continue;
			emit(Event::Error, device_.path() + ": poll failed: " + errnoText(errno));
			break;
		}
		if (fds[1].revents)
			break;
		if (pr == 0 || !(fds[0].revents & (POLLIN | POLLERR | POLLHUP | POLLNVAL))) {
			if (!stalled && monotonicNs() - lastFrameNs > stallNs) {
				stalled = true;
				stalls_.fetch_add(1);
				emit(Event::Stall, device_.path() + ": no frame for " +
							   std::to_string((monotonicNs() - lastFrameNs) / 1000000) + " ms");
			}
			continue;
		}
		v4l2_buffer buf {};
		const Dequeued d = dequeue(fds[0].revents, &buf);
		if (d == Dequeued::Again)
			continue;
		if (d == Dequeued::Stop)
			break;
		lastFrameNs = monotonicNs();
		stalled = false;
		if (!handleBuffer(buf, lastFrameNs, &first))
			break;
	}
	running_ = false;
}

V4l2Source::Dequeued V4l2Source::dequeue(short revents, v4l2_buffer *buf)
{
	const int r = device_.dequeueBuffer(buf);
	if (r == -EAGAIN) {
		if (!(revents & (POLLERR | POLLHUP | POLLNVAL)))
			return Dequeued::Again;
		V4l2Caps c;
		if ((revents & POLLHUP) || device_.queryCaps(&c) == -ENODEV)
			emit(Event::Disconnected, device_.path() + ": device disconnected");
		else
			emit(Event::Error, device_.path() + ": the device reports an error");
		return Dequeued::Stop;
	}
	if (r == -ENODEV) {
		emit(Event::Disconnected, device_.path() + ": device disconnected");
		return Dequeued::Stop;
	}
	if (r < 0) {
		emit(Event::Error, device_.path() + ": DQBUF failed: " + errnoText(r));
		return Dequeued::Stop;
	}
	if (buf->index >= buffers_.size()) {
		emit(Event::Error, device_.path() + ": driver returned buffer " + std::to_string(buf->index));
		return Dequeued::Stop;
	}
	return Dequeued::Buffer;
}

bool V4l2Source::handleBuffer(const v4l2_buffer &buf, int64_t dequeuedNs, bool *first)
{
	const uint32_t gap = accounting_.dequeued(buf.index, buf.sequence);
	if (*first) {
		*first = false; // the first frame after STREAMON is often garbage
	} else {
		gaps_.fetch_add(gap);
		if (buf.flags & V4L2_BUF_FLAG_ERROR)
			errorFrames_.fetch_add(1);
		else
			deliver(buf);
	}
	if (!requeue(buf.index))
		return false;
	const uint64_t spent = static_cast<uint64_t>(monotonicNs() - dequeuedNs);
	handlingNsTotal_.fetch_add(spent);
	if (spent > handlingNsMax_)
		handlingNsMax_ = spent;
	handled_.fetch_add(1);
	return true;
}

bool V4l2Source::requeue(uint32_t index)
{
	const BufferAccounting::Settled s = accounting_.beforeQueue(index, emptyBuffers(index));
	deviceGaps_.fetch_add(s.deviceGaps);
	starvedGaps_.fetch_add(s.starvedGaps);
	emptyMin_ = accounting_.emptyMin();
	if (int q = device_.queueBuffer(index); q < 0) {
		if (q == -ENODEV)
			emit(Event::Disconnected, device_.path() + ": device disconnected");
		else
			emit(Event::Error, device_.path() + ": QBUF failed: " + errnoText(q));
		return false;
	}
	return true;
}

uint32_t V4l2Source::emptyBuffers(uint32_t held) const
{
	uint32_t empty = 0;
	for (uint32_t i = 0; i < buffers_.size(); ++i) {
		if (i == held)
			continue;
		v4l2_buffer b {};
		if (device_.queryBuffer(i, &b) < 0)
			return accounting_.inDriver(); // no flags: every queued buffer counts (buffer_accounting.h)
		if ((b.flags & V4L2_BUF_FLAG_QUEUED) && !(b.flags & V4L2_BUF_FLAG_DONE))
			++empty;
	}
	return empty;
}

SourceIdentity V4l2Source::identity() const
{
	return identity_;
}

std::string V4l2Source::devicePath() const
{
	return device_.path();
}

std::string V4l2Source::describe() const
{
	std::string d = "v4l2:" + (device_.path().empty() ? options_.device : device_.path());
	if (!identity_.card.empty())
		d += " ('" + identity_.card + "' " + identity_.busInfo + ")";
	if (fourcc_) {
		d += " " + fourccToString(fourcc_) + " " + std::to_string(width_) + "x" + std::to_string(height_);
		if (fps_ > 0) {
			char buf[32];
			std::snprintf(buf, sizeof(buf), " @%.2f fps", fps_);
			d += buf;
		}
	}
	return d;
}

std::map<std::string, std::string> V4l2Source::provenance() const
{
	namespace key = provenance_key;
	std::map<std::string, std::string> p;
	p[key::kDevice] = device_.path();
	p[key::kFormat] = fourccToString(fourcc_);
	p[key::kWidth] = std::to_string(width_);
	p[key::kHeight] = std::to_string(height_);
	char buf[32];
	std::snprintf(buf, sizeof(buf), "%.3f", fps_);
	p[key::kFps] = buf;
	std::lock_guard lock(mutex_);
	for (const auto &[k, v] : controlValues_)
		p[std::string(key::kControlPrefix) + k] = v;
	return p;
}

V4l2Counters V4l2Source::v4l2Counters() const
{
	V4l2Counters c;
	// The decode thread's figures are those of the last MJPEG session.
	const MjpegDecodeThread::Stats m = isMjpeg() ? mjpeg_.stats() : MjpegDecodeThread::Stats {};
	c.frames = frames_ + m.delivered;
	c.errorFrames = errorFrames_;
	c.corruptFrames = m.corrupt;
	c.replacedFrames = m.replaced;
	c.sequenceGaps = gaps_;
	c.deviceGaps = deviceGaps_;
	c.starvedGaps = starvedGaps_;
	c.emptyBuffersMin = emptyMin_;
	c.stalls = stalls_;
	c.handlingNsTotal = handlingNsTotal_;
	c.handlingNsMax = handlingNsMax_;
	c.handled = handled_;
	c.decodeNsTotal = m.decodeNsTotal;
	c.decodeNsMax = m.decodeNsMax;
	c.decoded = m.decoded;
	return c;
}

std::map<std::string, uint64_t> V4l2Source::counters() const
{
	const V4l2Counters c = v4l2Counters();
	std::map<std::string, uint64_t> m = {
		{ "frames", c.frames },
		{ "error_frames", c.errorFrames },
		{ "sequence_gaps", c.sequenceGaps },
		{ "device_gaps", c.deviceGaps },
		{ "starved", c.starvedGaps },
		{ "empty_buffers_min", c.emptyBuffersMin },
		{ "stalls", c.stalls },
		{ "handling_us_max", c.handlingNsMax / 1000 },
		{ "handling_us_mean", c.handled ? c.handlingNsTotal / c.handled / 1000 : 0 },
	};
	if (isMjpeg()) {
		m["corrupt_frames"] = c.corruptFrames;
		m["replaced_frames"] = c.replacedFrames;
		m["decode_us_max"] = c.decodeNsMax / 1000;
		m["decode_us_mean"] = c.decoded ? c.decodeNsTotal / c.decoded / 1000 : 0;
	}
	return m;
}

} // namespace calibd
