// The live path end to end: the bundled chessboard images go out through vivid's
// HDMI output, come back through its HDMI input (loop_video) and our V4L2 driver,
// and are detected and calibrated; the result must equal the offline run.

#include <fcntl.h>
#include <linux/v4l2-dv-timings.h>
#include <linux/videodev2.h>
#include <poll.h>
#include <sys/ioctl.h>
#include <sys/mman.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <cmath>
#include <condition_variable>
#include <cstring>
#include <filesystem>
#include <mutex>

#include <opencv2/imgcodecs.hpp>

#include "calibrator.h"
#include "detector.h"
#include "ktest_util.h"
#include "unique_fd.h"
#include "v4l2_source.h"

namespace calibd::ktest {

namespace {

int xioctl(int fd, unsigned long req, void *arg)
{
	int r;
	do {
		r = ::ioctl(fd, req, arg);
	} while (r < 0 && errno == EINTR);
	return r < 0 ? -errno : 0;
}

// Index of the first input/output whose name contains "HDMI", or -1.
int findHdmi(int fd, bool output)
{
	for (unsigned i = 0; i < 16; ++i) {
		if (output) {
			v4l2_output o {};
			o.index = i;
			if (xioctl(fd, VIDIOC_ENUMOUTPUT, &o) < 0)
				break;
			if (std::strstr(reinterpret_cast<const char *>(o.name), "HDMI"))
				return static_cast<int>(i);
		} else {
			v4l2_input in {};
			in.index = i;
			if (xioctl(fd, VIDIOC_ENUMINPUT, &in) < 0)
				break;
			if (std::strstr(reinterpret_cast<const char *>(in.name), "HDMI"))
				return static_cast<int>(i);
		}
	}
	return -1;
}

struct OutBuffer {
	uint8_t *data = nullptr;
	size_t length = 0;
};

void fillYuyv(const cv::Mat &grey, uint8_t *dst, size_t stride)
{
	for (int y = 0; y < grey.rows; ++y) {
		const uint8_t *s = grey.ptr<uint8_t>(y);
		uint8_t *d = dst + y * stride;
		for (int x = 0; x < grey.cols; ++x) {
			d[2 * x] = s[x];
			d[2 * x + 1] = 128;
		}
	}
}

struct CalibOutcome {
	std::optional<Calibration> calibration;
	int found = 0;
	std::string error;
};

CalibOutcome calibrate(const PatternSpec &pattern, const std::vector<cv::Mat> &images,
		       const std::vector<std::string> &names)
{
	CalibOutcome out;
	// The guest runs under TCG, many times slower than hardware: no time budget.
	DetectorOptions options;
	options.timeBudgetMs = 60000.0;
	options.exhaustive = true;
	Detector detector(pattern, options);
	std::vector<ViewObservation> views;
	for (size_t i = 0; i < images.size(); ++i) {
		Detection d = detector.detect(images[i]);
		if (!d.found)
			continue;
		views.push_back({ names[i], d.corners });
	}
	out.found = static_cast<int>(views.size());
	CalibrationError err;
	out.calibration = Calibrator().calibrate(pattern, images.front().size(), views, &err);
	if (!out.calibration)
		out.error = std::string(calibrationErrorCodeName(err.code)) + ": " + err.message;
	return out;
}

} // namespace

int testLoopback(const std::string &dataDir)
{
	VividNodes nodes;
	if (!findVivid(&nodes))
		return result(kFail, "vivid capture/output nodes not found");
	resetVivid(nodes);

	std::vector<std::string> files;
	for (const auto &e : std::filesystem::directory_iterator(dataDir))
		if (e.path().extension() == ".jpg")
			files.push_back(e.path().string());
	std::sort(files.begin(), files.end());
	std::vector<cv::Mat> images;
	std::vector<std::string> names;
	for (const std::string &f : files) {
		cv::Mat g = cv::imread(f, cv::IMREAD_GRAYSCALE);
		if (g.empty() || g.size() != cv::Size(640, 480))
			return result(kFail, "cannot use " + f);
		images.push_back(g);
		names.push_back(std::filesystem::path(f).filename().string());
	}
	if (images.size() < 5)
		return result(kFail, "too few images in " + dataDir);

	// Route HDMI out -> HDMI in at 640x480p59.94 on both sides (no scaling).
	UniqueFd cap(::open(nodes.capture.c_str(), O_RDWR | O_NONBLOCK | O_CLOEXEC));
	UniqueFd out(::open(nodes.output.c_str(), O_RDWR | O_NONBLOCK | O_CLOEXEC));
	if (!cap || !out)
		return result(kFail, "cannot open the vivid nodes");
	int hdmiIn = findHdmi(cap.get(), false), hdmiOut = findHdmi(out.get(), true);
	if (hdmiIn < 0 || hdmiOut < 0)
		return result(kFail, "vivid has no HDMI input/output");
	v4l2_dv_timings timings = V4L2_DV_BT_CEA_640X480P59_94;
	v4l2_dv_timings timingsOut = timings;
	if (xioctl(cap.get(), VIDIOC_S_INPUT, &hdmiIn) < 0 || xioctl(cap.get(), VIDIOC_S_DV_TIMINGS, &timings) < 0 ||
	    xioctl(out.get(), VIDIOC_S_OUTPUT, &hdmiOut) < 0 ||
	    xioctl(out.get(), VIDIOC_S_DV_TIMINGS, &timingsOut) < 0)
		return result(kFail, std::string("routing HDMI 640x480 failed: ") + std::strerror(errno));
	cap.reset();

	v4l2_format fmt {};
	fmt.type = V4L2_BUF_TYPE_VIDEO_OUTPUT;
	fmt.fmt.pix.width = 640;
	fmt.fmt.pix.height = 480;
	fmt.fmt.pix.pixelformat = V4L2_PIX_FMT_YUYV;
	fmt.fmt.pix.field = V4L2_FIELD_NONE;
	if (xioctl(out.get(), VIDIOC_S_FMT, &fmt) < 0 || fmt.fmt.pix.width != 640 || fmt.fmt.pix.height != 480 ||
	    fmt.fmt.pix.pixelformat != V4L2_PIX_FMT_YUYV)
		return result(kFail, "output format YUYV 640x480 refused");
	const size_t outStride = fmt.fmt.pix.bytesperline;
	v4l2_requestbuffers req {};
	req.count = 4;
	req.type = V4L2_BUF_TYPE_VIDEO_OUTPUT;
	req.memory = V4L2_MEMORY_MMAP;
	if (xioctl(out.get(), VIDIOC_REQBUFS, &req) < 0 || req.count < 2)
		return result(kFail, "output REQBUFS failed");
	std::vector<OutBuffer> outBufs(req.count);
	for (unsigned i = 0; i < req.count; ++i) {
		v4l2_buffer b {};
		b.index = i;
		b.type = V4L2_BUF_TYPE_VIDEO_OUTPUT;
		b.memory = V4L2_MEMORY_MMAP;
		if (xioctl(out.get(), VIDIOC_QUERYBUF, &b) < 0)
			return result(kFail, "output QUERYBUF failed");
		void *p = ::mmap(nullptr, b.length, PROT_READ | PROT_WRITE, MAP_SHARED, out.get(), b.m.offset);
		if (p == MAP_FAILED)
			return result(kFail, "output mmap failed");
		outBufs[i] = { static_cast<uint8_t *>(p), b.length };
	}
	auto queueOut = [&](unsigned index, const cv::Mat &img) {
		fillYuyv(img, outBufs[index].data, outStride);
		v4l2_buffer b {};
		b.index = index;
		b.type = V4L2_BUF_TYPE_VIDEO_OUTPUT;
		b.memory = V4L2_MEMORY_MMAP;
		b.bytesused = static_cast<uint32_t>(outStride * 480);
		b.field = V4L2_FIELD_NONE;
		return xioctl(out.get(), VIDIOC_QBUF, &b);
	};
	for (unsigned i = 0; i < req.count; ++i)
		if (queueOut(i, images[0]) < 0)
			return result(kFail, "output QBUF failed");
	int type = V4L2_BUF_TYPE_VIDEO_OUTPUT;
	if (xioctl(out.get(), VIDIOC_STREAMON, &type) < 0)
		return result(kFail, "output STREAMON failed");

	// Capture through the driver under test, vivid's controls set through the URI.
	std::string error;
	std::unique_ptr<FrameSource> src = V4l2Source::create(
		nodes.capture + "?width=640&height=480&format=YUYV&loop_video=1&osd_text_mode=2", &error);
	if (!src || src->open() < 0)
		return result(kFail, "capture open: " + (src ? src->lastError() : error));

	std::mutex mutex;
	std::condition_variable cv;
	std::atomic<int> current{ 0 };
	std::vector<cv::Mat> captured(images.size());
	std::vector<std::string> capturedNames(images.size());
	uint64_t framesSeen = 0, framesMatchingNothing = 0;
	auto onFrame = [&](const Frame &f) {
		std::lock_guard lock(mutex);
		++framesSeen;
		const int i = current.load();
		if (f.grey.size() == images[i].size() && cv::norm(f.grey, images[i], cv::NORM_INF) == 0.0) {
			if (captured[i].empty()) {
				captured[i] = f.grey.clone();
				capturedNames[i] = f.name;
				cv.notify_all();
			}
			return;
		}
		// The output queue still shows the previous image for a few frames.
		if (i > 0 && f.grey.size() == images[i - 1].size() &&
		    cv::norm(f.grey, images[i - 1], cv::NORM_INF) == 0.0)
			return;
		++framesMatchingNothing;
	};
	if (src->start(onFrame, [](FrameSource::Event, const std::string &) {}) < 0)
		return result(kFail, "capture start: " + src->lastError());

	std::string failure;
	const double t0 = monotonicSeconds();
	for (size_t i = 0; i < images.size() && failure.empty(); ++i) {
		current = static_cast<int>(i);
		const double deadline = monotonicSeconds() + scaled(20.0);
		for (;;) {
			{
				std::unique_lock lock(mutex);
				if (cv.wait_for(lock, std::chrono::milliseconds(20), [&] { return !captured[i].empty(); }))
					break;
			}
			if (monotonicSeconds() > deadline) {
				failure = names[i] + " never came back through the loop (" + std::to_string(framesSeen) +
					  " frames seen, " + std::to_string(framesMatchingNothing) + " matching no image)";
				break;
			}
			// Recycle displayed output buffers with the current image.
			v4l2_buffer b {};
			b.type = V4L2_BUF_TYPE_VIDEO_OUTPUT;
			b.memory = V4L2_MEMORY_MMAP;
			while (xioctl(out.get(), VIDIOC_DQBUF, &b) == 0) {
				queueOut(b.index, images[i]);
				b = {};
				b.type = V4L2_BUF_TYPE_VIDEO_OUTPUT;
				b.memory = V4L2_MEMORY_MMAP;
			}
		}
	}
	const double loopS = monotonicSeconds() - t0;
	src->stop();
	const V4l2Counters counters = static_cast<V4l2Source *>(src.get())->v4l2Counters();
	src->close();
	xioctl(out.get(), VIDIOC_STREAMOFF, &type);
	for (OutBuffer &b : outBufs)
		::munmap(b.data, b.length);
	out.reset();
	resetVivid(nodes);
	if (!failure.empty())
		return result(kFail, failure);

	const std::optional<PatternSpec> pattern = PatternSpec::parse("chessboard:9x6:0.025", &error);
	if (!pattern)
		return result(kFail, "pattern: " + error);
	const CalibOutcome offline = calibrate(*pattern, images, names);
	const CalibOutcome live = calibrate(*pattern, captured, names);
	if (!offline.calibration || !live.calibration)
		return result(kFail, "calibration failed: offline '" + offline.error + "', live '" + live.error + "'");
	if (offline.found != live.found)
		return result(kFail, "detections differ: offline " + std::to_string(offline.found) + ", live " +
					     std::to_string(live.found));
	const auto &a = offline.calibration->model.params, &b = live.calibration->model.params;
	double worst = 0.0;
	for (size_t k = 0; k < a.size(); ++k) {
		const double rel = std::fabs(a[k] - b[k]) / std::max(1e-12, std::fabs(a[k]) + 1e-9);
		worst = std::max(worst, std::fabs(a[k]) < 1e-9 ? std::fabs(b[k]) : rel);
	}
	char detail[512];
	std::snprintf(detail, sizeof(detail),
		      "%zu images looped in %.1f s (time x%.1f; %llu frames, %llu unmatched, gaps %llu); %d views; live fx "
		      "%.6f fy %.6f cx %.6f cy %.6f rms %.4f; offline fx %.6f; worst relative difference %.2e",
		      images.size(), loopS, timeScale(), static_cast<unsigned long long>(framesSeen),
		      static_cast<unsigned long long>(framesMatchingNothing),
		      static_cast<unsigned long long>(counters.sequenceGaps), live.found, live.calibration->model.fx(),
		      live.calibration->model.fy(), live.calibration->model.cx(), live.calibration->model.cy(),
		      live.calibration->rms, offline.calibration->model.fx(), worst);
	if (worst > 1e-6)
		return result(kFail, std::string("intrinsics differ: ") + detail);
	return result(kPass, detail);
}

} // namespace calibd::ktest
