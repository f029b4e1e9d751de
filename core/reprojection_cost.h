#pragma once

#include <memory>
#include <utility>
#include <vector>

#include <ceres/autodiff_cost_function.h>
#include <ceres/cost_function.h>
#include <ceres/rotation.h>

#include "camera_model.h"

namespace calibd {

// Reprojection residuals of one view (the seed's eq. 9): measured - predicted,
// two per corner, for the corners of the view that take part in the fit.
// One residual block per view keeps Ceres' per-block overhead low; every
// corner still contributes its own two residuals to the cost of eq. 10.
//
// Parameter blocks:
//   intrinsics [CameraModel::parameterCount(kind)]: fx fy cx cy s, then the
//              lens kind's coefficients (the leading entries of
//              CameraModel::params: 10 for opencv5, 13 for opencv8, 9 for the
//              fisheye, 7 for ds and eucm; the entries a kind does not use are not in its block)
//   pose       [6]: angle-axis rotation (3), translation (3) of T_cam_board,
//              X_cam = R C + t
//
// The solver uses the analytic Jacobian (ReprojectionCost); the templated
// functor (ReprojectionFunctor) runs the same model through Ceres' automatic
// differentiation, the reference that the analytic derivatives are tested
// against.
struct ReprojectionCorner {
	double X, Y;  // board coordinates (Z = 0), metres
	double u, v;  // measured pixel
	// The residual's whitening (corner_weights.h): (wuu r_u + wuv r_v, wvv r_v).
	double wuu = 1.0, wuv = 0.0, wvv = 1.0;

	bool weighted() const { return wuu != 1.0 || wuv != 0.0 || wvv != 1.0; }
};

struct ReprojectionFunctor {
	explicit ReprojectionFunctor(std::vector<ReprojectionCorner> corners, LensKind kind = LensKind::OpenCv5)
		: corners_(std::move(corners)), kind_(kind)
	{
	}

	template<typename T>
	bool operator()(const T *intr, const T *pose, T *residuals) const
	{
		// The rotation once per view (column-major R); the board has Z = 0, so
		// only its first two columns are needed.
		T R[9];
		ceres::AngleAxisToRotationMatrix(pose, R);
		for (size_t i = 0; i < corners_.size(); ++i) {
			const ReprojectionCorner &c = corners_[i];
			T pCam[3];
			pCam[0] = R[0] * c.X + R[3] * c.Y + pose[3];
			pCam[1] = R[1] * c.X + R[4] * c.Y + pose[4];
			pCam[2] = R[2] * c.X + R[5] * c.Y + pose[5];
			// A corner at or behind the camera plane (for the OpenCV kinds; a
			// fisheye, ds or eucm sees behind it): tell Ceres the step is invalid.
			if (!lensSeesBehind(kind_) && !(pCam[2] > T(1e-9)))
				return false;
			T u, v;
			if (!CameraModel::projectCamera(kind_, intr, pCam, &u, &v))
				return false;
			const T ru = T(c.u) - u, rv = T(c.v) - v;
			residuals[2 * i] = c.wuu * ru + c.wuv * rv;
			residuals[2 * i + 1] = c.wvv * rv;
		}
		return true;
	}

	template<int Intrinsics>
	using AutoDiff = ceres::AutoDiffCostFunction<ReprojectionFunctor, ceres::DYNAMIC, Intrinsics, 6>;

	// The autodiff cost function of one view, its intrinsics block the kind's;
	// corners must not be empty.
	static std::unique_ptr<ceres::CostFunction> create(std::vector<ReprojectionCorner> corners,
							   LensKind kind = LensKind::OpenCv5)
	{
		const int residuals = 2 * static_cast<int>(corners.size());
		auto functor = std::make_unique<ReprojectionFunctor>(std::move(corners), kind);
		constexpr int kBrown = CameraModel::kDistortion + 5, kRational = CameraModel::kDistortion + 8,
			      kFisheye = CameraModel::kDistortion + 4, kUnified = CameraModel::kDistortion + 2;
		static_assert(kRational == CameraModel::kIntrinsicCount);
		switch (CameraModel::parameterCount(kind)) {
		case kBrown:
			return std::make_unique<AutoDiff<kBrown>>(functor.release(), residuals);
		case kFisheye:
			return std::make_unique<AutoDiff<kFisheye>>(functor.release(), residuals);
		case kUnified:
			return std::make_unique<AutoDiff<kUnified>>(functor.release(), residuals);
		default:
			return std::make_unique<AutoDiff<kRational>>(functor.release(), residuals);
		}
	}

private:
	std::vector<ReprojectionCorner> corners_;
	LensKind kind_;
};

// The same residuals with the Jacobian in closed form: the chain rule through
// the rotation (the derivative of the exponential map), the perspective
// division, the distortion polynomial and K. For opencv5 the residuals are
// computed by exactly the arithmetic of ReprojectionFunctor, so both agree bit
// for bit; the other kinds take the point and lens derivatives from
// LensModel::projectWithJacobian (tested against autodiff), plus the skew.
class ReprojectionCost final : public ceres::CostFunction {
public:
	using Corner = ReprojectionCorner;

	// corners must not be empty.
	explicit ReprojectionCost(std::vector<Corner> corners, LensKind kind = LensKind::OpenCv5);

	bool Evaluate(double const *const *parameters, double *residuals, double **jacobians) const override;

	// The caller owns the cost function (the problem is built with
	// DO_NOT_TAKE_OWNERSHIP).
	static std::unique_ptr<ceres::CostFunction> create(std::vector<Corner> corners,
							   LensKind kind = LensKind::OpenCv5)
	{
		return std::make_unique<ReprojectionCost>(std::move(corners), kind);
	}

	const std::vector<Corner> &corners() const { return corners_; }
	LensKind kind() const { return kind_; }

private:
	// The weighted corners' residuals and Jacobian rows whitened.
	void whiten(double *residuals, double *jIntr, double *jPose) const;
	bool evaluateLens(const double *intr, const double *pose, const double *R, bool smallAngle,
			  const double C[3][3], double *residuals, double *jIntr, double *jPose) const;

	std::vector<Corner> corners_;
	LensKind kind_;
	int blockSize_; // CameraModel::parameterCount(kind_): the intrinsics rows' stride
	bool weighted_ = false; // some corner is weighted
};

} // namespace calibd
