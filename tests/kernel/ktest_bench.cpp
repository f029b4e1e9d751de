// Guest benchmark: per-frame cost of the capture path on vivid, beside cv::VideoCapture.

#include <chrono>
#include <condition_variable>
#include <cstdio>
#include <mutex>

#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include "ktest_util.h"
#include "v4l2_source.h"

namespace calibd::ktest {

int benchLiveCapture()
{
	VividNodes nodes;
	if (!findVivid(&nodes))
		return result(kFail, "vivid capture/output nodes not found");
	resetVivid(nodes);

	std::string error;
	std::unique_ptr<FrameSource> src =
		V4l2Source::create(nodes.capture + "?width=1280&height=720&format=YUYV", &error);
	if (!src || src->open() < 0)
		return result(kFail, "open: " + (src ? src->lastError() : error));
	std::mutex m;
	std::condition_variable cv;
	int frames = 0;
	const int want = 40;
	auto onFrame = [&](const Frame &) {
		std::lock_guard lock(m);
		++frames;
		cv.notify_all();
	};
	const double t0 = monotonicSeconds();
	if (src->start(onFrame, [](FrameSource::Event, const std::string &) {}) < 0)
		return result(kFail, "start: " + src->lastError());
	{
		std::unique_lock lock(m);
		cv.wait_for(lock, std::chrono::duration<double>(scaled(30.0)), [&] { return frames >= want; });
	}
	const double seconds = monotonicSeconds() - t0;
	src->stop();
	const V4l2Counters k = static_cast<V4l2Source *>(src.get())->v4l2Counters();
	const std::string fps = src->provenance().at("fps");
	src->close();
	const double meanUs = k.handled ? k.handlingNsTotal / 1e3 / k.handled : 0.0;
	char line[256];
	std::snprintf(line, sizeof(line),
		      "calibd v4l2 YUYV 1280x720 (%s fps, vivid's highest at 720p): %llu frames in %.1f s, handling mean %.0f us max %.0f us, "
		      "sequence gaps %llu, replaced %llu",
		      fps.c_str(), static_cast<unsigned long long>(k.frames), seconds, meanUs, k.handlingNsMax / 1e3,
		      static_cast<unsigned long long>(k.sequenceGaps), static_cast<unsigned long long>(k.replacedFrames));
	note(line);
	std::string detail = line;

	// The same device through OpenCV's own V4L2 backend: grab waits for the frame,
	// retrieve + cvtColor is its conversion cost.
	cv::VideoCapture vc(nodes.capture, cv::CAP_V4L2);
	if (vc.isOpened()) {
		vc.set(cv::CAP_PROP_FOURCC, cv::VideoWriter::fourcc('Y', 'U', 'Y', 'V'));
		vc.set(cv::CAP_PROP_FRAME_WIDTH, 1280);
		vc.set(cv::CAP_PROP_FRAME_HEIGHT, 720);
		vc.set(cv::CAP_PROP_FPS, 30);
		cv::Mat bgr, grey;
		double convUs = 0.0;
		int n = 0;
		const double v0 = monotonicSeconds();
		for (int i = 0; i < 20 && monotonicSeconds() - v0 < scaled(30.0); ++i) {
			if (!vc.grab())
				break;
			const auto a = std::chrono::steady_clock::now();
			if (!vc.retrieve(bgr))
				break;
			cv::cvtColor(bgr, grey, cv::COLOR_BGR2GRAY);
			convUs += std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - a).count();
			++n;
		}
		std::snprintf(line, sizeof(line), "cv::VideoCapture YUYV %dx%d: %d frames, retrieve+cvtColor mean %.0f us",
			      grey.cols, grey.rows, n, n ? convUs / n : 0.0);
	} else {
		std::snprintf(line, sizeof(line), "cv::VideoCapture could not open %s", nodes.capture.c_str());
	}
	note(line);
	detail += "; ";
	detail += line;
	detail += "; MJPEG: vivid offers none (bench_capture measures its capture and decode sides on replayed buffers)";
	if (k.frames < 10)
		return result(kFail, detail);
	return result(kPass, detail);
}

} // namespace calibd::ktest
