#pragma once

// A simulated operator for the virtual camera (virtual_camera.h): holds the
// board about a second with hand tremor, then reads the pipeline's status
// JSON and moves the board, over about a second, to where the guidance asks
// (assessment.guidance: target_px, tilt_deg.about_x/about_y, distance_m),
// and holds it there; again, until the status says done or the time is up.
// The guidance's numbers become a pose through the TRUE camera, as
// hypotheticalViews() builds its poses: the board's centre on the ray of
// target_px at depth distance_m, tilted about its own x then y axis. Until
// there is guidance (before the first calibrations) it runs a short fixed
// opening: the centre, facing the camera, then tilted each way.

#include <atomic>
#include <cstdint>
#include <functional>
#include <random>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "calibration.h"
#include "camera_model.h"
#include "pattern.h"
#include "virtual_camera.h"

namespace calibd::testing {

// Hand tremor: a slow random wobble of the board about its held pose (each
// translation and rotation component a first-order autoregressive process,
// so consecutive frames differ by a fraction of the amplitude). Seeded.
class Tremor {
public:
	Tremor(double translationM, double rotationDeg, uint32_t seed);
	RtCamBoard apply(const RtCamBoard &held); // the next frame's pose
private:
	double translation_, rotation_;
	std::mt19937 rng_;
	double state_[6] = {};
};

struct OperatorOptions {
	int moveFrames = 30;          // ~1 s from one place to the next
	int holdFrames = 30;          // ~1 s held
	double exposureFrames = 0.5;  // shutter open for this part of a frame period (motion blur)
	double tremorM = 0.0003;      // amplitude of the tremor, 0.3 mm
	double tremorDeg = 0.05;      // and 0.05 degrees
	double maxSeconds = 180.0;    // simulated time after which the operator gives up
	double openingTiltDeg = 35.0; // tilts of the opening script
	uint32_t seed = 14;
};

class SimulatedOperator {
public:
	// Returns the status JSON (Pipeline::status()) once the pipeline has
	// looked at every frame delivered so far. Called at the end of each hold
	// on the virtual camera's thread.
	using StatusReader = std::function<nlohmann::json()>;

	// `distance`: the opening's board depth, m.
	SimulatedOperator(const CameraModel &truth, const PatternSpec &pattern, double distance,
			  const OperatorOptions &options, StatusReader read);

	// The virtual camera's script: frame `index`'s exposure; false once done or out of time.
	bool next(uint64_t index, Exposure *exposure);

	struct Step {
		std::string source; // "opening" or the guidance's text
		cv::Point2d target;
		double tiltAboutXDeg, tiltAboutYDeg, distance;
		uint64_t frame;     // where the move there began
	};
	// Read these once ended() (next() returned false): they are the camera thread's until then.
	const std::vector<Step> &steps() const { return steps_; }
	bool sawDone() const { return sawDone_; }
	bool ended() const { return ended_.load(); }

	// The pose the guidance's numbers mean through `camera` (see above).
	static RtCamBoard poseFor(const CameraModel &camera, const PatternSpec &pattern, const cv::Point2d &target,
				 double distance, double tiltAboutXDeg, double tiltAboutYDeg);

private:
	bool advance(uint64_t index, Exposure *exposure);
	bool planNext(uint64_t index); // at the end of a hold
	void planStep(const Step &s);

	const CameraModel truth_;
	const PatternSpec pattern_;
	const double distance_;
	const OperatorOptions options_;
	const StatusReader read_;
	Tremor tremor_;
	std::vector<Step> steps_;
	size_t opening_ = 0;  // opening poses used
	RtCamBoard from_, to_; // the move under way (from_ == to_ while held)
	int phaseFrame_ = 0;  // frames into the move + hold of the current step
	bool sawDone_ = false;
	bool started_ = false;
	std::atomic<bool> ended_{ false };
};

} // namespace calibd::testing
