#pragma once

// A rig's joint calibration: every camera's intrinsics, each camera's pose in the
// rig and the board's pose in the rig at each instant, from every corner every
// camera saw at once (Ceres). Poses are named as mrcal names them: rt_cam_ref maps
// the reference camera's coordinates into a camera's (X_cam = R X_ref + t; the
// reference camera's own is the identity and is held), rt_ref_board the board's
// into the reference's. An instant seen by one camera only still serves that
// camera's intrinsics; partial (ChArUco) views take part by their corner ids.
//
// The start comes from each camera's own calibration: the board's pose in each
// view (the caller's, RigView::rtCamBoard, or PnP under that camera's model), each camera's pose relative to a camera
// already placed from the instants both saw (the chordal mean of the rotations,
// the median of the translations: one bad instant does not set it), walking out
// from the reference; then the board's pose at each instant from the cameras that
// saw it.
#include <array>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "calibration.h"
#include "calibrator.h"
#include "camera_model.h"
#include "pattern.h"
#include "rig_cost.h"

namespace ceres {
class CostFunction;
}

namespace calibd {

// One camera's corners at one instant.
struct RigView {
	int camera = 0;  // index into the rig's cameras; 0 is the reference
	int instant = 0; // index of the instant (frames taken together)
	ViewObservation view;
	// The board's pose in this view under its camera's start model, when the
	// caller has it (the camera's own calibration of the same corners,
	// Calibration::poses): the start takes it instead of solving PnP again.
	// Ignored under a warm start (its models are not the start's).
	std::optional<RtCamBoard> rtCamBoard = std::nullopt;
};

struct RigCalibratorOptions {
	bool fixIntrinsics = false; // hold every camera's intrinsics at its start
	bool fixSkew = true;
	int maxIterations = 200;
	// The outlier pass, as CalibratorOptions' (0: off): after the solve,
	// corners whose residual norm exceeds max(outlierSigma * sigma,
	// outlierMinPx), sigma from the median absolute residual, are left out and
	// the rig solved again (at most three rounds, each judging every corner).
	double outlierSigma = 5.0;
	double outlierMinPx = 1.0;
	bool computeCovariance = true;
	// The covariance by ceres::Covariance (a sparse QR of the whole Jacobian,
	// several times slower) instead of rigPoseCovariance(): the reference the
	// latter is tested against.
	bool ceresCovariance = false;
};

struct RigCalibration {
	std::vector<CameraModel> cameras;       // refined intrinsics, one per camera
	std::vector<RtCamBoard> rtCamRef;       // one per camera; [0] is the identity
	std::vector<RtCamBoard> rtRefBoard;     // one per instant (instants no camera saw: zero)
	std::vector<bool> instantSeen;          // per instant: some camera saw it
	// Per camera: the standard deviations of rt_cam_ref's rotation vector (rad)
	// and translation (m), from the covariance scaled by the residuals' variance;
	// zero for the reference; NaN where the covariance could not be computed.
	std::vector<std::array<double, 6>> rtCamRefSigma;
	// Views left out of the solve, (camera, view name): neither the view nor
	// another camera's view of its instant gave a pose under the start.
	std::vector<std::pair<int, std::string>> unposedViews;
	int outliersDropped = 0;                // corners the outlier pass left out
	double outlierThresholdPx = 0.0;        // its threshold, px (0: pass off)
	double rms = 0.0;                       // over every corner kept of every camera, px
	std::vector<double> cameraRms;          // per camera, px
	int cornersUsed = 0;
	SolverSummary summary;
};

// Camera c's pose sigmas as a user reads them: the rotation's (deg) and the
// translation's (mm), each the norm of its three per-axis sigmas; zero out of range.
struct PoseSigma {
	double rotationDeg = 0.0;
	double translationMm = 0.0;
};
PoseSigma poseSigmaOf(const RigCalibration &rig, size_t camera);

// The pose of camera b relative to camera a (rt_b_a) from the instants both saw,
// given each camera's pose of the board at those instants (rt_a_board[i] and
// rt_b_board[i] of the same instant): rotations averaged by their chordal mean,
// translations by their per-axis median. nullopt without an instant.
std::optional<RtCamBoard> averageRelativePose(const std::vector<RtCamBoard> &rtABoard,
					      const std::vector<RtCamBoard> &rtBBoard);

// X_out = a ∘ b: the transform that applies b, then a.
RtCamBoard composePoses(const RtCamBoard &a, const RtCamBoard &b);
RtCamBoard invertPose(const RtCamBoard &p);

// A start from an earlier solve of the same rig, for the re-solve after one more
// instant: its intrinsics and camera poses, and the board's pose at each instant
// it solved, by the new views' instant index. Those instants are not posed again
// (PnP of every view was most of a 40-instant solve's start), and the solve
// begins next to its minimum.
struct RigWarmStart {
	std::vector<CameraModel> cameras;                  // one per camera
	std::vector<RtCamBoard> rtCamRef;                  // one per camera
	std::vector<std::optional<RtCamBoard>> rtRefBoard; // per instant; none for one it did not solve
};

// Calibrates the rig from each camera's own calibration (`start`: one model per
// camera, with the image size) and the views. Fails (nullopt, *error says why)
// when a camera shares no instant with the others or the solve does not
// converge to a usable result; a view that gives no pose is left out
// (unposedViews). A warm start is used when its cameras are of start's kinds
// and sizes (a camera whose own model changed kind starts cold).
std::optional<RigCalibration> calibrateRig(const PatternSpec &pattern, const std::vector<CameraModel> &start,
					   const std::vector<RigView> &views, const RigCalibratorOptions &options,
					   CalibrationError *error, const RigWarmStart *warm = nullptr);

} // namespace calibd
