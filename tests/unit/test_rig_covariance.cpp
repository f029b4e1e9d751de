// The rig's pose covariance by the Schur complement of the board poses
// (rigPoseCovariance) against ceres::Covariance on the same solve: three
// cameras of different lens models (one rational), an instant seen by one
// camera alone, and a few corners px off (the outlier pass off, so that they
// stay in). The two must agree to rounding.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include "renderer.h"
#include "rig_calibration.h"

using namespace calibd;

namespace {

PatternSpec board()
{
	PatternSpec p;
	p.cols = 9;
	p.rows = 6;
	p.squareSize = 0.025;
	return p;
}

struct Rig {
	std::vector<CameraModel> cameras;
	std::vector<RtCamBoard> rtCamRef;
};

Rig truth()
{
	Rig r;
	r.cameras = {
		CameraModel::fromOpenCv(LensKind::OpenCv5, cv::Matx33d(610.0, 0, 322.0, 0, 608.0, 241.0, 0, 0, 1),
					{ -0.21, 0.05, 0.0004, -0.0003, 0.0 }, { 640, 480 }),
		CameraModel::fromOpenCv(LensKind::OpenCv8, cv::Matx33d(596.0, 0, 316.5, 0, 597.5, 244.0, 0, 0, 1),
					{ -0.18, 0.03, -0.0002, 0.0005, 0.001, 0.01, 0.002, 0.0005 }, { 640, 480 }),
		CameraModel::fromOpenCv(LensKind::OpenCv5, cv::Matx33d(640.0, 0, 330.0, 0, 641.0, 236.0, 0, 0, 1),
					{ -0.12, 0.02, 0.0, 0.0, 0.0 }, { 640, 480 }),
	};
	r.rtCamRef = { RtCamBoard{}, { cv::Vec3d(0.010, -0.035, 0.006), cv::Vec3d(-0.12, 0.002, 0.003) },
		       { cv::Vec3d(-0.02, 0.06, 0.01), cv::Vec3d(0.09, -0.01, 0.004) } };
	return r;
}

std::vector<RigView> views(const Rig &rig)
{
	const auto poses = generatePoses(rig.cameras[0], board(), 16, 7);
	std::vector<RigView> out;
	for (size_t c = 0; c < rig.cameras.size(); ++c) {
		std::vector<RtCamBoard> seen;
		for (const RtCamBoard &p : poses)
			seen.push_back(composePoses(rig.rtCamRef[c], p));
		auto obs = syntheticObservations(rig.cameras[c], board(), seen, 0.15, 11 + uint32_t(c));
		for (int i = 0; i < int(obs.size()); ++i) {
			if (c > 0 && i == 3)
				continue; // instant 3: the reference alone
			if (i % 4 == 1)
				obs[i].imagePoints[5] += cv::Point2f(2.5f, -1.5f);
			out.push_back({ int(c), i, obs[i] });
		}
	}
	return out;
}

} // namespace

TEST(RigCovariance, SchurComplementIsCeresCovariance)
{
	const Rig t = truth();
	std::vector<CameraModel> start = t.cameras;
	for (CameraModel &m : start)
		m.params[CameraModel::Fx] *= 1.003;
	RigCalibratorOptions o;
	o.outlierSigma = 0.0;
	CalibrationError err;
	const auto ours = calibrateRig(board(), start, views(t), o, &err);
	ASSERT_TRUE(ours) << err.message;
	o.ceresCovariance = true;
	const auto ceres = calibrateRig(board(), start, views(t), o, &err);
	ASSERT_TRUE(ceres) << err.message;
	for (size_t c = 1; c < t.cameras.size(); ++c) {
		const PoseSigma s = poseSigmaOf(*ours, c);
		printf("camera %zu: sigma %.5f deg %.4f mm (ceres::Covariance %.5f deg %.4f mm); %.1f / %.1f ms in all\n",
		       c, s.rotationDeg, s.translationMm, poseSigmaOf(*ceres, c).rotationDeg,
		       poseSigmaOf(*ceres, c).translationMm, ours->summary.timeMs, ceres->summary.timeMs);
		for (int k = 0; k < 6; ++k) {
			const double a = ours->rtCamRefSigma[c][k], b = ceres->rtCamRefSigma[c][k];
			ASSERT_GT(b, 0.0);
			EXPECT_NEAR(a, b, 1e-6 * b) << "camera " << c << " coordinate " << k;
		}
	}
	for (int k = 0; k < 6; ++k)
		EXPECT_EQ(ours->rtCamRefSigma[0][k], 0.0);
}

// With every intrinsic held, only the poses' own covariance is left: smaller
// than with the intrinsics free, and again as ceres::Covariance gives it.
TEST(RigCovariance, HeldIntrinsicsAsCeresHasThem)
{
	const Rig t = truth();
	RigCalibratorOptions o;
	o.outlierSigma = 0.0;
	o.fixIntrinsics = true;
	CalibrationError err;
	const auto held = calibrateRig(board(), t.cameras, views(t), o, &err);
	ASSERT_TRUE(held) << err.message;
	o.ceresCovariance = true;
	const auto ceres = calibrateRig(board(), t.cameras, views(t), o, &err);
	ASSERT_TRUE(ceres) << err.message;
	o = {};
	o.outlierSigma = 0.0;
	const auto free = calibrateRig(board(), t.cameras, views(t), o, &err);
	ASSERT_TRUE(free) << err.message;
	for (size_t c = 1; c < t.cameras.size(); ++c) {
		for (int k = 0; k < 6; ++k)
			EXPECT_NEAR(held->rtCamRefSigma[c][k], ceres->rtCamRefSigma[c][k], 1e-6 * ceres->rtCamRefSigma[c][k]);
		EXPECT_LT(poseSigmaOf(*held, c).rotationDeg, poseSigmaOf(*free, c).rotationDeg);
		EXPECT_LT(poseSigmaOf(*held, c).translationMm, poseSigmaOf(*free, c).translationMm);
	}
}

