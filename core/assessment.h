#pragma once

#include <string>
#include <vector>

#include "calibration.h"
#include "coverage.h"
#include "pattern.h"
#include "uncertainty.h"
#include "view.h"

namespace calibd {

// When a calibration is good enough to stop collecting views. The criteria are
// alternatives: the first one met ends the collection.
struct StopOptions {
	// Main criterion: the worst 1-sigma projection uncertainty over the image
	// (see projectionUncertainty()) below this, px. 0.1 px is a careful
	// calibration; 0.2-0.3 px is enough for most robotics. 0 disables it.
	double targetUncertaintyPx = 0.1;
	// With the target above, also require the four corner cells of the coverage
	// grid to hold corners: a model fitted without the image corners says
	// little about them, whatever its covariance claims.
	bool requireImageCorners = true;
	// Alternative: the largest relative standard deviation of fx and fy
	// (sigma_f / f) below this. 0 disables it. 0.002 is OpenCV's interactive
	// calibration's kind of figure.
	double maxRelativeFocalSigma = 0.0;
	// View budget: stop at this many views whatever the uncertainty. 0: no budget.
	int maxViews = 0;
	// Never stop with fewer views than this (k1..k3 need spread; a handful
	// of views can look certain and still be wrong).
	int minViews = 8;
	// Never stop (and flag the result) while the reprojection RMS is above
	// this, px: a sharp, flat board gives 0.1-0.5 px; more means the board is
	// bent, the pattern or square size is wrong, corners are blurred, or the
	// lens needs another model, and the covariance behind the uncertainty
	// no longer means anything. 0 disables the check.
	double maxRmsPx = 1.0;
	// Grid and distance of the projection uncertainty.
	UncertaintyOptions uncertainty;
	// The coverage grid (its corner cells are the ones checked).
	CoverageOptions coverage;
	// Guidance: the distance of the hypothetical views, metres; <= 0 uses the
	// median board distance of the calibration.
	double guidanceDistance = 0.0;
	// Guidance: the tilt of the hypothetical views, degrees.
	double guidanceTiltDeg = 40.0;
	// Guidance: a hypothetical view whose corners lie within this mean
	// distance of a kept view's is not asked for: the gate refuses it as a
	// duplicate (QualityOptions::duplicatePx; the pipeline sets it from its
	// gate), px. 0 asks for any.
	double guidanceDuplicatePx = 3.0;

	bool isValid(std::string *error) const;
};

// What would help most: the hypothetical view (image region, tilt, distance)
// that lowers the worst projection uncertainty the most.
struct Guidance {
	bool valid = false;
	std::string region;     // "top-left corner", "centre", "right edge", ...
	cv::Point2d target;     // pixel the board's centre should be at
	double tiltAboutXDeg = 0.0; // positive: bottom edge away
	double tiltAboutYDeg = 0.0; // positive: left edge away
	double distance = 0.0;  // metres
	double predictedWorstPx = 0.0; // worst uncertainty with that view added
	double gain = 0.0;      // relative drop of the worst uncertainty
	std::string text;       // the sentence for the operator
	RtCamBoard pose;         // the hypothetical view's pose (rt_cam_board)
	// The board's outer corners at that pose under the calibration, image px:
	// top-left, top-right, bottom-right, bottom-left; empty when not computable.
	std::vector<cv::Point2d> outline;
};

// The assessment of one calibration, made after each solve.
struct Assessment {
	bool done = false;
	// Which criterion ended it: "uncertainty", "focal_sigma", "view_budget";
	// empty while not done.
	std::string stopReason;
	// Why not done yet, for the operator ("worst uncertainty 0.21 px > 0.10 px
	// at (0, 479)", "no corners in the bottom-left corner", ...).
	std::vector<std::string> missing;
	// What is wrong with the calibration itself, done or not ("reprojection
	// RMS 1.52 px > 1.00 px: ..."). Written with the result.
	std::vector<std::string> warnings;
	int views = 0;
	double maxRelativeFocalSigma = 0.0;
	ProjectionUncertainty uncertainty;
	Coverage coverage;
	Guidance guidance;      // valid only while not done

	explicit Assessment(Coverage c) : coverage(std::move(c)) {}

	std::string brief() const;
};

// Assesses `calib` (the latest solve) with the views kept so far. `kept` may
// hold views the calibration has not used yet; they count for coverage.
// `suggestion` (suggestLensModel()), when the lens model is the likely cause
// of an RMS above maxRmsPx or of an unusable solve, is named in the warning.
Assessment assessCalibration(const PatternSpec &pattern, const Calibration &calib, const std::vector<View> &kept,
			     const StopOptions &options, const ModelSuggestion *suggestion = nullptr);

// The 9 image regions the guidance names: where the board's centre is asked
// for, as fractions of the image's width and height.
struct GuidanceRegion {
	const char *name; // "top-left corner", ...
	double fx;
	double fy;
};
extern const GuidanceRegion kGuidanceRegions[9];

// How the guidance says a tilt about the board's own axes, degrees ("tilted
// ~40° about its vertical axis, left edge away"); `facing` when untilted.
std::string tiltDescription(double aboutXDeg, double aboutYDeg, const char *facing);

// A view the guidance can ask for: the board centred on one of 9 image regions
// (slid towards the centre until all of it is in the image), facing the camera
// or tilted about one of its axes. A ChArUco board, which may be seen in part,
// slides only until half of its corners are in view: the view holds those (ids)
// and reaches further into the image's corners and edges.
struct HypotheticalView {
	const char *region;     // "top-left corner", ...
	cv::Point2d target;     // pixel the board's centre is on
	double tiltAboutXDeg;
	double tiltAboutYDeg;
	RtCamBoard pose;
	std::vector<int> ids = {}; // the corners in view, as Detection::ids; empty: all
};

// The pose of the board with its centre at `centre` (camera frame, metres),
// tilted about its own x then y axes as the guidance asks (HypotheticalView).
RtCamBoard boardPoseAt(const PatternSpec &pattern, const cv::Vec3d &centre, double aboutXDeg, double aboutYDeg);

// The outer corners of the board's squares (the outermost inner corners one
// square further out) at `pose` under `model`: top-left, top-right,
// bottom-right, bottom-left, in pixels. Empty when a corner is behind the
// camera or does not project to a finite pixel.
std::vector<cv::Point2d> boardOutline(const PatternSpec &pattern, const CameraModel &model, const RtCamBoard &pose);

// The 9 regions x 5 tilts (none, +-tiltDeg about each axis) at `distance`;
// those that cannot be fitted into the image are left out.
std::vector<HypotheticalView> hypotheticalViews(const PatternSpec &pattern, const CameraModel &model, double distance,
						double tiltDeg);

// What one hypothetical view would leave: the worst and mean 1-sigma
// projection uncertainty over a grid once its information is added.
struct HypothesisOutcome {
	HypotheticalView view;
	double worstPx = 0.0;
	double meanPx = 0.0;
};

// True when `h`, projected through `model`, is what the gate refuses as a
// duplicate of one of `kept` (mean corner distance below thresholdPx, see
// findDuplicate()); false when thresholdPx <= 0.
bool duplicatesKeptView(const PatternSpec &pattern, const CameraModel &model, const HypotheticalView &h,
			const std::vector<View> &kept, double thresholdPx);

// The outcome of each of hypotheticalViews(pattern, model, distance, tiltDeg)
// added to `info` (the information the intrinsics rest on now) with corner
// noise variance `noiseVariance`, over `grid`. The guidance and the gate's
// best-hypothesis gain both rank these; views whose outcome cannot be
// computed or is not finite are left out.
std::vector<HypothesisOutcome> hypothesisOutcomes(const PatternSpec &pattern, const CameraModel &model,
						  double distance, double tiltDeg, const IntrinsicMatrix &info,
						  double noiseVariance, const IntrinsicMask &mask,
						  const ProjectionGrid &grid);

// The distance the guidance's views are at (the depth of the board's centre):
// `requested` if > 0, else the median depth of the calibration's board
// centres, else one where the board is a third of the image wide.
double guidanceDistance(const PatternSpec &pattern, const Calibration &calib, double requested);

// The best next view for `calib` among a fixed set of hypotheses (9 image
// regions x 5 tilts at one distance). Exposed for tests; assessCalibration()
// calls it while not done.
Guidance guideNextView(const PatternSpec &pattern, const Calibration &calib, const std::vector<View> &kept,
		       const StopOptions &options);

} // namespace calibd
