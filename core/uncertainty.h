#pragma once

#include <array>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core/types.hpp>

#include "calibration.h"
#include "camera_model.h"
#include "pattern.h"
#include "view.h"

namespace calibd {

// The information machinery shared by the pose gate, the stopping rule and the
// guidance: how much a view of the board tells about the intrinsics, and how
// uncertain the projection of the image is under a given intrinsics covariance.
//
// Units: an information matrix here is J^T J of pixel residuals (px^-2 per unit
// of pixel noise variance); divide by the per-coordinate pixel noise variance to
// get the inverse covariance. Indices follow CameraModel::params.

constexpr int kIntrinsics = CameraModel::kIntrinsicCount;
using IntrinsicMatrix = Eigen::Matrix<double, kIntrinsics, kIntrinsics>;
using IntrinsicMask = std::array<bool, kIntrinsics>;

// The parameters a calibration estimated: those with a non-zero covariance
// diagonal, or else a non-zero standard deviation, or else the calibrator's
// defaults (all but skew).
IntrinsicMask freeIntrinsics(const Calibration &calib);
// The calibrator's defaults for a model: its kind's parameters but skew.
IntrinsicMask defaultFreeIntrinsics(const CameraModel &model);

// Per-coordinate pixel noise variance behind a calibration, px^2: the one its
// covariance is scaled by (Calibration::noiseVariance), so that a new view's
// information, divided by it, is weighed as the views already in the covariance
// (with another scale every gain is off: corners fitted to 0.012 px against a
// floor of 0.02 px made each new view count 2.8x too little). Without one, RMS^2 / 2
// (the RMS is over the norm of the 2-D residual), never below (0.02 px)^2 so a
// perfect synthetic fit does not make the information infinite.
double pixelNoiseVariance(const Calibration &calib);

// Board pose from the corners under a camera model (planar PnP with the model's
// distortion). nullopt when the corners do not give a pose in front of the camera.
std::optional<RtCamBoard> estimatePose(const CameraModel &model, const std::vector<cv::Point3d> &board,
				      const std::vector<cv::Point2f> &corners);
// The same pose, robust to a few corners with the wrong id (a misread marker
// puts its corners where other ids belong, and they bend a least-squares pose
// until the board lies behind the camera): the homography of the corners
// undistorted under `model` is fitted by RANSAC (inliers within inlierPx at
// the model's focal length), and the pose is the planar PnP of its inliers.
std::optional<RtCamBoard> estimatePoseRobust(const CameraModel &model, const std::vector<cv::Point3d> &board,
					    const std::vector<cv::Point2f> &corners, double inlierPx = 8.0);

// The information one view of `board` at `pose` gives about the intrinsics, with
// the view's pose marginalized (Schur complement of the 6 pose parameters in the
// view's J^T J). Returns false when a corner is behind the camera, a value is
// not finite or the pose block is singular.
bool viewInformation(const CameraModel &model, const RtCamBoard &pose, const std::vector<cv::Point3d> &board,
		     IntrinsicMatrix *info);

// Projections of `board` at `pose` (no validation beyond Z > 0: false otherwise).
bool projectBoard(const CameraModel &model, const RtCamBoard &pose, const std::vector<cv::Point3d> &board,
		  std::vector<cv::Point2d> *pixels);

// Inverts an information matrix on the free parameters; the fixed ones get zero
// rows and columns. False when the free block is not positive definite.
bool covarianceFromInformation(const IntrinsicMatrix &info, const IntrinsicMask &mask, IntrinsicMatrix *cov);
// Inverts a covariance on the free parameters (the reverse of the above).
bool informationFromCovariance(const IntrinsicMatrix &cov, const IntrinsicMask &mask, IntrinsicMatrix *info);

// The covariance stored in a calibration as a matrix; false when it is absent or
// malformed (wrong size, non-finite, negative diagonal).
bool calibrationCovariance(const Calibration &calib, IntrinsicMatrix *cov);

// The pixel of grid point (c, r) of a cols x rows grid over the image: the
// centres of cols x rows equal cells (the outermost points half a cell in from
// the edges, where boards can still reach).
cv::Point2d gridPixel(cv::Size imageSize, int cols, int rows, int c, int r);

struct UncertaintyOptions {
	// Points of the image grid the uncertainty is evaluated at (see gridPixel()). 16x12 resolves the corners well; smaller grids are for
	// the gate, which evaluates this for every candidate.
	int gridCols = 16;
	int gridRows = 12;
	// Distance of the observed points, metres; <= 0 uses the median board
	// distance of the calibration's views. Recorded in the result; the figure
	// itself is the far-range one (see ProjectionGrid), which does not depend
	// on it.
	double workingDistance = 0.0;
	// Take out the part of the uncertainty a rotation of the camera frame
	// explains (see ProjectionGrid). Turn off only to see the raw figure.
	bool alignRotation = true;

	bool isValid(std::string *error) const;
};

// 1-sigma projection uncertainty over the image, px.
struct ProjectionUncertainty {
	bool valid = false;      // false: no usable covariance
	double worstPx = 0.0;    // largest over the grid
	double meanPx = 0.0;     // mean over the grid
	cv::Point2d worstAt;     // pixel where the worst is
	double distance = 0.0;   // working distance the figure is for, metres
	bool rotationAligned = false; // the camera frame's rotation taken out (see ProjectionGrid)
	int gridCols = 0;
	int gridRows = 0;
	std::vector<double> grid; // row-major gridRows x gridCols, px (NaN where the ray is undefined)
};

// Precomputed d(u,v)/d(intrinsics) at the rays through an image grid, so the
// uncertainty under many covariances (gate candidates, guidance hypotheses) is
// a few small matrix products each.
//
// What the figure means. The intrinsics covariance has the board poses
// marginalized, so a point held fixed in the camera frame looks far more
// uncertain than it is: cx, cy trade against a common rotation of every board
// pose, and that rotation is a change of the camera frame, not an error of
// the projection (any later use re-estimates the camera's orientation). mrcal
// carries the uncertainty through the transform between the camera frame and
// the boards; here, with alignRotation, the common rotation is removed instead:
// each perturbation of the intrinsics is compared after the small rotation of
// the ray bundle that best absorbs it over the grid (the linearized version of
// mrcal's projection diff with an implied rotation, i.e. its figure for points
// at infinity). mrcal's caveat: at the working distance the translation between
// the frames also absorbs part (a focal-length error looks like a board-distance
// error there), so near the boards mrcal's figure is smaller; this one is the
// conservative, far-range one.
//
// Where the rotation is fitted. The rotation the board poses absorb is the one
// that fits the corners they hold, so it is fitted at the pixels the
// calibration's corners project to (alignmentPixels()), not over the grid: a
// grid point far beyond every board (a rational lens' image corners, near its
// pole) has an uncertainty hundreds of times the rest, and a rotation fitted to
// it moves the whole image (0.13 px over the centre of a rendered rational set,
// where the model error was 0.01). Without pixels it is fitted over the grid.
class ProjectionGrid {
public:
	ProjectionGrid(const CameraModel &model, int cols, int rows, bool alignRotation = true,
		       const std::vector<cv::Point2d> &alignAt = {});

	// sigma at each grid point: the worst-direction standard deviation,
	// sqrt(largest eigenvalue of J cov J^T).
	ProjectionUncertainty evaluate(const IntrinsicMatrix &cov) const;
	// Only the scalars (no grid copy), for the hot paths.
	void summary(const IntrinsicMatrix &cov, double *worst, double *mean) const;

	int validPoints() const { return static_cast<int>(jacobians_.size()); }

private:
	bool aligned_ = false;
	int cols_;
	int rows_;
	std::vector<int> index_;  // grid index of each valid point
	std::vector<cv::Point2d> pixels_;
	std::vector<Eigen::Matrix<double, 2, kIntrinsics>> jacobians_;
};

// The pixels the rotation of ProjectionGrid is fitted at: the calibration's board
// corners (the whole board of each view) projected at its poses, those inside
// the image, at most about `maxPoints` of them (every n-th). Empty without poses.
std::vector<cv::Point2d> alignmentPixels(const Calibration &calib, size_t maxPoints = 400);

// Median distance of the calibration's boards from the camera, metres (0 if none).
double medianBoardDistance(const Calibration &calib);

// The projection uncertainty of a calibration (its covariance).
ProjectionUncertainty projectionUncertainty(const Calibration &calib, const UncertaintyOptions &options = {});

// The information (inverse covariance, noise already divided out) the intrinsics
// of `calib` rest on, plus that of the kept views the calibration has not used
// yet and did not drop as outliers (matched by frame name; their poses from
// estimatePose() under calib's model). From the calibration's covariance; when that is missing or not
// invertible, from its views' poses. False when neither gives one.
bool currentInformation(const Calibration &calib, const PatternSpec &pattern, const std::vector<View> &kept,
			const IntrinsicMask &mask, IntrinsicMatrix *info);

} // namespace calibd
