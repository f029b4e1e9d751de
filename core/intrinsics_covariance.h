#pragma once

#include <array>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "camera_model.h"

namespace ceres {
class CostFunction;
}

namespace calibd {

struct CovarianceResult {
	bool ok = false;                 // false: rank-deficient or too few residuals
	std::string message;             // why not ok
	std::vector<double> covariance;  // kIntrinsicCount^2, row-major, 0 for fixed parameters
	// Standard deviations; 0 for fixed parameters, NaN for all when !ok.
	std::array<double, CameraModel::kIntrinsicCount> stddev{};
	// The per-coordinate residual variance the covariance is scaled by
	// (sum of squared residuals / degrees of freedom), px^2; 0 when !ok.
	double noiseVariance = 0.0;
	// Principal directions whose standard deviation was limited to where the
	// cost itself rises by one sigma (see intrinsicsCovariance).
	int limitedDirections = 0;
};

// Covariance of the intrinsics with the board poses marginalized: the Schur
// complement S = sum_v (A_v^T A_v - A_v^T P_v (P_v^T P_v)^-1 P_v^T A_v) of the
// Gauss-Newton normal equations (A_v, P_v the Jacobians of view v's residuals
// w.r.t. the free intrinsics and its pose), inverted and scaled by the residual
// variance sigma^2 = sum r^2 / (residuals - free parameters). S is formed as
// R^T R from a QR of the pose-free Jacobian (the normal equations would square
// its condition number) and inverted by the singular values of R. Along a
// principal direction where the cost (the poses re-fitted) rises more than
// four times faster than that quadratic at one standard deviation, the
// standard deviation is the step that raises the sum of squares by sigma^2.
// costs[v] takes (intrinsics[kIntrinsicCount], pose[6]).
CovarianceResult intrinsicsCovariance(const std::vector<const ceres::CostFunction *> &costs,
				      const std::array<double, CameraModel::kIntrinsicCount> &intrinsics,
				      const std::vector<std::array<double, 6>> &poses,
				      const std::vector<bool> &isFree, double sumSquaredResiduals);

// The pieces the rig's covariance shares (core/rig_covariance.h):
// Folds one pose's residual rows into the triangular factor R of the pose-free
// Jacobian: A (the free parameters' columns) with its component along P (the
// pose's six columns) taken out. R is made n x n zero first when it is not
// A's width. Returns an empty string, or why not (the pose not determined).
std::string foldPoseFreeRows(const Eigen::Ref<const Eigen::MatrixXd> &A, const Eigen::Ref<const Eigen::MatrixXd> &P,
			     Eigen::MatrixXd *R);
// sigma2 * (R^T R)^-1 by the singular values of R with its columns scaled to
// unit norm. Returns an empty string, or why not (rank-deficient).
std::string scaledInverse(const Eigen::MatrixXd &R, double sigma2, Eigen::MatrixXd *C);

} // namespace calibd
