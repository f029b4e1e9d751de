// Guest tests of the V4L2 driver against vivid: capture, disconnect/reconnect, bad input.

#include <algorithm>
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdio>
#include <mutex>
#include <thread>

#include <opencv2/core.hpp>

#include "ktest_util.h"
#include "v4l2_source.h"

namespace calibd::ktest {

namespace {

// Collects frames from a running source (callback thread) for the test thread.
class Collector {
public:
	FrameSource::FrameCallback frameCallback()
	{
		return [this](const Frame &f) {
			std::lock_guard lock(mutex_);
			sequences_.push_back(f.sequence);
			timestamps_.push_back(f.timestampNs);
			sizes_.push_back(f.grey.size());
			if (f.grey.type() != CV_8UC1)
				badType_ = true;
			if (sequences_.size() == 1) {
				cv::Scalar mean, stddev;
				cv::meanStdDev(f.grey, mean, stddev);
				firstStddev_ = stddev[0];
			}
			cv_.notify_all();
		};
	}
	FrameSource::EventCallback eventCallback()
	{
		return [this](FrameSource::Event e, const std::string &message) {
			std::lock_guard lock(mutex_);
			events_.push_back(e);
			lastMessage_ = message;
			cv_.notify_all();
		};
	}
	bool waitFrames(size_t n, double seconds)
	{
		std::unique_lock lock(mutex_);
		return cv_.wait_for(lock, std::chrono::duration<double>(seconds),
				    [&] { return sequences_.size() >= n; });
	}
	bool waitEvent(FrameSource::Event e, double seconds)
	{
		std::unique_lock lock(mutex_);
		return cv_.wait_for(lock, std::chrono::duration<double>(seconds), [&] {
			return std::find(events_.begin(), events_.end(), e) != events_.end();
		});
	}
	void clear()
	{
		std::lock_guard lock(mutex_);
		sequences_.clear();
		timestamps_.clear();
		sizes_.clear();
		events_.clear();
	}
	// Checks sizes, strictly increasing sequence, non-decreasing timestamps.
	std::string check(int w, int h)
	{
		std::lock_guard lock(mutex_);
		if (badType_)
			return "a frame was not CV_8UC1";
		for (size_t i = 0; i < sizes_.size(); ++i)
			if (sizes_[i] != cv::Size(w, h))
				return "frame " + std::to_string(i) + " is " + std::to_string(sizes_[i].width) + "x" +
				       std::to_string(sizes_[i].height);
		for (size_t i = 1; i < sequences_.size(); ++i) {
			if (sequences_[i] <= sequences_[i - 1])
				return "sequence not increasing: " + std::to_string(sequences_[i - 1]) + " then " +
				       std::to_string(sequences_[i]);
			if (timestamps_[i] < timestamps_[i - 1])
				return "timestamp went back at frame " + std::to_string(i);
		}
		return "";
	}
	size_t count()
	{
		std::lock_guard lock(mutex_);
		return sequences_.size();
	}
	std::vector<uint64_t> sequences()
	{
		std::lock_guard lock(mutex_);
		return sequences_;
	}
	double firstStddev()
	{
		std::lock_guard lock(mutex_);
		return firstStddev_;
	}

private:
	std::mutex mutex_;
	std::condition_variable cv_;
	std::vector<uint64_t> sequences_;
	std::vector<int64_t> timestamps_;
	std::vector<cv::Size> sizes_;
	std::vector<FrameSource::Event> events_;
	std::string lastMessage_;
	bool badType_ = false;
	double firstStddev_ = 0.0;
};

// Every buffer the driver handed over is accounted for: the first one after
// STREAMON (dropped on purpose), then delivered or skipped as an error frame; and
// every sequence number missing between two delivered frames is a counted driver
// drop or error frame, never a frame calibd lost. "" when it holds.
std::string checkAccounting(const V4l2Counters &k, size_t delivered, const std::vector<uint64_t> &seq)
{
	if (k.frames != delivered)
		return "the source counted " + std::to_string(k.frames) + " frames, the callback saw " +
		       std::to_string(delivered);
	if (k.handled != k.frames + k.errorFrames + 1)
		return "dequeued " + std::to_string(k.handled) + " buffers, accounted for " +
		       std::to_string(k.frames + k.errorFrames + 1) + " (delivered " + std::to_string(k.frames) +
		       ", error " + std::to_string(k.errorFrames) + ", first after STREAMON 1)";
	uint64_t missing = 0;
	for (size_t i = 1; i < seq.size(); ++i)
		missing += seq[i] - seq[i - 1] - 1;
	if (missing > k.sequenceGaps + k.errorFrames)
		return std::to_string(missing) + " sequence numbers missing between delivered frames, only " +
		       std::to_string(k.sequenceGaps) + " driver drops and " + std::to_string(k.errorFrames) +
		       " error frames counted";
	return "";
}

std::unique_ptr<V4l2Source> makeSource(const std::string &uri, std::string *error)
{
	std::unique_ptr<FrameSource> s = V4l2Source::create(uri, error);
	return std::unique_ptr<V4l2Source>(static_cast<V4l2Source *>(s.release()));
}

} // namespace

int testCapture(const std::string &format, int width, int height)
{
	VividNodes nodes;
	if (!findVivid(&nodes))
		return result(kFail, "vivid capture/output nodes not found");
	resetVivid(nodes);
	const std::string uri = nodes.capture + "?width=" + std::to_string(width) + "&height=" +
				std::to_string(height) + "&format=" + format + "&fps=5";
	std::string error;
	auto src = makeSource(uri, &error);
	if (!src)
		return result(kFail, "create: " + error);
	if (src->open() < 0)
		return result(kFail, "open: " + src->lastError());
	Collector c;
	if (src->start(c.frameCallback(), c.eventCallback()) < 0)
		return result(kFail, "start: " + src->lastError());
	const size_t want = 12;
	const double limitS = scaled(30.0);
	const double t0 = monotonicSeconds();
	const bool got = c.waitFrames(want, limitS);
	src->stop();
	const double seconds = monotonicSeconds() - t0;
	const V4l2Counters k = src->v4l2Counters();
	const auto prov = src->provenance();
	src->close();
	if (!got)
		return result(kFail, "only " + std::to_string(c.count()) + " frames in " + std::to_string(limitS) + " s");
	if (std::string bad = c.check(width, height); !bad.empty())
		return result(kFail, bad);
	// Drops inside an emulator are the guest's, not calibd's: they are reported, not
	// asserted. What calibd controls is that every buffer is accounted for.
	if (std::string bad = checkAccounting(k, c.count(), c.sequences()); !bad.empty())
		return result(kFail, bad);
	if (prov.at("format") != format || prov.at("width") != std::to_string(width))
		return result(kFail, "provenance says " + prov.at("format") + " " + prov.at("width"));
	if (c.firstStddev() < 1.0)
		return result(kFail, "first frame is flat (stddev " + std::to_string(c.firstStddev()) + ")");
	const auto seq = c.sequences();
	char detail[256];
	std::snprintf(detail, sizeof(detail),
		      "%zu frames %s %dx%d @%s fps in %.1f s (time x%.1f), seq %llu..%llu, all accounted for; "
		      "benchmark: driver drops %llu, errors %llu, corrupt %llu, replaced %llu, handling mean %.0f us max %.0f us",
		      seq.size(), format.c_str(), width, height, prov.at("fps").c_str(), seconds, timeScale(),
		      static_cast<unsigned long long>(seq.front()), static_cast<unsigned long long>(seq.back()),
		      static_cast<unsigned long long>(k.sequenceGaps), static_cast<unsigned long long>(k.errorFrames),
		      static_cast<unsigned long long>(k.corruptFrames), static_cast<unsigned long long>(k.replacedFrames),
		      k.handled ? k.handlingNsTotal / 1e3 / k.handled : 0.0, k.handlingNsMax / 1e3);
	return result(kPass, detail);
}

int testDisconnect()
{
	VividNodes nodes;
	if (!findVivid(&nodes))
		return result(kFail, "vivid capture/output nodes not found");
	resetVivid(nodes);
	std::string error;
	auto src = makeSource(nodes.capture + "?width=640&height=480&format=YUYV&fps=5", &error);
	if (!src || src->open() < 0)
		return result(kFail, "open: " + (src ? src->lastError() : error));
	const SourceIdentity before = src->identity();
	Collector c;
	if (src->start(c.frameCallback(), c.eventCallback()) < 0 || !c.waitFrames(3, scaled(20.0)))
		return result(kFail, "no frames before the disconnect: " + src->lastError());
	if (int r = setControlByName(nodes.capture, "disconnect", 1); r < 0)
		return result(kFail, "setting vivid's disconnect control failed: " + std::to_string(r));
	const double t0 = monotonicSeconds();
	if (!c.waitEvent(FrameSource::Event::Disconnected, scaled(10.0)))
		return result(kFail, "no Disconnected event within " + std::to_string(scaled(10.0)) + " s of the unplug");
	const double reportS = monotonicSeconds() - t0;
	src->stop();
	src->close();

	// The pipeline's reconnect loop: retry open() with back-off, check identity.
	int attempts = 0;
	int delayMs = 50;
	const double t1 = monotonicSeconds();
	while (src->open() < 0) {
		if (++attempts > 30)
			return result(kFail, "camera did not come back: " + src->lastError());
		std::this_thread::sleep_for(std::chrono::milliseconds(delayMs));
		delayMs = std::min(delayMs * 2, 1000);
	}
	const double reopenS = monotonicSeconds() - t1;
	if (!src->identity().sameCamera(before))
		return result(kFail, "reopened a different camera: " + src->identity().key());
	c.clear();
	if (src->start(c.frameCallback(), c.eventCallback()) < 0)
		return result(kFail, "start after reconnect: " + src->lastError());
	const bool again = c.waitFrames(5, scaled(20.0));
	src->stop();
	src->close();
	if (!again)
		return result(kFail, "only " + std::to_string(c.count()) + " frames after reconnect");
	if (std::string bad = c.check(640, 480); !bad.empty())
		return result(kFail, "after reconnect: " + bad);

	// A URI naming a node that is now another device finds the camera by identity.
	auto moved = makeSource(nodes.output + "?width=640&height=480&format=YUYV&fps=5", &error);
	moved->setExpectedIdentity(before);
	if (moved->open() < 0)
		return result(kFail, "identity match from " + nodes.output + ": " + moved->lastError());
	const std::string found = moved->devicePath();
	moved->close();
	if (found != nodes.capture)
		return result(kFail, "identity match opened " + found + ", expected " + nodes.capture);

	char detail[256];
	std::snprintf(detail, sizeof(detail),
		      "Disconnected after %.2f s; reopened after %d retries (%.2f s); same identity %s; 5 frames "
		      "after; %s resolved to %s by identity",
		      reportS, attempts, reopenS, before.busInfo.c_str(), nodes.output.c_str(), found.c_str());
	return result(kPass, detail);
}

int testBadInput()
{
	VividNodes nodes;
	if (!findVivid(&nodes))
		return result(kFail, "vivid capture/output nodes not found");
	resetVivid(nodes);
	struct Case {
		std::string uri;
		std::vector<std::string> mustSay;
	};
	const std::vector<Case> cases = {
		{ nodes.output, { nodes.output, "cannot capture", "video-output" } },
		{ nodes.capture + "?width=1234&height=566&format=YUYV", { "1234x566", "640x480", "YUYV" } },
		{ nodes.capture + "?format=MJPEG", { "MJPG", "not offered", "YUYV" } },
		{ nodes.capture + "?width=640&height=480&fps=7", { "@7fps", "640x480" } },
		{ "/dev/null", { "/dev/null", "not a video device" } },
		{ "/dev/video63", { "/dev/video63", "no such device" } },
	};
	std::string detail;
	for (const Case &k : cases) {
		std::string error;
		auto src = makeSource(k.uri, &error);
		if (!src)
			return result(kFail, "create '" + k.uri + "': " + error);
		if (src->open() == 0)
			return result(kFail, "'" + k.uri + "' opened; it should not");
		const std::string &msg = src->lastError();
		note(k.uri + " -> " + msg);
		for (const std::string &s : k.mustSay)
			if (msg.find(s) == std::string::npos)
				return result(kFail, "error for '" + k.uri + "' does not say '" + s + "': " + msg);
		if (msg.find('\n') != std::string::npos)
			return result(kFail, "error for '" + k.uri + "' is not one line");
	}

	// Busy: a second source on a streaming node.
	std::string error;
	auto first = makeSource(nodes.capture + "?width=640&height=480&format=YUYV", &error);
	Collector c;
	if (first->open() < 0 || first->start(c.frameCallback(), c.eventCallback()) < 0)
		return result(kFail, "first source: " + first->lastError());
	auto second = makeSource(nodes.capture + "?width=640&height=480&format=YUYV", &error);
	int r = second->open();
	if (r == 0)
		r = second->start(c.frameCallback(), c.eventCallback());
	const std::string busyMsg = second->lastError();
	second->close();
	first->close();
	note("busy -> " + busyMsg);
	if (r != -EBUSY || busyMsg.find("busy") == std::string::npos)
		return result(kFail, "second source on a streaming node: rc " + std::to_string(r) + ": " + busyMsg);
	return result(kPass, std::to_string(cases.size() + 1) + " bad inputs refused with one clear line each");
}

} // namespace calibd::ktest
