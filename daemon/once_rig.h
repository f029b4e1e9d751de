#pragma once

// `calibd --once --rig NAME=URI,NAME=URI...`: the cameras of a rig calibrated
// together over recordings. Each camera runs the same pipeline as `--once` (every
// board it finds kept), its own calibration is the rig's start, the views pair
// into instants by file name (the same instant is the same name in each camera's
// folder), and the joint solve (core/rig_calibration.h) gives each camera's pose
// in the rig. Writes the rig's OpenCV file to the output, Kalibr's camchain and
// each camera's ROS camera_info beside it.
#include <string>
#include <utility>
#include <vector>

#include "pipeline.h"

namespace calibd {

struct OnceRigRequest {
	std::vector<PipelineConfig> cameras; // the first is the reference
	std::string output;                  // the rig's OpenCV YAML ("" = none)
	bool json = false;
	// --check CAMCHAIN: the saved rig (Kalibr's camchain, one camera per
	// camera in order) checked against the recordings instead; nothing written.
	std::string checkPath;
};

// Parses "left=replay:DIR/left,right=replay:DIR/right" into (name, URI) pairs, in
// order; false with the reason for a malformed list, a bad or repeated name, or
// fewer than two cameras.
bool parseRigCameras(const std::string &spec, std::vector<std::pair<std::string, std::string>> *cameras,
		     std::string *why);

// Returns an ExitCode (once.h).
int runOnceRig(OnceRigRequest request);

} // namespace calibd
