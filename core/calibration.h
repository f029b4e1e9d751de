#pragma once

#include <array>
#include <map>
#include <string>
#include <vector>

#include <opencv2/core/types.hpp>

#include "camera_model.h"
#include "pattern.h"

namespace calibd {

// The board's pose in the camera frame, named as mrcal names it: rt_cam_board maps
// board coordinates into the camera's, X_cam = R(rvec) X_board + tvec.
struct RtCamBoard {
	cv::Vec3d rvec; // angle-axis
	cv::Vec3d tvec; // metres
};

// The corners of one view, in board order (k = q*cols + p).
struct ViewObservation {
	std::string name;                      // source frame name
	std::vector<cv::Point2f> imagePoints;  // pattern.cornerCount() entries, or one per id
	std::vector<int> ids = {};             // board point index of each corner, ascending; empty: all
	// Each corner's covariance, px^2 (xx, xy, yy), as the detection measured
	// it (Detection::cornerCovariance); empty, or zeros for a corner: unknown.
	// The solver weighs the corners by it (corner_weights.h).
	std::vector<cv::Vec3f> cornerCovariance = {};
};

// What the solver did. Defaults mean "not run yet".
struct SolverSummary {
	bool run = false;
	bool converged = false;   // Ceres reported convergence
	bool usable = false;      // converged AND the result passed our sanity checks
	int iterations = 0;
	double initialCost = 0.0;
	double finalCost = 0.0;
	double timeMs = 0.0;
	std::string termination;  // Ceres' termination type, or our reason
	bool warmStarted = false;

	std::string brief() const;
};

// One lens model tried by `model: auto` (model_selection.h).
struct ModelCandidate {
	LensKind kind = LensKind::OpenCv5;
	int parameters = 0;     // free intrinsics it fits
	bool ok = false;        // both halves solved and scored
	double heldOutRms = 0.0; // cross-validated, px per corner (when ok)
	std::string error;      // why not ok
	int views = 0;          // the views it was scored on: fewer than the selection's when carried over
};

// Which model `model: auto` chose and why. ran = false: the model was given
// (reason empty), or no rule could choose (reason says why).
struct ModelSelection {
	bool ran = false;
	LensKind chosen = LensKind::OpenCv5;
	std::vector<ModelCandidate> candidates; // in the order tried
	std::string reason;
	// The rule that scored the candidates: "even_odd" (each half scored under
	// the other's fit), "leave_one_out" (each view under a fit of the others,
	// on sessions too small to halve); empty when none ran.
	std::string rule;
	int views = 0; // the views the candidates were fitted on
	// How far above the best held-out RMS (relative) a candidate with fewer
	// parameters may be and still be chosen.
	double toleranceFraction = 0.0;
};

// A lens model that fits views the model asked for does not (a failed solve,
// or one above the stop rule's RMS): what to ask for instead.
struct ModelSuggestion {
	LensKind kind = LensKind::OpenCv5;
	double rms = 0.0; // its fit of the same views, px
	int views = 0;

	// "the fisheye model fits these views at 0.52 px: --model fisheye (model: fisheye in a config)"
	std::string text() const;
};

// A calibration result.
struct Calibration {
	CameraModel model;
	// Standard deviations of the intrinsics, indexed like CameraModel::params
	// (fixed parameters have 0). Covariance of the intrinsics block with the poses
	// marginalized, scaled by the residual variance.
	std::array<double, CameraModel::kIntrinsicCount> stddev{};
	// Covariance of the intrinsics, row-major kIntrinsicCount^2 (0 rows/cols for fixed ones).
	std::vector<double> covariance;
	// The per-coordinate corner noise variance that covariance is scaled by
	// (sum of squared residuals / degrees of freedom), px^2; 0 without one.
	double noiseVariance = 0.0;

	double rms = 0.0;                   // over the corners kept (cornersUsed), px
	std::vector<double> perViewRms;     // one per view used, over its kept corners, px
	std::vector<std::string> viewNames; // the views used, in order
	std::vector<RtCamBoard> poses;       // rt_cam_board, one per view used
	int cornersUsed = 0;

	// The outlier pass (CalibratorOptions::outlierSigma). Defaults mean "none
	// dropped" (also when the pass is off).
	// Corners left out of the fit, those of dropped views included.
	int outliersDropped = 0;
	// One per view used (like viewNames): the ids k of its corners left out, ascending.
	std::vector<std::vector<int>> perViewDroppedCorners;
	// Views left out of the fit as a whole (their residuals far above the
	// others'), by name, in input order; none of them is in viewNames.
	std::vector<std::string> droppedViews;
	// The residual norm beyond which a corner was dropped, px (0: pass off).
	double outlierThresholdPx = 0.0;
	// Views the start could not pose (the board behind the camera under the
	// closed form and under the intrinsics the other views gave), by name, in
	// input order: left out of this solve, not judged; none is in viewNames.
	std::vector<std::string> unposedViews;

	PatternSpec pattern;
	SolverSummary summary;
	// How the lens model was chosen (model: auto), or ran = false.
	ModelSelection modelSelection;
	// Free-form provenance written into the YAML (source, controls, software, ...).
	std::map<std::string, std::string> provenance;
};

} // namespace calibd
