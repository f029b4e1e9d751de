// Guest tests of two cameras captured together: vivid instances 0 and 1 streamed at
// once through the V4L2 driver, their frames paired into a rig's instants by their
// buffer timestamps with the StreamPairer the daemon's rig session uses.
//
// Paired and counted, not calibrated as a rig: vivid's test patterns fill the whole
// frame, are the same in both instances and never move, so there is no board to
// pose (a rig's poses need boards seen at many poses by both cameras at once).

#include <fcntl.h>
#include <linux/v4l2-dv-timings.h>
#include <linux/videodev2.h>
#include <sys/ioctl.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <cstdlib>
#include <cstring>
#include <mutex>

#include "instant_pairing.h"
#include "ktest_util.h"
#include "unique_fd.h"
#include "v4l2_source.h"

namespace calibd::ktest {

namespace {

// The daemon's rig session lets a frame go once the newest is this much later
// (pipeline/rig_session.cpp): at least 0.5 s, at least 4 tolerances.
int64_t rigHorizonNs(int64_t toleranceNs)
{
	return std::max<int64_t>(500000000, 4 * toleranceNs);
}

// One camera's frames as its capture thread delivered them.
struct Stream {
	std::vector<uint64_t> sequences;
	std::vector<int64_t> timestamps;
	std::vector<int64_t> lagNs; // CLOCK_MONOTONIC in the callback minus the buffer's timestamp
};

// The frames of two sources, in the order their threads delivered them, offered
// as they come to a StreamPairer (under one lock, as the rig hub offers them).
class RigRecorder {
public:
	explicit RigRecorder(int64_t toleranceNs) : pairer_(2, toleranceNs, rigHorizonNs(toleranceNs)) {}

	FrameSource::FrameCallback callback(int camera)
	{
		return [this, camera](const Frame &f) {
			const int64_t now = monotonicNowNs();
			std::lock_guard lock(mutex_);
			Stream &s = streams_[camera];
			s.sequences.push_back(f.sequence);
			s.timestamps.push_back(f.timestampNs);
			s.lagNs.push_back(now - f.timestampNs);
			order_.push_back({ camera, f.timestampNs, s.timestamps.size() - 1 });
			for (StreamPairer::Group &g : pairer_.offer(camera, f.timestampNs, s.timestamps.size() - 1))
				groups_.push_back(std::move(g));
			cv_.notify_all();
		};
	}
	bool waitFrames(size_t n, double seconds)
	{
		std::unique_lock lock(mutex_);
		return cv_.wait_for(lock, std::chrono::duration<double>(seconds), [&] {
			return streams_[0].sequences.size() >= n && streams_[1].sequences.size() >= n;
		});
	}
	// After both sources stopped: the pairer's last instants.
	void finish()
	{
		std::lock_guard lock(mutex_);
		for (StreamPairer::Group &g : pairer_.flush())
			groups_.push_back(std::move(g));
	}
	const Stream &stream(int camera) const { return streams_[camera]; }
	const std::vector<StreamPairer::Group> &groups() const { return groups_; }
	const std::vector<uint64_t> &unpaired() const { return pairer_.unpaired(); }
	const std::vector<StreamPairer::Offered> &order() const { return order_; }

private:
	std::mutex mutex_;
	std::condition_variable cv_;
	Stream streams_[2];
	std::vector<StreamPairer::Offered> order_;
	StreamPairer pairer_;
	std::vector<StreamPairer::Group> groups_;
};

std::unique_ptr<V4l2Source> makeSource(const std::string &uri, std::string *error)
{
	std::unique_ptr<FrameSource> s = V4l2Source::create(uri, error);
	return std::unique_ptr<V4l2Source>(static_cast<V4l2Source *>(s.release()));
}

// The timestamp clock vivid declares on its capture queue, read with QUERYBUF from
// a second file handle (vb2 lets anyone query a streaming queue's buffers).
std::string timestampClock(const std::string &node)
{
	UniqueFd fd(::open(node.c_str(), O_RDWR | O_NONBLOCK | O_CLOEXEC));
	v4l2_buffer b {};
	b.index = 0;
	b.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
	b.memory = V4L2_MEMORY_MMAP;
	if (!fd || ::ioctl(fd.get(), VIDIOC_QUERYBUF, &b) < 0)
		return std::string("QUERYBUF failed: ") + std::strerror(errno);
	switch (b.flags & V4L2_BUF_FLAG_TIMESTAMP_MASK) {
	case V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC:
		return "monotonic";
	case V4L2_BUF_FLAG_TIMESTAMP_COPY:
		return "copy";
	default:
		return "unknown";
	}
}

// Strictly increasing sequences and timestamps, each timestamp within
// [-period, maxLag] of CLOCK_MONOTONIC at the callback (vivid stamps the end of
// the frame, 0.9 period after it starts filling: it may be ahead). "" when so.
std::string checkStream(const Stream &s, int64_t periodNs, int64_t maxLagNs)
{
	for (size_t i = 1; i < s.sequences.size(); ++i) {
		if (s.sequences[i] <= s.sequences[i - 1])
			return "sequence " + std::to_string(s.sequences[i - 1]) + " then " + std::to_string(s.sequences[i]);
		if (s.timestamps[i] <= s.timestamps[i - 1])
			return "timestamp not increasing at frame " + std::to_string(i);
	}
	for (size_t i = 0; i < s.lagNs.size(); ++i)
		if (s.lagNs[i] < -periodNs || s.lagNs[i] > maxLagNs)
			return "frame " + std::to_string(i) + " stamped " + std::to_string(s.lagNs[i] / 1e6) +
			       " ms before CLOCK_MONOTONIC at its callback";
	return "";
}

double medianOf(std::vector<double> v)
{
	if (v.empty())
		return 0.0;
	std::nth_element(v.begin(), v.begin() + long(v.size() / 2), v.end());
	return v[v.size() / 2];
}

// Each instant holds one frame of each camera, within the tolerance, and no
// frame is in two instants; offered = paired + unpaired per camera. "" when so.
std::string checkInstants(const std::vector<StreamPairer::Group> &groups, const std::vector<uint64_t> &unpaired,
			  const size_t offered[2], int64_t toleranceNs)
{
	std::vector<std::vector<bool>> used = { std::vector<bool>(offered[0]), std::vector<bool>(offered[1]) };
	for (const StreamPairer::Group &g : groups) {
		if (g.size() != 2 || g[0].camera != 0 || g[1].camera != 1)
			return "an instant does not hold one frame of each camera";
		if (std::llabs(g[1].timestampNs - g[0].timestampNs) > toleranceNs)
			return "an instant's frames are " + std::to_string((g[1].timestampNs - g[0].timestampNs) / 1e6) +
			       " ms apart";
		for (const StreamPairer::Offered &o : g) {
			if (o.token >= used[o.camera].size() || used[o.camera][o.token])
				return "frame " + std::to_string(o.token) + " of camera " + std::to_string(o.camera) +
				       " is in two instants";
			used[o.camera][o.token] = true;
		}
	}
	for (int c = 0; c < 2; ++c)
		if (groups.size() + unpaired[c] != offered[c])
			return "camera " + std::to_string(c) + ": " + std::to_string(offered[c]) + " offered, " +
			       std::to_string(groups.size()) + " paired, " + std::to_string(unpaired[c]) + " unpaired";
	return "";
}

// The same frames, in the same order, through a pairer with another tolerance.
Pairing repair(const std::vector<StreamPairer::Offered> &order, int64_t toleranceNs,
	       std::vector<StreamPairer::Group> *groups)
{
	StreamPairer p(2, toleranceNs, rigHorizonNs(toleranceNs));
	for (const StreamPairer::Offered &o : order)
		for (StreamPairer::Group &g : p.offer(o.camera, o.timestampNs, o.token))
			groups->push_back(std::move(g));
	for (StreamPairer::Group &g : p.flush())
		groups->push_back(std::move(g));
	Pairing out;
	out.unpaired = p.unpaired();
	return out;
}

// What captureTogether() saw of the two sources.
struct RigRun {
	std::string clock[2]; // the timestamp clock each queue declares
	V4l2Counters counters[2];
	std::string fps[2];   // as negotiated
	bool complete = false; // `want` frames each
	double seconds = 0.0;
	CpuTimes cpu[2];       // the guest's idle time when streaming started and ended
	std::string error;
};

// Two sources (URI query `query` on each node) streaming at once into `rec`, the
// second started as soon as the first is, until each delivered `want` frames or
// `seconds` passed.
RigRun captureTogether(const std::string nodes[2], const std::string &query, size_t want,
		       double seconds, RigRecorder *rec)
{
	RigRun run;
	std::string error;
	std::unique_ptr<V4l2Source> src[2];
	for (int c = 0; c < 2; ++c) {
		src[c] = makeSource(nodes[c] + query, &error);
		if (!src[c] || src[c]->open() < 0) {
			run.error = nodes[c] + ": " + (src[c] ? src[c]->lastError() : error);
			return run;
		}
	}
	auto ignore = [](FrameSource::Event, const std::string &) {};
	const double t0 = monotonicSeconds();
	run.cpu[0] = cpuTimes();
	for (int c = 0; c < 2; ++c) {
		if (src[c]->start(rec->callback(c), ignore) < 0) {
			run.error = "start " + nodes[c] + ": " + src[c]->lastError();
			return run;
		}
	}
	for (int c = 0; c < 2; ++c)
		run.clock[c] = timestampClock(nodes[c]);
	run.complete = rec->waitFrames(want, seconds);
	run.cpu[1] = cpuTimes();
	for (auto &s : src)
		s->stop();
	run.seconds = monotonicSeconds() - t0;
	rec->finish();
	for (int c = 0; c < 2; ++c) {
		run.counters[c] = src[c]->v4l2Counters();
		run.fps[c] = src[c]->provenance().at("fps");
		src[c]->close();
	}
	return run;
}

// Both streams delivered, counted, monotonic and on CLOCK_MONOTONIC. "" when so.
std::string checkRun(const RigRun &run, const std::string nodes[2], const RigRecorder &rec, int64_t periodNs)
{
	for (int c = 0; c < 2; ++c) {
		const size_t n = rec.stream(c).sequences.size();
		if (run.clock[c] != "monotonic")
			return nodes[c] + " timestamps: " + run.clock[c] + ", CLOCK_MONOTONIC expected";
		if (run.counters[c].frames != n)
			return nodes[c] + ": counted " + std::to_string(run.counters[c].frames) + ", delivered " +
			       std::to_string(n);
		if (std::string bad = checkStream(rec.stream(c), periodNs, int64_t(scaled(1.0) * 1e9)); !bad.empty())
			return nodes[c] + ": " + bad;
	}
	return "";
}

bool findTwoVivids(std::string nodes[2])
{
	nodes[0] = vividCapture(0);
	nodes[1] = vividCapture(1);
	return !nodes[0].empty() && !nodes[1].empty();
}

// Puts both instances back on their webcam input.
void resetBoth(const std::string nodes[2])
{
	VividNodes first;
	if (findVivid(&first, 0))
		resetVivid(first);
	setInput(nodes[1], 0);
}

std::vector<double> offsetsMs(const std::vector<StreamPairer::Group> &groups)
{
	std::vector<double> out;
	for (const StreamPairer::Group &g : groups)
		out.push_back((g[1].timestampNs - g[0].timestampNs) / 1e6);
	return out;
}

// The pairing test's figures, for its result line.
std::string pairingDetail(const std::string nodes[2], const RigRun &run, const RigRecorder &rec, int64_t tolerance,
			  const std::vector<StreamPairer::Group> &tight, const Pairing &tightPairing, int64_t small)
{
	std::vector<double> lag[2];
	for (int c = 0; c < 2; ++c)
		for (int64_t l : rec.stream(c).lagNs)
			lag[c].push_back(l / 1e6);
	const std::vector<double> offsets = offsetsMs(rec.groups());
	auto u = [](uint64_t v) { return static_cast<unsigned long long>(v); };
	char detail[640];
	std::snprintf(detail, sizeof(detail),
		      "%s and %s YUYV 320x180 @%s/%s fps, %zu+%zu frames in %.1f s (time x%.1f), CLOCK_MONOTONIC "
		      "(callback - timestamp median %.1f/%.1f ms), driver drops %llu/%llu; tolerance %.1f ms: %zu "
		      "instants, unpaired %llu/%llu, offset median %.1f ms [%.1f, %.1f]; tolerance %.2f ms: %zu "
		      "instants, unpaired %llu/%llu; paired and counted, not calibrated (no board in vivid's patterns)",
		      nodes[0].c_str(), nodes[1].c_str(), run.fps[0].c_str(), run.fps[1].c_str(),
		      rec.stream(0).sequences.size(), rec.stream(1).sequences.size(), run.seconds, timeScale(),
		      medianOf(lag[0]), medianOf(lag[1]), u(run.counters[0].sequenceGaps), u(run.counters[1].sequenceGaps),
		      tolerance / 1e6, rec.groups().size(), u(rec.unpaired()[0]), u(rec.unpaired()[1]), medianOf(offsets),
		      *std::min_element(offsets.begin(), offsets.end()), *std::max_element(offsets.begin(), offsets.end()),
		      small / 1e6, tight.size(), u(tightPairing.unpaired[0]), u(tightPairing.unpaired[1]));
	return detail;
}


// One camera's figures: delivered, the frames lost at the driver (before the
// first delivered frame, while the stream starts, and after it), the handling.
std::string lossLine(const std::string &node, const std::string &fps, const Stream &s, const V4l2Counters &k,
		     double seconds)
{
	uint64_t inStream = 0;
	for (size_t i = 1; i < s.sequences.size(); ++i)
		inStream += s.sequences[i] - s.sequences[i - 1] - 1;
	const uint64_t lost = k.sequenceGaps, all = s.sequences.size() + lost + k.errorFrames;
	auto u = [](uint64_t v) { return static_cast<unsigned long long>(v); };
	char line[400];
	std::snprintf(line, sizeof(line),
		      " %s @%s fps: %zu delivered (%.1f fps), %llu lost at the driver of %llu (%.1f %%; %llu after the "
		      "first delivered frame; the device's %llu, starved of buffers %llu, fewest empty buffers %llu), "
		      "errors %llu, handling mean %.0f us max %.0f us;",
		      node.c_str(), fps.c_str(), s.sequences.size(), s.sequences.size() / seconds, u(lost), u(all),
		      all ? 100.0 * double(lost) / double(all) : 0.0, u(std::min(inStream, lost)), u(k.deviceGaps),
		      u(k.starvedGaps), u(k.emptyBuffersMin), u(k.errorFrames),
		      k.handled ? k.handlingNsTotal / 1e3 / k.handled : 0.0, k.handlingNsMax / 1e3);
	return line;
}

} // namespace

int testRigPairing()
{
	std::string nodes[2];
	if (!findTwoVivids(nodes))
		return result(kFail, "two vivid instances expected (n_devs=2), found '" + nodes[0] + "' '" + nodes[1] + "'");
	resetBoth(nodes);
	// The cameras are not triggered together: their phases differ by the time the
	// second took to start, and each frame's time by when vivid's thread got the
	// guest's one CPU to fill it. Small frames (YUYV 320x180, the webcam input's
	// smallest) keep that CPU mostly idle, and 10 fps keeps the offsets well inside
	// half a period.
	const int64_t periodNs = int64_t(1e9 / 10.0);
	const int64_t tolerance = periodNs / 2;
	RigRecorder rec(tolerance);
	const RigRun run = captureTogether(nodes, "?width=320&height=180&format=YUYV&fps=10", 30,
					   scaled(30.0), &rec);
	if (!run.error.empty())
		return result(kFail, run.error);
	const size_t n[2] = { rec.stream(0).sequences.size(), rec.stream(1).sequences.size() };
	if (!run.complete)
		return result(kFail, "frames " + std::to_string(n[0]) + " and " + std::to_string(n[1]) + " in " +
					     std::to_string(run.seconds) + " s, 30 each expected");
	if (std::string bad = checkRun(run, nodes, rec, periodNs); !bad.empty())
		return result(kFail, bad);

	// Half a period: every frame whose counterpart the driver did not drop pairs
	// (bar the first and last ones of the later stream).
	if (std::string bad = checkInstants(rec.groups(), rec.unpaired(), n, tolerance); !bad.empty())
		return result(kFail, "tolerance " + std::to_string(tolerance / 1e6) + " ms: " + bad);
	const size_t paired = rec.groups().size();
	const uint64_t gaps = run.counters[0].sequenceGaps + run.counters[1].sequenceGaps;
	const size_t fewest = std::min(n[0], n[1]);
	if (paired + gaps + 4 < fewest || 2 * paired <= fewest)
		return result(kFail, std::to_string(paired) + " instants of " + std::to_string(n[0]) + "/" +
					     std::to_string(n[1]) + " frames (" + std::to_string(gaps) + " dropped), offset median " +
					     std::to_string(medianOf(offsetsMs(rec.groups()))) + " ms");
	const std::vector<double> offsets = offsetsMs(rec.groups());
	std::vector<double> absOffsets;
	for (double o : offsets)
		absOffsets.push_back(std::fabs(o));
	const double medianAbsMs = medianOf(absOffsets);

	// A tolerance far below the period (a quarter of the median offset) pairs
	// fewer than half the instants: the cameras are not in step.
	const int64_t small = int64_t(medianAbsMs * 1e6 / 4);
	std::vector<StreamPairer::Group> tight;
	const Pairing tightPairing = repair(rec.order(), small, &tight);
	if (std::string bad = checkInstants(tight, tightPairing.unpaired, n, small); !bad.empty())
		return result(kFail, "tolerance " + std::to_string(small / 1e6) + " ms: " + bad);
	if (tight.size() >= paired || 2 * tight.size() > paired + 2)
		return result(kFail, "tolerance " + std::to_string(small / 1e6) + " ms paired " +
					     std::to_string(tight.size()) + ", " + std::to_string(paired) + " at " +
					     std::to_string(tolerance / 1e6) + " ms");
	resetBoth(nodes);
	return result(kPass, pairingDetail(nodes, run, rec, tolerance, tight, tightPairing, small));
}

// Two 1280x720 cameras at 30 fps (vivid's HDMI inputs at CEA 720p30 timings; its
// webcam input goes no higher than 12.5 fps at 720p) streamed together for a few
// seconds: the frames each lost at the driver (holes in the buffers' sequence
// numbers: vivid skips a number for each frame it had no queued buffer for, or
// fell behind producing) and the instants they pair into. The device's own
// losses are reported, not asserted: in a TCG guest the emulator, not calibd, sets
// what is sustained; none may be calibd's (the driver starved of buffers).
int benchRigCapture()
{
	std::string nodes[2];
	if (!findTwoVivids(nodes))
		return result(kFail, "two vivid instances expected (n_devs=2)");
	const v4l2_dv_timings hd30 = V4L2_DV_BT_CEA_1280X720P30;
	for (const std::string &node : nodes)
		if (int r = selectHdmiInput(node, hd30); r < 0)
			return result(kFail, node + ": HDMI input at 1280x720p30: " + std::strerror(-r));
	const int64_t periodNs = int64_t(1e9 / 30.0);
	RigRecorder rec(periodNs / 2);
	const double seconds = 4.0;
	const RigRun run = captureTogether(nodes, "?width=1280&height=720&format=YUYV&fps=30",
					   SIZE_MAX, seconds, &rec);
	resetBoth(nodes);
	if (!run.error.empty())
		return result(kFail, run.error);
	std::string detail = "two YUYV 1280x720 streams for " + std::to_string(int(seconds)) + " s (guest " +
			     cpuBusy(run.cpu[0], run.cpu[1]) + "):";
	bool enough = true, accounted = true;
	uint64_t starved = 0;
	for (int c = 0; c < 2; ++c) {
		const std::string line = lossLine(nodes[c], run.fps[c], rec.stream(c), run.counters[c], run.seconds);
		note(line);
		detail += line;
		enough = enough && rec.stream(c).sequences.size() >= 10;
		starved += run.counters[c].starvedGaps;
		accounted = accounted && run.counters[c].deviceGaps + run.counters[c].starvedGaps ==
						 run.counters[c].sequenceGaps;
	}
	const std::vector<double> offsets = offsetsMs(rec.groups());
	char line[160];
	std::snprintf(line, sizeof(line), " %zu instants (tolerance %.1f ms, offset median %.1f ms), unpaired %llu/%llu",
		      rec.groups().size(), periodNs / 2e6, medianOf(offsets),
		      static_cast<unsigned long long>(rec.unpaired()[0]),
		      static_cast<unsigned long long>(rec.unpaired()[1]));
	detail += line;
	if (!enough)
		return result(kFail, detail);
	if (!accounted)
		return result(kFail, "sequence gaps not all charged to the device or to calibd: " + detail);
	if (starved > 0)
		return result(kFail, std::to_string(starved) + " frames lost with no empty buffer in the driver: " + detail);
	if (std::string bad = checkRun(run, nodes, rec, periodNs); !bad.empty())
		return result(kFail, bad + "; " + detail);
	return result(kPass, detail);
}

} // namespace calibd::ktest
