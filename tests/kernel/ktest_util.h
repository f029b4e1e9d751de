#pragma once

// Helpers for the tests that run inside the qemu guest against vivid and vimc.

#include <cstdint>
#include <cstdio>
#include <string>
#include <vector>

#include <linux/videodev2.h>

#include "frame_source.h"

namespace calibd::ktest {

// Exit codes the guest init understands.
constexpr int kPass = 0;
constexpr int kFail = 1;
constexpr int kSkip = 77;

// Prints "DETAIL: ..." (the init keeps the last one as the result detail) and
// returns `code`, so a test can `return result(kFail, "...")`.
int result(int code, const std::string &detail);
void note(const std::string &line);

struct VividNodes {
	std::string capture; // video capture node
	std::string output;  // video output node
};
// Finds the capture and output nodes of vivid instance `instance` (bus info
// "platform:vivid-00N") among /dev/video*; false when it is absent. The guest
// loads two instances: 0 with every node type, 1 with a capture node only (its
// output is left empty).
bool findVivid(VividNodes *nodes, int instance = 0);
// The capture node of vivid instance `instance`, or "" when absent.
std::string vividCapture(int instance);

// Raw ioctls the tests need beyond the driver under test. Return 0 or -errno.
int setInput(const std::string &node, unsigned input);
int setOutput(const std::string &node, unsigned output);
int setDvTimings640x480(const std::string &node, bool output);
// Selects the capture node's first HDMI input and sets its DV timings (for a
// 1280x720p30 camera: V4L2_DV_BT_CEA_1280X720P30). vivid's HDMI input runs at the
// timings' frame rate, its webcam input at most 12.5 fps at 1280x720.
int selectHdmiInput(const std::string &node, const v4l2_dv_timings &timings);
// Sets a control by its normalized name ("loop_video", "disconnect").
int setControlByName(const std::string &node, const std::string &name, int32_t value);
// Puts vivid back into its default webcam input state.
void resetVivid(const VividNodes &nodes);

double monotonicSeconds();
int64_t monotonicNowNs();

// How many times slower this machine runs now than an idle guest on CI's kind of
// machine (at least 1): a fixed CPU workload timed against kIdleWorkloadMs, or
// CALIBD_KTEST_TIME_SCALE when set (the guest init measures once per test and
// passes it down). Every time limit is multiplied by it: a starved emulator must
// not fail a test, only report slower figures.
double timeScale();
inline double scaled(double seconds) { return seconds * timeScale(); }
// The scale measured now, ignoring CALIBD_KTEST_TIME_SCALE; *workload gets the
// workload's median time, ms (the "speed" command prints both).
double measuredTimeScale(double *workload = nullptr);

// The guest's idle time so far (/proc/stat's idle and iowait, clock ticks: with
// a tickless kernel measured at each idle entry and exit, not sampled on the tick
// as user and system time are) and when it was read.
struct CpuTimes {
	uint64_t idleTicks = 0;
	double seconds = 0.0; // monotonicSeconds()
};
CpuTimes cpuTimes();
// "CPU busy B %" between two readings, over every CPU of the guest.
std::string cpuBusy(const CpuTimes &from, const CpuTimes &to);

// A FrameSource callback sink that records sequences, sizes and events.
struct CaptureLog {
	std::vector<uint64_t> sequences;
	std::vector<int64_t> timestamps;
	int width = 0, height = 0;
	bool sizeMismatch = false;
	std::vector<FrameSource::Event> events;
	std::string lastEventMessage;
};

} // namespace calibd::ktest
