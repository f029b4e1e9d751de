#pragma once

// The rig's reprojection cost: one camera's corners at one instant through the
// camera's pose in the rig and the board's pose at the instant, in closed form
// and by automatic differentiation, and the solve's three-block split of the
// intrinsics.
#include <array>
#include <algorithm>
#include <memory>
#include <vector>

#include <ceres/cost_function.h>
#include <ceres/rotation.h>
#include <opencv2/core/types.hpp>

#include "camera_model.h"
#include "lens_model.h"

namespace calibd {

// One camera's corners at one instant: X_cam = R_cr (R_rb C + t_rb) + t_cr, then
// the camera's lens. Parameter blocks: intrinsics (the kind's), rt_cam_ref [6],
// rt_ref_board [6].
struct RigFunctor {
	std::vector<cv::Point3d> board;
	std::vector<cv::Point2f> pixels;
	LensKind kind;

	template<typename T>
	bool operator()(const T *intr, const T *camRef, const T *refBoard, T *residuals) const
	{
		for (size_t i = 0; i < board.size(); ++i) {
			const T C[3] = { T(board[i].x), T(board[i].y), T(board[i].z) };
			T ref[3], cam[3];
			ceres::AngleAxisRotatePoint(refBoard, C, ref);
			for (int k = 0; k < 3; ++k)
				ref[k] += refBoard[3 + k];
			ceres::AngleAxisRotatePoint(camRef, ref, cam);
			for (int k = 0; k < 3; ++k)
				cam[k] += camRef[3 + k];
			if (!lensSeesBehind(kind) && !(cam[2] > T(1e-9)))
				return false;
			T u, v;
			if (!CameraModel::projectCamera(kind, intr, cam, &u, &v))
				return false;
			residuals[2 * i] = T(double(pixels[i].x)) - u;
			residuals[2 * i + 1] = T(double(pixels[i].y)) - v;
		}
		return true;
	}
};

// The residuals (measured - predicted, two per corner) of one camera's corners at
// one instant, X_cam = R_cr (R_rb C + t_rb) + t_cr through the camera's lens.
// Parameter blocks: intrinsics (CameraModel::parameterCount(kind)), rt_cam_ref [6],
// rt_ref_board [6]. rigReprojectionCost() has the Jacobian in closed form (the
// single-camera ReprojectionCost on the composed pose for the lens and the point,
// then the chain rule through both rotations); rigReprojectionCostAutoDiff() runs
// the same model through Ceres' automatic differentiation, the reference it is
// tested against. The caller owns the result. Board points have Z = 0.
ceres::CostFunction *rigReprojectionCost(std::vector<cv::Point3d> board, std::vector<cv::Point2f> pixels, LensKind kind);
ceres::CostFunction *rigReprojectionCostAutoDiff(std::vector<cv::Point3d> board, std::vector<cv::Point2f> pixels,
						 LensKind kind);

// A rigReprojectionCost() as the solve takes it: the intrinsics in three parameter blocks,
// [fx fy cx cy], [skew] and the lens's coefficients, each a slice of the
// camera's CameraModel::params, so that a held skew is a constant block (for
// which Ceres asks no Jacobian) rather than a manifold on the whole block
// (whose Jacobian product Ceres forms for every view at every evaluation).
// Blocks: 4, 1, the kind's coefficients, rt_cam_ref [6], rt_ref_board [6].
class SplitIntrinsicsCost final : public ceres::CostFunction {
public:
	explicit SplitIntrinsicsCost(std::unique_ptr<ceres::CostFunction> inner)
		: inner_(std::move(inner)), block_(inner_->parameter_block_sizes().at(0))
	{
		set_num_residuals(inner_->num_residuals());
		for (int size : { kSkewAt, 1, block_ - kLensAt, 6, 6 })
			mutable_parameter_block_sizes()->push_back(size);
	}

	// The three-block cost (intrinsics, rt_cam_ref, rt_ref_board) it evaluates.
	const ceres::CostFunction *inner() const { return inner_.get(); }

	// The first entry of the skew's and the lens coefficients' slices.
	static constexpr int kSkewAt = CameraModel::Skew, kLensAt = CameraModel::kDistortion;
	static_assert(kSkewAt == 4 && kLensAt == kSkewAt + 1, "the slices follow CameraModel::Index");

	bool Evaluate(double const *const *parameters, double *residuals, double **jacobians) const override;

private:
	std::unique_ptr<ceres::CostFunction> inner_;
	int block_;
};


} // namespace calibd
