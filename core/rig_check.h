#pragma once

// Whether a saved rig calibration still holds: each camera checked as one
// (calibration_check.h), and the rig's consistency — at every instant a
// camera and the reference both see the board, the board's pose in each
// (the saved intrinsics held fixed) gives that camera's pose in the rig; the
// mean of those, against the saved T_cam_ref, in its own standard error (a
// camera knocked on the rig moves the mean, not the spread).
#include <string>
#include <vector>

#include "calibration_check.h"
#include "rig_calibration.h"

namespace calibd {

struct RigCheckOptions {
	CalibrationCheckOptions camera;
	// The mean offset, in its standard errors, beyond which a pose moved.
	double movedSigma = 3.0;
	// Offsets below these are no move anyone would act on: 0.05 degrees
	// (0.6 px of row disparity at f = 700 px) and 0.5 mm.
	double noticeableDeg = 0.05;
	double noticeableMm = 0.5;
	int minInstants = 3;  // instants seen with the reference, for a pose verdict
};

struct RigPoseCheck {
	CheckVerdict verdict = CheckVerdict::Undecided;
	std::string reason;
	int instants = 0;              // seen by this camera and the reference, both posed
	double rotationDeg = 0.0;      // |mean rotation offset| from the saved T_cam_ref
	double translationMm = 0.0;    // |mean translation offset|
	double rotationSeDeg = 0.0;    // its standard error (spread / sqrt(instants))
	double translationSeMm = 0.0;
};

struct RigCheck {
	CheckVerdict verdict = CheckVerdict::Undecided; // moved if any camera or pose moved
	std::vector<CalibrationCheck> cameras;          // one per camera
	std::vector<RigPoseCheck> poses;                // one per camera; [0] the reference (holds)
};

// `saved` cameras with their saved rtCamRef (camera 0 the reference);
// `views` as the joint solve takes them.
RigCheck checkRig(const std::vector<Calibration> &saved, const std::vector<RtCamBoard> &rtCamRef,
		  const Calibrator &calibrator, const PatternSpec &pattern, const std::vector<RigView> &views,
		  const RigCheckOptions &options = {});

// The saved rig of a camchain with `cameras` cameras: each camera's model and
// its pose in the rig (the chain T_cn_cnm1 composed from cam0). False with the
// file and what is wrong in *why.
bool readSavedRig(const std::string &path, size_t cameras, std::vector<Calibration> *saved,
		  std::vector<RtCamBoard> *rtCamRef, std::string *why);

} // namespace calibd
