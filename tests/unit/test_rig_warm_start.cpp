// The rig's re-solve after one more instant, warm-started from the last
// solve (as the daemon's rig session runs it), lands where the cold solve from
// each camera's own calibration lands; a warm start of another lens kind is
// not taken.
#include <gtest/gtest.h>

#include <cmath>

#include "renderer.h"
#include "rig_calibration.h"
#include "rig_test_pair.h"

using namespace calibd;

namespace {

using calibd::testing::kRigTestRightFromLeft;
using calibd::testing::rigTestBoard;
using calibd::testing::rigTestTruth;

std::vector<RigView> views(int count)
{
	const auto cams = rigTestTruth();
	const auto poses = generatePoses(cams[0], rigTestBoard(), count, 5);
	std::vector<RtCamBoard> right;
	for (const RtCamBoard &p : poses)
		right.push_back(composePoses(kRigTestRightFromLeft, p));
	const auto l = syntheticObservations(cams[0], rigTestBoard(), poses, 0.2, 1);
	const auto r = syntheticObservations(cams[1], rigTestBoard(), right, 0.2, 2);
	std::vector<RigView> out;
	for (size_t i = 0; i < poses.size(); ++i) {
		out.push_back({ 0, int(i), l[i] });
		out.push_back({ 1, int(i), r[i] });
	}
	return out;
}

RigWarmStart warmFrom(const RigCalibration &rig)
{
	RigWarmStart w{ rig.cameras, rig.rtCamRef, {} };
	for (const RtCamBoard &b : rig.rtRefBoard)
		w.rtRefBoard.push_back(b);
	return w;
}

} // namespace

TEST(RigWarmStart, ReSolveLandsWhereTheColdSolveDoes)
{
	const std::vector<RigView> all = views(15);
	ASSERT_EQ(all.size(), 30u);
	const std::vector<RigView> first(all.begin(), all.end() - 2);
	std::vector<CameraModel> start = rigTestTruth();
	for (CameraModel &m : start)
		m.params[CameraModel::Fx] *= 1.01; // each camera's own calibration, a little off
	CalibrationError err;
	const auto before = calibrateRig(rigTestBoard(), start, first, {}, &err);
	ASSERT_TRUE(before) << err.message;
	const auto cold = calibrateRig(rigTestBoard(), start, all, {}, &err);
	ASSERT_TRUE(cold) << err.message;
	const RigWarmStart warm = warmFrom(*before);
	const auto hot = calibrateRig(rigTestBoard(), start, all, {}, &err, &warm);
	ASSERT_TRUE(hot) << err.message;
	printf("cold %d iterations cost %.9f -> %.9f (%s); warm %d iterations cost %.9f -> %.9f\n", cold->summary.iterations, cold->summary.initialCost, cold->summary.finalCost, cold->summary.termination.c_str(), hot->summary.iterations, hot->summary.initialCost, hot->summary.finalCost);
	for (int k = 0; k < 3; ++k) {
		EXPECT_NEAR(hot->rtCamRef[1].rvec[k], cold->rtCamRef[1].rvec[k], 1e-6);
		EXPECT_NEAR(hot->rtCamRef[1].tvec[k], cold->rtCamRef[1].tvec[k], 1e-6);
	}
	EXPECT_NEAR(hot->rms, cold->rms, 1e-6);
	EXPECT_NEAR(hot->rtCamRefSigma[1][0], cold->rtCamRefSigma[1][0], 1e-4 * cold->rtCamRefSigma[1][0]);
	// The new instant, which the warm start has no pose for, was posed and solved.
	EXPECT_TRUE(hot->instantSeen.back());
}

// A warm start of another lens kind (the camera's own model changed since) is
// left: the solve starts cold, with the start's kinds.
TEST(RigWarmStart, AnotherLensKindStartsCold)
{
	const std::vector<RigView> all = views(12);
	CalibrationError err;
	const auto cold = calibrateRig(rigTestBoard(), rigTestTruth(), all, {}, &err);
	ASSERT_TRUE(cold) << err.message;
	RigWarmStart warm = warmFrom(*cold);
	warm.cameras[1] = CameraModel::fromOpenCv(LensKind::Fisheye, rigTestTruth()[1].cameraMatrix(), { 0.0, 0.0, 0.0, 0.0 },
						  { 640, 480 });
	warm.rtCamRef[1].tvec[0] += 0.5; // far off: taken, it would show
	const auto again = calibrateRig(rigTestBoard(), rigTestTruth(), all, {}, &err, &warm);
	ASSERT_TRUE(again) << err.message;
	EXPECT_EQ(again->cameras[1].kind, LensKind::OpenCv5);
	EXPECT_NEAR(again->rtCamRef[1].tvec[0], cold->rtCamRef[1].tvec[0], 1e-9);
}
