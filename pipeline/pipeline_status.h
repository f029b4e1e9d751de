#pragma once

// What one camera's pipeline reports, as typed values: its state, counters, the last
// frame's decision and its status. The protocol (protocol/protocol_payloads.h) turns
// them into JSON; nothing here knows a wire format.
#include <cstdint>
#include <map>
#include <optional>
#include <string>

#include "assessment.h"
#include "calibration.h"
#include "calibrator.h"

namespace calibd {

enum class PipelineState { Idle, Opening, Capturing, Reconnecting, Finished, Done, Failed };

// "idle", "opening", "capturing", "reconnecting", "finished", "done", "failed".
const char *pipelineStateName(PipelineState s);

// A camera's frame counters, the same names in status, the frames event, `--once
// --json` and the README ("frames": {delivered, skipped, processed, detected, kept}).
struct FrameCounts {
	uint64_t delivered = 0; // handed over by the source
	uint64_t skipped = 0;   // replaced in the latest-frame slot before the worker took them
	uint64_t processed = 0; // looked at by the detector
	uint64_t detected = 0;  // with the board found
	uint64_t kept = 0;      // views in the store now
};

// The frame counters and the gate's decisions by reason (gateReasonNames()).
struct PipelineCounters {
	FrameCounts frames;
	std::map<std::string, uint64_t> decisions;
};

// The last frame the detector looked at: "last_frame" of a camera's status.
struct LastFrame {
	uint64_t sequence = 0;
	bool found = false;   // the board was found
	std::string decision; // the gate's reason, a name of gateReasonNames()
};

// One camera's status, gathered under the pipeline's locks (Pipeline::status()).
struct CameraStatus {
	std::string name;
	std::string source; // the source URI
	std::string pattern;
	std::string output;
	FrameCounts frames;
	std::optional<std::map<std::string, uint64_t>> sourceCounters; // none while no source is open
	PipelineState state = PipelineState::Idle;
	std::string stateMessage;
	size_t views = 0;
	bool fromDisk = false;               // views and calibration come from the state directory
	std::optional<std::string> identity; // the camera's stable identity, once known
	std::map<std::string, uint64_t> decisions; // gate decisions by reason
	double detectMedianMs = 0.0;
	double solveMedianMs = 0.0;
	double solveLastMs = 0.0;
	std::optional<Calibration> calibration;
	bool done = false;
	std::optional<Assessment> assessment;
	std::optional<CalibrationError> calibrationError; // the last solve's failure
	std::string persistError;           // journal or output write errors, "" when none
	std::optional<LastFrame> lastFrame; // none before the first frame
};

} // namespace calibd
