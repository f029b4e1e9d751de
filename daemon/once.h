#pragma once

#include <string>

#include "pipeline.h"

namespace calibd {

// Exit codes of calibd (documented in the README).
enum ExitCode {
	kExitOk = 0,          // calibration written (or daemon exited cleanly)
	kExitFailure = 1,     // runtime failure (I/O error writing the result, ...)
	kExitUsage = 2,       // usage or config error: bad flags, bad pattern, source cannot be opened
	kExitCalibration = 3, // calibration impossible: < 3 usable views, degenerate poses, solve failed
};

struct OnceRequest {
	PipelineConfig pipeline;  // the camera; pipeline.oneShot is forced on
	bool json = false;        // print one JSON object on stdout
};

// `calibd --once`: runs the same pipeline the daemon uses until the source ends,
// solves from the closed form, writes the YAML. Returns an ExitCode.
int runOnce(OnceRequest request);

} // namespace calibd
