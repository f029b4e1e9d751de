// The rig's reprojection residual: the closed-form Jacobian against Ceres' automatic
// differentiation of the same model, for every lens kind, at poses with large and
// with near-zero rotations.
#include <memory>
#include <random>

#include <ceres/cost_function.h>
#include <gtest/gtest.h>

#include "camera_model.h"
#include "rig_calibration.h"

using namespace calibd;

namespace {

struct Case {
	LensKind kind;
	std::vector<double> intrinsics;
};

std::vector<Case> cases()
{
	// fx fy cx cy skew, then the kind's coefficients.
	return { { LensKind::OpenCv5, { 610, 608, 322, 241, 0.3, -0.21, 0.05, 0.0004, -0.0003, 0.01 } },
		 { LensKind::OpenCv8,
		   { 610, 612, 401, 298, 0.0, 2.1, 0.55, 0.0006, -0.0003, 0.012, 2.45, 1.1, 0.09 } },
		 { LensKind::Fisheye, { 280, 280.5, 399.5, 299.5, 0.0, 0.012, -0.002, 0.0002, -0.00001 } } };
}

void compare(const Case &c, const double camRef[6], const double refBoard[6])
{
	std::vector<cv::Point3d> board;
	std::vector<cv::Point2f> pixels;
	for (int q = 0; q < 3; ++q)
		for (int p = 0; p < 4; ++p) {
			board.emplace_back(0.03 * p, 0.03 * q, 0.0);
			pixels.emplace_back(300.0f + 11.0f * p, 200.0f + 13.0f * q);
		}
	const std::unique_ptr<ceres::CostFunction> closed(rigReprojectionCost(board, pixels, c.kind));
	const std::unique_ptr<ceres::CostFunction> autodiff(rigReprojectionCostAutoDiff(board, pixels, c.kind));
	const int n = closed->num_residuals(), block = int(c.intrinsics.size());
	ASSERT_EQ(n, autodiff->num_residuals());
	ASSERT_EQ(closed->parameter_block_sizes(), autodiff->parameter_block_sizes());
	const double *params[3] = { c.intrinsics.data(), camRef, refBoard };
	std::vector<double> r1(n), r2(n), ja1(n * block), ja2(n * block), jb1(n * 6), jb2(n * 6), jc1(n * 6), jc2(n * 6);
	double *j1[3] = { ja1.data(), jb1.data(), jc1.data() }, *j2[3] = { ja2.data(), jb2.data(), jc2.data() };
	ASSERT_TRUE(closed->Evaluate(params, r1.data(), j1));
	ASSERT_TRUE(autodiff->Evaluate(params, r2.data(), j2));
	for (int i = 0; i < n; ++i)
		EXPECT_NEAR(r1[i], r2[i], 1e-9) << lensKindName(c.kind) << " residual " << i;
	auto near = [&](const std::vector<double> &a, const std::vector<double> &b, const char *what) {
		for (size_t i = 0; i < a.size(); ++i)
			EXPECT_NEAR(a[i], b[i], 1e-6 * (1.0 + std::abs(b[i]))) << lensKindName(c.kind) << " " << what << " " << i;
	};
	near(ja1, ja2, "d/d intrinsics");
	near(jb1, jb2, "d/d rt_cam_ref");
	near(jc1, jc2, "d/d rt_ref_board");
}

} // namespace

TEST(RigCost, ClosedFormJacobianMatchesAutodiff)
{
	const double camRef[6] = { 0.01, -0.035, 0.006, -0.12, 0.002, 0.003 };
	const double refBoard[6] = { 0.3, -0.2, 0.1, -0.05, -0.04, 0.7 };
	for (const Case &c : cases())
		compare(c, camRef, refBoard);
}

TEST(RigCost, NearZeroRotationsToo)
{
	// The reference camera itself (identity) and a board facing it square on.
	const double camRef[6] = { 0, 0, 0, 0, 0, 0 };
	const double refBoard[6] = { 1e-9, -2e-9, 0, -0.05, -0.04, 0.7 };
	for (const Case &c : cases())
		compare(c, camRef, refBoard);
}
