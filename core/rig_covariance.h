#pragma once

// The covariance of a rig's camera poses with every board pose marginalized, as
// intrinsicsCovariance() does for one camera: the Gauss-Newton normal equations'
// Schur complement of the boards' poses, formed as R^T R from a QR of the
// board-free Jacobian (one instant's rows at a time: each instant's board pose
// is taken out of its own rows, the rest folded into R), then inverted by the
// singular values of R with its columns scaled to unit norm: the covariance
// ceres::Covariance gives on the same problem, at several times less cost (on
// 40 instants its sparse QR of the whole Jacobian took longer than the solve).
#include <array>
#include <string>
#include <vector>

#include "camera_model.h"

namespace ceres {
class CostFunction;
}

namespace calibd {

// One view's residuals: the cost takes (intrinsics, rt_cam_ref[6], rt_ref_board[6]).
struct RigCostBlock {
	const ceres::CostFunction *cost = nullptr;
	int camera = 0;
	int instant = 0;
};

struct RigCovarianceInput {
	std::vector<RigCostBlock> blocks;
	std::vector<std::array<double, CameraModel::kIntrinsicCount>> intrinsics; // per camera
	std::vector<std::array<double, 6>> camRef;                                 // per camera; [0] held
	std::vector<std::array<double, 6>> refBoard;                               // per instant
	// Per camera, the intrinsics' indices that are free (empty: held).
	std::vector<std::vector<int>> freeIntrinsics;
	double variance = 0.0; // the per-residual variance the covariance is scaled by
};

// Per camera the 6x6 covariance of rt_cam_ref (row-major; zero for the
// reference). Returns an empty string, or why it cannot be had.
std::string rigPoseCovariance(const RigCovarianceInput &in, std::vector<std::array<double, 36>> *covariance);

} // namespace calibd
