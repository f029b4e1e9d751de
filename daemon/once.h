#pragma once

#include <optional>
#include <string>

#include "pipeline.h"

namespace calibd {

// Exit codes of calibd (documented in the README).
enum ExitCode {
	kExitOk = 0,          // calibration written (or daemon exited cleanly)
	kExitFailure = 1,     // runtime failure (I/O error writing the result, ...)
	kExitUsage = 2,       // usage or config error: bad flags, bad pattern, source cannot be opened
	kExitCalibration = 3, // calibration impossible: < 3 usable views, degenerate poses, solve failed
			      // (--check: the views cannot decide)
	kExitMoved = 4,       // --check: the saved calibration no longer holds
};

struct OnceRequest {
	PipelineConfig pipeline;  // the camera; pipeline.oneShot is forced on
	bool json = false;        // print one JSON object on stdout
	// --check: the calibration to check (its model, and its covariance when
	// the file had one) instead of a calibration to make; nothing is written.
	std::optional<Calibration> check;
	std::string checkPath;
};

// `calibd --once`: runs the same pipeline the daemon uses until the source ends,
// solves from the closed form, writes the YAML. Returns an ExitCode.
int runOnce(OnceRequest request);

// `calibd --once --check FILE`: the views the pipeline kept, checked against
// the saved calibration (calibration_check.h); prints the verdict (or JSON)
// and returns kExitOk (holds), kExitMoved or kExitCalibration (undecided).
int reportCheck(const OnceRequest &request, const std::vector<View> &views);

} // namespace calibd
