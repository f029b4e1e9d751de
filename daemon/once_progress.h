#pragma once

// The one updating line `calibd --once` shows on a terminal while it runs: frames
// looked at, boards found, views kept, the current RMS. Nothing when stderr is not
// a terminal (a log or a pipe gets the result alone).
#include <condition_variable>
#include <cstdio>
#include <mutex>
#include <optional>
#include <string>
#include <thread>

#include "pipeline.h"

namespace calibd {

// "412 frames looked at, 380 boards, 14 views kept, RMS 0.231 px".
std::string progressText(const PipelineCounters &counters, const std::optional<double> &rms);

class ProgressLine {
public:
	// Shows `pipeline`'s progress on `out` every `period` while it lives, when `enabled`.
	ProgressLine(const Pipeline &pipeline, FILE *out, bool enabled,
		     std::chrono::milliseconds period = std::chrono::milliseconds(250));
	ProgressLine(const ProgressLine &) = delete;
	ProgressLine &operator=(const ProgressLine &) = delete;
	~ProgressLine();

	// Stops updating and clears the line; idempotent.
	void stop();

private:
	void run();
	void show(bool last);

	const Pipeline &pipeline_;
	FILE *out_;
	const std::chrono::milliseconds period_;
	std::mutex mutex_; // guards stop_
	std::condition_variable wake_;
	bool stop_ = false;
	std::thread thread_;
};

} // namespace calibd
