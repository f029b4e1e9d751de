#pragma once

// Helpers for the tests that run inside the qemu guest against vivid and vimc.

#include <cstdint>
#include <cstdio>
#include <string>
#include <vector>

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
// Finds vivid's capture and output nodes among /dev/video*; false when vivid is absent.
bool findVivid(VividNodes *nodes);

// Raw ioctls the tests need beyond the driver under test. Return 0 or -errno.
int setInput(const std::string &node, unsigned input);
int setOutput(const std::string &node, unsigned output);
int setDvTimings640x480(const std::string &node, bool output);
// Sets a control by its normalized name ("loop_video", "disconnect").
int setControlByName(const std::string &node, const std::string &name, int32_t value);
// Puts vivid back into its default webcam input state.
void resetVivid(const VividNodes &nodes);

double monotonicSeconds();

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
