#include "rig_cost.h"

#include <cmath>

#include <ceres/autodiff_cost_function.h>
#include <Eigen/Core>
#include <Eigen/Geometry>

#include "reprojection_cost.h"

namespace calibd {

namespace {

ceres::CostFunction *autoDiffCost(RigFunctor functor)
{
	const int residuals = 2 * static_cast<int>(functor.board.size());
	constexpr int kBrown = CameraModel::kDistortion + 5, kRational = CameraModel::kDistortion + 8,
		      kFisheye = CameraModel::kDistortion + 4, kUnified = CameraModel::kDistortion + 2;
	auto *f = new RigFunctor(std::move(functor));
	switch (CameraModel::parameterCount(f->kind)) {
	case kBrown:
		return new ceres::AutoDiffCostFunction<RigFunctor, ceres::DYNAMIC, kBrown, 6, 6>(f, residuals);
	case kFisheye:
		return new ceres::AutoDiffCostFunction<RigFunctor, ceres::DYNAMIC, kFisheye, 6, 6>(f, residuals);
	case kUnified:
		return new ceres::AutoDiffCostFunction<RigFunctor, ceres::DYNAMIC, kUnified, 6, 6>(f, residuals);
	default:
		return new ceres::AutoDiffCostFunction<RigFunctor, ceres::DYNAMIC, kRational, 6, 6>(f, residuals);
	}
}

// J(w), the left Jacobian of SO(3) (its series near 0): d(R(w) p)/dw = -[R p]x J(w).
Eigen::Matrix3d leftJacobian(const Eigen::Vector3d &w)
{
	const double t2 = w.squaredNorm();
	double a, b, g; // J = a I + b [w]x + g w w^T
	if (t2 < 1e-8) {
		a = 1.0 - t2 / 6.0;
		b = 0.5 - t2 / 24.0;
		g = 1.0 / 6.0 - t2 / 120.0;
	} else {
		const double t = std::sqrt(t2);
		a = std::sin(t) / t;
		b = (1.0 - std::cos(t)) / t2;
		g = (t - std::sin(t)) / (t2 * t);
	}
	Eigen::Matrix3d wx;
	wx << 0, -w.z(), w.y(), w.z(), 0, -w.x(), -w.y(), w.x(), 0;
	return a * Eigen::Matrix3d::Identity() + b * wx + g * w * w.transpose();
}

// The closed-form rig residual: the single-camera cost on the composed pose gives
// the lens's and the point's derivatives (d r / d t_cam_board is d r / d X_cam),
// the chain rule through both rotations gives the two poses'.
class RigCost final : public ceres::CostFunction {
public:
	RigCost(std::vector<cv::Point3d> board, std::vector<cv::Point2f> pixels, LensKind kind)
		: board_(std::move(board)), single_(corners(board_, pixels), kind), block_(CameraModel::parameterCount(kind))
	{
		set_num_residuals(2 * static_cast<int>(board_.size()));
		mutable_parameter_block_sizes()->push_back(block_);
		mutable_parameter_block_sizes()->push_back(6);
		mutable_parameter_block_sizes()->push_back(6);
	}

	bool Evaluate(double const *const *parameters, double *residuals, double **jacobians) const override
	{
		const double *cr = parameters[1], *rb = parameters[2];
		double Rcr[9], Rrb[9]; // column-major
		ceres::AngleAxisToRotationMatrix(cr, Rcr);
		ceres::AngleAxisToRotationMatrix(rb, Rrb);
		const Eigen::Map<const Eigen::Matrix3d> Mcr(Rcr), Mrb(Rrb);
		const Eigen::Matrix3d Rcb = Mcr * Mrb;
		double cb[6];
		ceres::RotationMatrixToAngleAxis(Rcb.data(), cb);
		const Eigen::Vector3d tcb = Mcr * Eigen::Vector3d(rb[3], rb[4], rb[5]) + Eigen::Vector3d(cr[3], cr[4], cr[5]);
		cb[3] = tcb.x(), cb[4] = tcb.y(), cb[5] = tcb.z();
		const int n = 2 * static_cast<int>(board_.size());
		std::vector<double> jPose(jacobians ? size_t(n) * 6 : 0);
		const double *inner[2] = { parameters[0], cb };
		double *innerJ[2] = { jacobians ? jacobians[0] : nullptr, jacobians ? jPose.data() : nullptr };
		if (!single_.Evaluate(inner, residuals, jacobians ? innerJ : nullptr))
			return false;
		if (jacobians)
			chain(Mcr, Mrb, cr, rb, jPose, jacobians);
		return true;
	}

private:
	static std::vector<ReprojectionCorner> corners(const std::vector<cv::Point3d> &board,
						       const std::vector<cv::Point2f> &pixels)
	{
		std::vector<ReprojectionCorner> c;
		for (size_t i = 0; i < board.size(); ++i)
			c.push_back({ board[i].x, board[i].y, pixels[i].x, pixels[i].y });
		return c;
	}

	// From d r / d X_cam (the composed pose's translation columns) to both poses' blocks.
	// With g = d r / d X_cam (a row) and d(R(w) p)/dw = -[R p]x J(w):
	// g (-[q]x J) = (q x g)^T J, so each rotation's row is a cross product times J.
	void chain(const Eigen::Matrix3d &Rcr, const Eigen::Matrix3d &Rrb, const double *cr, const double *rb,
		   const std::vector<double> &jPose, double **jacobians) const
	{
		const Eigen::Vector3d trb(rb[3], rb[4], rb[5]);
		const Eigen::Matrix3d Jcr = leftJacobian(Eigen::Vector3d(cr[0], cr[1], cr[2]));
		const Eigen::Matrix3d Jrb = leftJacobian(Eigen::Vector3d(rb[0], rb[1], rb[2]));
		for (size_t i = 0; i < board_.size(); ++i) {
			const Eigen::Vector3d C(board_[i].x, board_[i].y, board_[i].z);
			const Eigen::Vector3d qrb = Rrb * C;          // the board point turned into the reference
			const Eigen::Vector3d qcr = Rcr * (qrb + trb); // and the reference point into the camera
			for (int r = 0; r < 2; ++r) {
				const size_t row = 2 * i + size_t(r);
				const Eigen::Vector3d g(jPose[row * 6 + 3], jPose[row * 6 + 4], jPose[row * 6 + 5]);
				const Eigen::Vector3d a = Rcr.transpose() * g; // d r / d X_ref
				if (jacobians[1]) {
					const Eigen::Vector3d camRot = Jcr.transpose() * qcr.cross(g);
					double *out = jacobians[1] + row * 6;
					out[0] = camRot[0], out[1] = camRot[1], out[2] = camRot[2];
					out[3] = g[0], out[4] = g[1], out[5] = g[2];
				}
				if (jacobians[2]) {
					const Eigen::Vector3d refRot = Jrb.transpose() * qrb.cross(a);
					double *out = jacobians[2] + row * 6;
					out[0] = refRot[0], out[1] = refRot[1], out[2] = refRot[2];
					out[3] = a[0], out[4] = a[1], out[5] = a[2];
				}
			}
		}
	}

	std::vector<cv::Point3d> board_;
	ReprojectionCost single_;
	int block_;
};

} // namespace

ceres::CostFunction *rigReprojectionCost(std::vector<cv::Point3d> board, std::vector<cv::Point2f> pixels, LensKind kind)
{
	return new RigCost(std::move(board), std::move(pixels), kind);
}

ceres::CostFunction *rigReprojectionCostAutoDiff(std::vector<cv::Point3d> board, std::vector<cv::Point2f> pixels,
						 LensKind kind)
{
	return autoDiffCost(RigFunctor{ std::move(board), std::move(pixels), kind });
}

bool SplitIntrinsicsCost::Evaluate(double const *const *parameters, double *residuals, double **jacobians) const
{
	std::array<double, CameraModel::kIntrinsicCount> intr{};
	std::copy(parameters[0], parameters[0] + kSkewAt, intr.begin());
	intr[kSkewAt] = parameters[1][0];
	std::copy(parameters[2], parameters[2] + block_ - kLensAt, intr.begin() + kLensAt);
	const double *inner[3] = { intr.data(), parameters[3], parameters[4] };
	if (!jacobians)
		return inner_->Evaluate(inner, residuals, nullptr);
	const bool lens = jacobians[0] || jacobians[1] || jacobians[2];
	const int rows = num_residuals();
	std::vector<double> jIntr(lens ? size_t(rows) * block_ : 0);
	double *innerJ[3] = { lens ? jIntr.data() : nullptr, jacobians[3], jacobians[4] };
	if (!inner_->Evaluate(inner, residuals, innerJ))
		return false;
	for (int r = 0; lens && r < rows; ++r) {
		const double *row = jIntr.data() + size_t(r) * block_;
		if (jacobians[0])
			std::copy(row, row + kSkewAt, jacobians[0] + r * kSkewAt);
		if (jacobians[1])
			jacobians[1][r] = row[kSkewAt];
		if (jacobians[2])
			std::copy(row + kLensAt, row + block_, jacobians[2] + r * (block_ - kLensAt));
	}
	return true;
}

} // namespace calibd
