#pragma once

#include <atomic>
#include <string>
#include <optional>
#include <vector>

#include <opencv2/core/types.hpp>

#include "calibrator.h"

namespace calibd {

struct CrossValidationOptions {
	// Image grid the two models are compared on (see gridPixel()).
	int gridCols = 16;
	int gridRows = 12;
	// Fit the rotation between the two camera frames before comparing.
	bool alignRotation = true;
	// Fewest views in each half.
	int minViewsPerHalf = 4;
};

// The held-out check, mrcal style: calibrate on the even and on the odd views
// separately and compare. When the model fits and the views constrain it, the
// two halves agree to within their uncertainty; a difference much larger than
// the projection uncertainty means a model that does not fit (wrong distortion
// model, a moved lens, a bad board) or too few informative views.
struct CrossValidation {
	bool valid = false;
	std::string error;            // why not valid
	int evenViews = 0;
	int oddViews = 0;
	// |project_odd(rot(ray_even(u))) - u| over the image grid, px, with the
	// rotation that best aligns the two camera frames (as mrcal's projection
	// diff fits one): a principal point that moves with a common rotation of
	// the boards is no disagreement.
	double meanDiffPx = 0.0;
	double worstDiffPx = 0.0;
	cv::Point2d worstAt;
	// The 1-sigma of that difference the two halves' own covariances predict
	// (two independent calibrations: the sum of their covariances, through
	// the same aligned grid as the projection uncertainty), mean and worst
	// over the grid, px; false when a half has no covariance. A difference
	// well above it is one the uncertainty does not explain.
	bool predicted = false;
	double predictedMeanDiffPx = 0.0;
	double predictedWorstDiffPx = 0.0;
	// Reprojection RMS of each half's views under the other half's intrinsics
	// (each view's pose re-fitted under those intrinsics), px per corner.
	double rmsEvenUnderOdd = 0.0;
	double rmsOddUnderEven = 0.0;
	// Each half's own RMS, for comparison.
	double rmsEven = 0.0;
	double rmsOdd = 0.0;
};

// Runs the two solves (with `calibrator`'s options) and compares them.
CrossValidation crossValidate(const Calibrator &calibrator, const PatternSpec &pattern, cv::Size imageSize,
			      const std::vector<ViewObservation> &views, const CrossValidationOptions &options = {},
			      const std::atomic<bool> *cancel = nullptr);

// The held-out views' poses of one scoring, for the next to start from: by
// the view's place, with its first corner to tell it is still the same view.
struct HeldOutPoses {
	struct Entry {
		cv::Point2f first;
		size_t corners = 0;
		RtCamBoard pose;
	};
	std::vector<std::optional<Entry>> byPlace;
};

// Reprojection RMS of `views` under `model`, each view's pose fitted under it
// (least squares on the model's own residuals, started from the pose in
// `poses` when it holds one for the view, else from a planar PnP; `poses`
// then gets the fitted ones). Negative when no view gives a pose.
double heldOutRms(const CameraModel &model, const PatternSpec &pattern, const std::vector<ViewObservation> &views,
		  HeldOutPoses *poses = nullptr);

// project_b(rot(ray_a(u))) - u over a grid of pixels u (see gridPixel()), with
// `rot` the rotation that minimizes the differences when alignRotation (a
// rotation of the camera frame is no error of the projection), identity
// otherwise: over the pixels `alignAt` when given (where the boards were, as
// ProjectionGrid fits its rotation: alignmentPixels()), else over the grid.
// False when no grid point maps.
bool projectionDifferences(const CameraModel &a, const CameraModel &b, int cols, int rows, bool alignRotation,
			   std::vector<cv::Point2d> *pixels, std::vector<cv::Point2d> *diffs,
			   const std::vector<cv::Point2d> &alignAt = {});

// Every n-th corner of the views, about 400 of them: where the boards were,
// for the rotation fit of a model difference (as the uncertainty's, alignmentPixels()).
std::vector<cv::Point2d> seenPixels(const std::vector<ViewObservation> &views);

// Mean and worst norm (and where) of projectionDifferences()' output, px.
void summarizeDifferences(const std::vector<cv::Point2d> &pixels, const std::vector<cv::Point2d> &diffs, double *mean,
			  double *worst, cv::Point2d *worstAt);

// Mean and worst norm of projectionDifferences(), px.
bool modelDifference(const CameraModel &a, const CameraModel &b, int cols, int rows, bool alignRotation,
		     double *mean, double *worst, cv::Point2d *worstAt, const std::vector<cv::Point2d> &alignAt = {});

} // namespace calibd
