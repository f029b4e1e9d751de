#pragma once

// What the calibrator's parts share (core/calibrator*.cpp; not installed, not
// for other modules): the fit one calibrate() call works on, and the steps
// that change it — starts (calibrator_start.cpp), refinements
// (calibrator_refine.cpp) and the outlier pass (calibrator_outliers.cpp).
#include <array>
#include <atomic>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <ceres/ceres.h>

#include "calibrator.h"
#include "reprojection_cost.h"

namespace calibd::calibrator_fit {

using Pose = std::array<double, 6>; // angle-axis (3), t (3)
using Intrinsics = std::array<double, CameraModel::kIntrinsicCount>;
using Corner = ReprojectionCost::Corner;
using Code = CalibrationError::Code;
// A step's outcome: nothing, or why the calibration cannot be made.
using Failure = std::optional<CalibrationError>;

// A view needs this many corners to keep its own pose well determined (and a
// boards of 4-5 corners are whole views: they keep all of theirs).
constexpr size_t kMinCornersPerView = 6;

// The corners of one view that take part in the fit.
struct ViewData {
	std::string name;
	int index = 0;               // position in the caller's views
	std::vector<Corner> corners; // inliers
	std::vector<int> cornerIds;  // k of each inlier
	// Each corner's measured covariance (ViewObservation::cornerCovariance),
	// one per corner; zeros: unknown; empty: none.
	std::vector<cv::Vec3f> covariance;
};

// What one calibrate() call works on: the views in the fit, their parameters
// and cost functions (one per view), and what the refinements did so far.
struct Fit {
	LensKind kind = LensKind::OpenCv5;
	std::vector<ViewData> views; // in the caller's order
	// Views the start could not pose (the board behind the camera under its
	// intrinsics), out of the fit; in the caller's order.
	std::vector<ViewData> aside;
	cv::Size imageSize;
	Intrinsics intr{};
	std::vector<Pose> poses;
	std::vector<std::unique_ptr<ceres::CostFunction>> costs;
	bool warm = false;
	// Intrinsics the fit holds at their values beyond the options' fixed ones
	// (the rational model's cubic terms once its fold was kept out of the image).
	std::vector<int> held;
	// The typical corner's variance per axis the corners were weighed against
	// (weighCorners), px^2; 0: unweighted.
	double cornerFloor = 0.0;
	int refinements = 0;
	int iterations = 0;
	double initialCost = 0.0;          // of the first refinement
	ceres::Solver::Summary last;       // of the last refinement
};

// What the outlier pass left out, by position in the caller's views.
struct Dropped {
	explicit Dropped(size_t views)
		: corners(views), whole(views, false)
	{
	}
	std::vector<std::vector<int>> corners; // ids k of single corners dropped
	std::vector<bool> whole;               // the view left the fit
	double thresholdPx = 0.0;
};

CalibrationError failure(Code code, std::string message);
bool finite(const double *p, size_t n);
// The parameters held constant: those the options fix and those the lens kind
// does not use (the tangential terms and k3 exist in the OpenCV kinds only).
std::vector<int> fixedIndices(const CalibratorOptions &o);
// The number of intrinsics a solve with these options estimates.
int freeCount(const CalibratorOptions &o);
int minViewCount(const CalibratorOptions &o);
Pose toPose(const RtCamBoard &p);
RtCamBoard toBoardPose(const Pose &p);
// True when every corner of the board lies in front of the camera.
bool inFront(const Pose &pose, const std::vector<Corner> &corners);
// A pose the fit may start from or end with: a fisheye sees boards that reach
// behind the camera plane, the OpenCV kinds only boards in front of it.
bool poseUsable(LensKind kind, const Pose &pose, const std::vector<Corner> &corners);
// A view's pose under a known model by estimatePoseRobust() (corners with the
// wrong id do not bend it); nullopt when it puts the board behind the camera.
std::optional<Pose> robustPose(const CameraModel &model, const ViewData &v);
// Residuals of one view at the given parameters (2 per corner).
std::vector<double> viewResiduals(const ceres::CostFunction &cost, const Intrinsics &intr, const Pose &pose,
				  bool *ok);

// Weighs the corners by their measured covariances (calibrator_weights.cpp,
// corner_weights.h) against the residuals' variance of the fit so far
// (unweighted), and refines the fit again; nothing changes when no corner has
// a covariance or none is placed worse than the residuals show, and the fit
// stays unweighted when the weighted refinement does not converge.
Failure weighCorners(const CalibratorOptions &o, const std::atomic<bool> *cancel, Fit *fit);

// Starts (calibrator_start.cpp): from a previous result of this camera and
// pattern (false: it does not fit; start from the closed form), or from the
// closed form and the kind's candidate starts.
bool startFromPrevious(const Calibration &prev, const CalibratorOptions &o, const PatternSpec &pattern,
		       cv::Size imageSize, Fit *fit);
Failure startFromClosedForm(const CalibratorOptions &o, cv::Size imageSize, Fit *fit);
// Moves the views not `posed` (one flag per view of the fit) aside, with their
// poses; fails, naming the first of them, when fewer than the fit needs stay.
Failure setAside(const CalibratorOptions &o, const std::vector<bool> &posed, const std::string &why, Fit *fit);
// Poses the views set aside under the intrinsics the posed views give (the fit
// refined on them first) and puts those now in front of the camera back into
// the fit; the others stay aside.
Failure poseSetAside(const CalibratorOptions &o, cv::Size imageSize, const std::atomic<bool> *cancel, Fit *fit);
// A cold start: the closed form, the kind's first refinement, the views the
// closed form could not pose posed under it, and (for the OpenCV kinds) a
// second start with the principal point at the image's centre when Zhang's is
// far from it, the better refined one kept. The rational model starts from the
// 5-coefficient model's whole fit of the views (outlier pass included) when
// that can be made, from its own closed form otherwise.
Failure coldStart(const CalibratorOptions &o, cv::Size imageSize, const std::atomic<bool> *cancel, Fit *fit);

// Refinements (calibrator_refine.cpp): one of the views now in the fit, with
// the parameters `alsoFixed` held besides the options' own; and a cold start's
// first refinement for the kinds that need one.
Failure refineFit(const CalibratorOptions &o, const std::atomic<bool> *cancel, Fit *fit,
		  const std::vector<int> &alsoFixed = {});
Failure refineStart(const CalibratorOptions &o, const std::atomic<bool> *cancel, Fit *fit);
// The rational model's numerator and denominator can share a nearly common
// root that the views hardly see: where it lies inside the image the model
// folds there, and the image's corners have no ray. Such a fit is replaced
// by the same fraction with the common root divided out (the cubic terms
// held at zero, in `held`) and refined, when that one covers the image and
// fits the views nearly as well (at most 16 sigma^2 more in the sum of squares).
Failure keepFoldOutsideImage(const CalibratorOptions &o, const std::atomic<bool> *cancel, Fit *fit);

// The outlier pass (calibrator_outliers.cpp), on a fit of every corner of
// every view; *dropped gets what it left out.
Failure outlierPass(const CalibratorOptions &o, const std::atomic<bool> *cancel, Fit *fit, Dropped *dropped);

} // namespace calibd::calibrator_fit
