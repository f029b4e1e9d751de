// The analytic Jacobian of the reprojection cost against Ceres' automatic
// differentiation of the templated camera model (ReprojectionFunctor).

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>

#include <gtest/gtest.h>

#include "reprojection_cost.h"

using namespace calibd;

namespace {

constexpr int kI = CameraModel::kIntrinsicCount;

using Intrinsics = std::array<double, kI>;
using Pose = std::array<double, 6>;

Intrinsics randomIntrinsics(std::mt19937 &rng)
{
	auto u = [&](double lo, double hi) { return std::uniform_real_distribution<double>(lo, hi)(rng); };
	Intrinsics p{};
	p[CameraModel::Fx] = u(300.0, 2000.0);
	p[CameraModel::Fy] = p[CameraModel::Fx] * u(0.9, 1.1);
	p[CameraModel::Cx] = u(300.0, 900.0);
	p[CameraModel::Cy] = u(200.0, 500.0);
	p[CameraModel::Skew] = u(-3.0, 3.0);
	p[CameraModel::K1] = u(-0.5, 0.5);
	p[CameraModel::K2] = u(-0.3, 0.3);
	p[CameraModel::P1] = u(-0.01, 0.01);
	p[CameraModel::P2] = u(-0.01, 0.01);
	p[CameraModel::K3] = u(-0.1, 0.1);
	return p;
}

// A rotation of the given angle about a random axis; the board (within 0.15 m
// of its origin) stays in front of the camera at any rotation.
Pose randomPose(std::mt19937 &rng, double angle)
{
	auto u = [&](double lo, double hi) { return std::uniform_real_distribution<double>(lo, hi)(rng); };
	std::normal_distribution<double> n(0.0, 1.0);
	double axis[3] = { n(rng), n(rng), n(rng) };
	const double norm = std::sqrt(axis[0] * axis[0] + axis[1] * axis[1] + axis[2] * axis[2]);
	const double z = u(0.4, 2.0);
	return { angle * axis[0] / norm, angle * axis[1] / norm, angle * axis[2] / norm,
		 u(-0.3, 0.3) * z, u(-0.3, 0.3) * z, z };
}

std::vector<ReprojectionCorner> randomCorners(std::mt19937 &rng, int count)
{
	auto u = [&](double lo, double hi) { return std::uniform_real_distribution<double>(lo, hi)(rng); };
	std::vector<ReprojectionCorner> corners;
	for (int i = 0; i < count; ++i)
		corners.push_back({ u(-0.1, 0.1), u(-0.1, 0.1), u(0.0, 1280.0), u(0.0, 720.0) });
	return corners;
}

struct Evaluation {
	bool ok = false;
	std::vector<double> residuals, jIntr, jPose;
};

Evaluation evaluate(const ceres::CostFunction &cost, const Intrinsics &intr, const Pose &pose, bool wantIntr,
		    bool wantPose)
{
	Evaluation e;
	const int m = cost.num_residuals();
	e.residuals.assign(m, NAN);
	e.jIntr.assign(static_cast<size_t>(m) * cost.parameter_block_sizes()[0], NAN);
	e.jPose.assign(static_cast<size_t>(m) * 6, NAN);
	const double *params[2] = { intr.data(), pose.data() };
	double *jac[2] = { wantIntr ? e.jIntr.data() : nullptr, wantPose ? e.jPose.data() : nullptr };
	e.ok = cost.Evaluate(params, e.residuals.data(), wantIntr || wantPose ? jac : nullptr);
	return e;
}

// Each entry to relTol of its own size, plus rowTol (at least 1e-13) of the
// largest entry of its row (entries that cancel to ~0 carry only rounding
// noise of the larger ones).
void expectJacobianNear(const std::vector<double> &analytic, const std::vector<double> &autodiff, int cols,
			const char *what, int trial, double relTol, double rowTol)
{
	ASSERT_EQ(analytic.size(), autodiff.size());
	const size_t rows = analytic.size() / cols;
	for (size_t r = 0; r < rows; ++r) {
		double rowMax = 0.0;
		for (int c = 0; c < cols; ++c)
			rowMax = std::max(rowMax, std::abs(autodiff[r * cols + c]));
		for (int c = 0; c < cols; ++c) {
			const double a = analytic[r * cols + c], d = autodiff[r * cols + c];
			ASSERT_TRUE(std::isfinite(a)) << what << " trial " << trial << " row " << r << " col " << c;
			ASSERT_LE(std::abs(a - d), relTol * std::abs(d) + std::max(rowTol, 1e-13) * rowMax)
				<< what << " trial " << trial << " row " << r << " col " << c << ": analytic " << a
				<< " autodiff " << d;
		}
	}
}

// Analytic and autodiff agree on residuals and both Jacobians at (intr, pose),
// the Jacobians to 1e-9 relative; the pose's rows also to poseTol of their
// largest entry.
void expectSame(const std::vector<ReprojectionCorner> &corners, const Intrinsics &intr, const Pose &pose, int trial,
		double poseTol = 0.0)
{
	const auto analytic = ReprojectionCost::create(corners);
	const auto autodiff = ReprojectionFunctor::create(corners);
	ASSERT_EQ(analytic->num_residuals(), autodiff->num_residuals());
	ASSERT_EQ(analytic->parameter_block_sizes(), autodiff->parameter_block_sizes());

	const Evaluation a = evaluate(*analytic, intr, pose, true, true);
	const Evaluation d = evaluate(*autodiff, intr, pose, true, true);
	ASSERT_TRUE(a.ok) << "trial " << trial;
	ASSERT_TRUE(d.ok) << "trial " << trial;
	expectJacobianNear(a.jIntr, d.jIntr, CameraModel::parameterCount(LensKind::OpenCv5), "intrinsics", trial,
			   1e-9, 0.0);
	expectJacobianNear(a.jPose, d.jPose, 6, "pose", trial, 1e-9, poseTol);

	// Residuals: bit for bit the templated model's at T = double (what Ceres
	// evaluates for a trial step), and with or without Jacobians.
	const Evaluation aPlain = evaluate(*analytic, intr, pose, false, false);
	const Evaluation dPlain = evaluate(*autodiff, intr, pose, false, false);
	ASSERT_TRUE(aPlain.ok && dPlain.ok);
	for (size_t i = 0; i < a.residuals.size(); ++i) {
		ASSERT_EQ(aPlain.residuals[i], dPlain.residuals[i]) << "trial " << trial << " residual " << i;
		ASSERT_EQ(a.residuals[i], aPlain.residuals[i]) << "trial " << trial << " residual " << i;
		// Jets divide by multiplying with the reciprocal: the last bit may differ.
		ASSERT_NEAR(a.residuals[i], d.residuals[i], 1e-12 * std::max(1.0, std::abs(d.residuals[i])));
	}
}

} // namespace

TEST(ReprojectionCost, AnalyticJacobianMatchesAutoDiff)
{
	std::mt19937 rng(42);
	for (int trial = 0; trial < 400; ++trial) {
		const double angle = std::uniform_real_distribution<double>(0.0, 3.1)(rng);
		const Pose pose = randomPose(rng, angle);
		const Intrinsics intr = randomIntrinsics(rng);
		const auto corners = randomCorners(rng, 1 + trial % 60);
		expectSame(corners, intr, pose, trial);
		if (::testing::Test::HasFatalFailure())
			return;
	}
}

// Small rotations take other branches: Ceres' first-order R below its
// threshold (sqrt(epsilon) = 1.49e-8 rad), the series of the rotation
// derivative above it, and the closed form beyond. Just above the threshold
// the autodiff reference itself is off by ~epsilon / angle of the rotation
// derivative: Ceres' R goes through 1 - cos(angle), whose rounding the chain
// rule multiplies by d(w / angle)/dw ~ 1 / angle. (Against Jets in long
// double the analytic derivative stays within 1e-11 there.)
TEST(ReprojectionCost, AnalyticJacobianAtSmallRotations)
{
	std::mt19937 rng(7);
	int trial = 0;
	for (double angle : { 0.0, 1e-12, 1e-9, 1.4e-8, 1.6e-8, 1e-7, 1e-5, 1e-3, 0.0099, 0.0101, 0.05, 0.3 }) {
		const double eps = std::numeric_limits<double>::epsilon();
		const double poseTol = angle * angle > eps ? 4.0 * eps / angle : 0.0;
		for (int rep = 0; rep < 5; ++rep, ++trial) {
			const Pose pose = randomPose(rng, angle);
			const Intrinsics intr = randomIntrinsics(rng);
			expectSame(randomCorners(rng, 20), intr, pose, trial, poseTol);
			if (::testing::Test::HasFatalFailure())
				return;
		}
	}
}

TEST(ReprojectionCost, OneJacobianAtATime)
{
	std::mt19937 rng(3);
	const Pose pose = randomPose(rng, 0.7);
	const Intrinsics intr = randomIntrinsics(rng);
	const auto cost = ReprojectionCost::create(randomCorners(rng, 30));
	const Evaluation both = evaluate(*cost, intr, pose, true, true);
	const Evaluation onlyIntr = evaluate(*cost, intr, pose, true, false);
	const Evaluation onlyPose = evaluate(*cost, intr, pose, false, true);
	ASSERT_TRUE(both.ok && onlyIntr.ok && onlyPose.ok);
	EXPECT_EQ(onlyIntr.jIntr, both.jIntr);
	EXPECT_EQ(onlyPose.jPose, both.jPose);
	EXPECT_EQ(onlyIntr.residuals, both.residuals);
	// The block not asked for is left alone.
	EXPECT_TRUE(std::all_of(onlyIntr.jPose.begin(), onlyIntr.jPose.end(), [](double x) { return std::isnan(x); }));
	EXPECT_TRUE(std::all_of(onlyPose.jIntr.begin(), onlyPose.jIntr.end(), [](double x) { return std::isnan(x); }));
}

TEST(ReprojectionCost, CornerBehindTheCameraIsAnInvalidStep)
{
	std::mt19937 rng(5);
	const Intrinsics intr = randomIntrinsics(rng);
	auto corners = randomCorners(rng, 10);
	// Board turned by 90 degrees about y at z = 0.05: X maps to -Z, so the
	// corner at X = 0.1 lies behind the camera.
	corners[4].X = 0.1;
	const Pose pose = { 0.0, std::acos(0.0), 0.0, 0.0, 0.0, 0.05 };
	const auto analytic = ReprojectionCost::create(corners);
	const auto autodiff = ReprojectionFunctor::create(corners);
	EXPECT_FALSE(evaluate(*analytic, intr, pose, true, true).ok);
	EXPECT_FALSE(evaluate(*analytic, intr, pose, false, false).ok);
	EXPECT_FALSE(evaluate(*autodiff, intr, pose, true, true).ok);
}

namespace {

// Intrinsics of a rational or fisheye lens in CameraModel's layout (skew too:
// the cost carries it for every kind).
Intrinsics randomLensIntrinsics(std::mt19937 &rng, LensKind kind)
{
	auto u = [&](double lo, double hi) { return std::uniform_real_distribution<double>(lo, hi)(rng); };
	Intrinsics p = randomIntrinsics(rng);
	if (kind == LensKind::OpenCv8) {
		p[CameraModel::K4] = u(-0.3, 0.3);
		p[CameraModel::K5] = u(-0.1, 0.1);
		p[CameraModel::K6] = u(-0.05, 0.05);
	} else if (kind == LensKind::DoubleSphere) {
		p[CameraModel::K1] = u(-0.3, 0.3); // xi
		p[CameraModel::K2] = u(0.4, 0.7);  // alpha
	} else if (kind == LensKind::Eucm) {
		p[CameraModel::K1] = u(0.4, 0.7); // alpha
		p[CameraModel::K2] = u(0.8, 1.5); // beta
	} else {
		// fisheye k1..k4 at [K1, K1 + 4); nothing beyond.
		p[CameraModel::K1] = u(-0.1, 0.1);
		p[CameraModel::K1 + 1] = u(-0.05, 0.05);
		p[CameraModel::K1 + 2] = u(-0.01, 0.01);
		p[CameraModel::K1 + 3] = u(-0.005, 0.005);
		p[CameraModel::K3] = 0.0;
	}
	return p;
}

// Central differences of the residuals by one parameter block.
std::vector<double> numericJacobian(const ceres::CostFunction &cost, Intrinsics intr, Pose pose, bool ofIntr)
{
	const int m = cost.num_residuals();
	const int n = ofIntr ? cost.parameter_block_sizes()[0] : 6;
	std::vector<double> J(static_cast<size_t>(m) * n);
	for (int c = 0; c < n; ++c) {
		double &x = ofIntr ? intr[c] : pose[c];
		const double x0 = x, h = 1e-6 * std::max(1.0, std::abs(x0));
		x = x0 + h;
		const Evaluation plus = evaluate(cost, intr, pose, false, false);
		x = x0 - h;
		const Evaluation minus = evaluate(cost, intr, pose, false, false);
		x = x0;
		for (int r = 0; r < m; ++r)
			J[r * n + c] = (plus.residuals[r] - minus.residuals[r]) / (2.0 * h);
	}
	return J;
}

} // namespace

// opencv8, the fisheye, ds and eucm: the analytic Jacobian (from LensModel's
// closed form plus the skew) against autodiff of the templated model and
// against central differences; the intrinsics block holds the kind's parameters only.
TEST(ReprojectionCost, OtherLensKindsMatchAutoDiffAndNumericDifferences)
{
	for (LensKind kind : { LensKind::OpenCv8, LensKind::Fisheye, LensKind::DoubleSphere, LensKind::Eucm }) {
		std::mt19937 rng(kind == LensKind::OpenCv8 ? 81 : 44 + static_cast<int>(kind));
		for (int trial = 0; trial < 200; ++trial) {
			const Pose pose = randomPose(rng, std::uniform_real_distribution<double>(0.0, 3.1)(rng));
			const Intrinsics intr = randomLensIntrinsics(rng, kind);
			const auto corners = randomCorners(rng, 1 + trial % 40);
			const auto analytic = ReprojectionCost::create(corners, kind);
			const auto autodiff = ReprojectionFunctor::create(corners, kind);
			const Evaluation a = evaluate(*analytic, intr, pose, true, true);
			const Evaluation d = evaluate(*autodiff, intr, pose, true, true);
			ASSERT_TRUE(a.ok && d.ok) << lensKindName(kind) << " trial " << trial;
			for (size_t i = 0; i < a.residuals.size(); ++i)
				ASSERT_NEAR(a.residuals[i], d.residuals[i], 1e-9) << lensKindName(kind) << " trial " << trial;
			const int block = CameraModel::parameterCount(kind);
			ASSERT_EQ(analytic->parameter_block_sizes(), autodiff->parameter_block_sizes());
			ASSERT_EQ(analytic->parameter_block_sizes()[0], block) << "the block is the kind's parameters";
			expectJacobianNear(a.jIntr, d.jIntr, block, "intrinsics", trial, 1e-8, 1e-12);
			expectJacobianNear(a.jPose, d.jPose, 6, "pose", trial, 1e-8, 1e-12);
			if (trial % 10 == 0) {
				expectJacobianNear(a.jIntr, numericJacobian(*analytic, intr, pose, true), block,
						   "numeric intrinsics", trial, 1e-5, 1e-6);
				expectJacobianNear(a.jPose, numericJacobian(*analytic, intr, pose, false), 6, "numeric pose", trial,
						   1e-5, 1e-6);
			}
			if (::testing::Test::HasFatalFailure())
				return;
		}
	}
}

// A fisheye sees points behind the image plane: the cost projects them.
TEST(ReprojectionCost, FisheyeProjectsBehindTheImagePlane)
{
	std::mt19937 rng(9);
	Intrinsics intr = randomLensIntrinsics(rng, LensKind::Fisheye);
	// Board turned by 100 degrees about y at z = 0.01: X = 0.1 lands behind the camera.
	std::vector<ReprojectionCorner> corners = { { 0.1, 0.0, 600.0, 300.0 }, { 0.05, 0.02, 500.0, 300.0 } };
	const Pose pose = { 0.0, 100.0 * M_PI / 180.0, 0.0, 0.0, 0.0, 0.01 };
	const Evaluation fish = evaluate(*ReprojectionCost::create(corners, LensKind::Fisheye), intr, pose, true, true);
	ASSERT_TRUE(fish.ok);
	for (double r : fish.residuals)
		EXPECT_TRUE(std::isfinite(r));
	EXPECT_FALSE(evaluate(*ReprojectionCost::create(corners, LensKind::OpenCv8), intr, pose, true, true).ok);
	// So do ds and eucm, analytic and autodiff alike, within their valid
	// region: the board through the camera's centre, turned by 5 degrees
	// about y, puts both corners 95 degrees off the axis.
	const Pose within = { 0.0, 5.0 * M_PI / 180.0, 0.0, 0.0, 0.0, 0.0 };
	for (LensKind kind : { LensKind::DoubleSphere, LensKind::Eucm }) {
		const Intrinsics wide = randomLensIntrinsics(rng, kind);
		const Evaluation a = evaluate(*ReprojectionCost::create(corners, kind), wide, within, true, true);
		const Evaluation d = evaluate(*ReprojectionFunctor::create(corners, kind), wide, within, true, true);
		ASSERT_TRUE(a.ok && d.ok) << lensKindName(kind);
		// At 169 degrees (the pose above) they are outside it: an invalid step.
		EXPECT_FALSE(evaluate(*ReprojectionCost::create(corners, kind), wide, pose, true, true).ok);
		EXPECT_FALSE(evaluate(*ReprojectionFunctor::create(corners, kind), wide, pose, true, true).ok);
		for (size_t i = 0; i < a.residuals.size(); ++i)
			EXPECT_NEAR(a.residuals[i], d.residuals[i], 1e-9);
	}
}

// Weighted corners (corner_weights.h): the residuals and both Jacobians are
// whitened alike in the analytic cost and the autodiff reference, for every kind.
TEST(ReprojectionCost, WhitenedCornersMatchAutoDiff)
{
	std::mt19937 rng(5);
	auto u = [&](double lo, double hi) { return std::uniform_real_distribution<double>(lo, hi)(rng); };
	for (int trial = 0; trial < 100; ++trial) {
		const Pose pose = randomPose(rng, u(0.0, 3.1));
		const Intrinsics intr = randomIntrinsics(rng);
		std::vector<ReprojectionCorner> corners = randomCorners(rng, 1 + trial % 30);
		for (size_t i = 0; i < corners.size(); i += 2) {
			corners[i].wuu = u(0.1, 1.0);
			corners[i].wuv = u(-0.5, 0.5);
			corners[i].wvv = u(0.1, 1.0);
		}
		expectSame(corners, intr, pose, trial);
		if (::testing::Test::HasFatalFailure())
			return;
		// The whitened residual of a corner is its weight times the plain one.
		std::vector<ReprojectionCorner> plain = corners;
		for (auto &c : plain)
			c = { c.X, c.Y, c.u, c.v };
		const Evaluation w = evaluate(*ReprojectionCost::create(corners), intr, pose, false, false);
		const Evaluation p = evaluate(*ReprojectionCost::create(plain), intr, pose, false, false);
		ASSERT_TRUE(w.ok && p.ok);
		for (size_t i = 0; i < corners.size(); ++i) {
			const ReprojectionCorner &c = corners[i];
			EXPECT_DOUBLE_EQ(w.residuals[2 * i], c.wuu * p.residuals[2 * i] + c.wuv * p.residuals[2 * i + 1]);
			EXPECT_DOUBLE_EQ(w.residuals[2 * i + 1], c.wvv * p.residuals[2 * i + 1]);
		}
	}
}
