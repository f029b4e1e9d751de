#pragma once

// Between a daemon's cameras and its rigs: each camera's pipeline hands its
// still detections to the hub (PipelineConfig::onStillDetection), which offers
// them to every rig the camera is in; a rig asks the hub for a camera's own
// calibration. Cameras come and go (a reload restarts a changed camera): the
// hub holds each by name, under one mutex held only to look up (never during a
// solve, a detection or I/O).
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include "calibration.h"
#include "detection.h"

namespace calibd {

class Pipeline;
struct RigStatus;
class RigSession;

class RigHub {
public:
	// The pipeline now running camera `name` (nullptr: none).
	void setCamera(const std::string &name, std::shared_ptr<Pipeline> pipeline);
	// A rig, and the index in it of each of its cameras (by RigConfig::cameras).
	void addRig(std::shared_ptr<RigSession> rig);
	void clearRigs();

	// What a camera's pipeline calls with a still detection (any thread).
	void offer(const std::string &camera, const Detection &det) const;
	// Each camera's pipeline state in s->cameras and, for those a rig cannot take
	// instants from now (stopped, opening, reconnecting, failed, or not running),
	// s->attention naming them and why.
	void addCameraStates(RigStatus *s) const;
	// Camera `name`'s own latest calibration.
	std::optional<Calibration> calibrationOf(const std::string &name) const;
	// The detection callback for camera `name`'s PipelineConfig: null when it is in no rig.
	std::function<void(const Detection &)> feedFor(const std::string &name,
						       const std::vector<std::string> &rigCameras) const;

private:
	mutable std::mutex mutex_;
	std::map<std::string, std::shared_ptr<Pipeline>> cameras_;
	std::vector<std::shared_ptr<RigSession>> rigs_;
};

} // namespace calibd
