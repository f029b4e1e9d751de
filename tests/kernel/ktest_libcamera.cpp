// Guest test of the libcamera driver on vimc.

#include <chrono>
#include <condition_variable>
#include <mutex>

#include <opencv2/core.hpp>

#include "ktest_util.h"
#include "libcamera_source.h"

namespace calibd::ktest {

namespace {

struct Run {
	int frames = 0;
	cv::Size size;
	bool sizeStable = true;
	bool increasing = true;
	double stddev = 0.0;
	std::string error;
	std::map<std::string, std::string> provenance;
};

Run capture(const std::string &uri, int want)
{
	Run run;
	std::string error;
	std::unique_ptr<FrameSource> src = LibcameraSource::create(uri, &error);
	if (!src) {
		run.error = error;
		return run;
	}
	if (src->open() < 0) {
		run.error = src->lastError();
		return run;
	}
	std::mutex m;
	std::condition_variable cv;
	uint64_t lastSeq = 0;
	auto onFrame = [&](const Frame &f) {
		std::lock_guard lock(m);
		if (run.frames == 0) {
			run.size = f.grey.size();
			cv::Scalar mean, sd;
			cv::meanStdDev(f.grey, mean, sd);
			run.stddev = sd[0];
		} else {
			run.sizeStable &= f.grey.size() == run.size;
			run.increasing &= f.sequence > lastSeq;
		}
		run.sizeStable &= f.grey.type() == CV_8UC1;
		lastSeq = f.sequence;
		++run.frames;
		cv.notify_all();
	};
	if (src->start(onFrame, [](FrameSource::Event, const std::string &) {}) < 0) {
		run.error = src->lastError();
		return run;
	}
	{
		std::unique_lock lock(m);
		cv.wait_for(lock, std::chrono::duration<double>(scaled(40.0)), [&] { return run.frames >= want; });
	}
	src->stop();
	run.provenance = src->provenance();
	src->close();
	return run;
}

std::string checkRun(const Run &r, int want, int w, int h)
{
	if (!r.error.empty())
		return r.error;
	if (r.frames < want)
		return "only " + std::to_string(r.frames) + " frames";
	if (!r.sizeStable || !r.increasing)
		return "frames not stable/increasing";
	if (w && r.size != cv::Size(w, h))
		return "frames are " + std::to_string(r.size.width) + "x" + std::to_string(r.size.height);
	if (r.provenance.at("width") != std::to_string(r.size.width) ||
	    r.provenance.at("height") != std::to_string(r.size.height))
		return "provenance size " + r.provenance.at("width") + "x" + r.provenance.at("height") +
		       " differs from the frames";
	if (r.stddev < 1.0)
		return "first frame is flat";
	return "";
}

} // namespace

int testLibcamera()
{
	std::string error;
	const std::vector<std::string> ids = LibcameraSource::listCameras(&error);
	if (ids.empty())
		return result(kFail, "libcamera sees no camera (vimc loaded? udev data faked?) " + error);
	size_t index = 0;
	for (size_t i = 0; i < ids.size(); ++i)
		if (ids[i].find("Sensor B") != std::string::npos)
			index = i;
	note("cameras: " + std::to_string(ids.size()) + ", using [" + std::to_string(index) + "] " + ids[index]);

	const int want = 5;
	Run def = capture(ids[index], want);
	if (std::string bad = checkRun(def, want, 0, 0); !bad.empty())
		return result(kFail, "default configuration: " + bad);
	const std::string defFormat = def.provenance.at("format");
	if (defFormat != "BGR888" && defFormat != "RGB888")
		return result(kFail, "vimc default format is " + defFormat + ", expected BGR888/RGB888");

	// vimc's scaler wants widths in steps of 12 (640 becomes 636): a size it cannot
	// do must be refused with what it would do; one it can must come out as asked.
	Run odd = capture(std::to_string(index) + "?width=640&height=480", 1);
	if (odd.error.empty() && odd.size != cv::Size(640, 480))
		return result(kFail, "640x480 opened but delivered other frames");
	if (!odd.error.empty() && odd.error.find("640x480") == std::string::npos)
		return result(kFail, "640x480 refused without saying so: " + odd.error);
	note("640x480 -> " + (odd.error.empty() ? std::string("accepted") : odd.error));
	Run small = capture(std::to_string(index) + "?width=960&height=540", want);
	if (std::string bad = checkRun(small, want, 960, 540); !bad.empty())
		return result(kFail, "960x540 by index: " + bad);

	std::unique_ptr<FrameSource> none = LibcameraSource::create("no-such-camera", &error);
	if (!none || none->open() == 0)
		return result(kFail, "an unknown camera id opened");
	if (none->lastError().find("cameras there are") == std::string::npos ||
	    none->lastError().find(ids[index]) == std::string::npos)
		return result(kFail, "unknown id error does not list the cameras: " + none->lastError());
	note("unknown id -> " + none->lastError());

	return result(kPass, std::to_string(def.frames) + " frames " + defFormat + " " +
				     std::to_string(def.size.width) + "x" + std::to_string(def.size.height) + " and " +
				     std::to_string(small.frames) + " frames " + small.provenance.at("format") +
				     " 960x540 from '" + ids[index] + "'; 640x480 " + (odd.error.empty() ? "accepted" : "refused clearly") +
				     "; unknown id lists the cameras");
}

} // namespace calibd::ktest
