// The rig's start from the views' own board poses (RigView::rtCamBoard, as the
// cameras' own calibrations fitted them) instead of PnP: the solve lands where
// the PnP start lands, and the poses given are the ones taken.
#include <gtest/gtest.h>

#include <algorithm>
#include <string>

#include "calibrator.h"
#include "renderer.h"
#include "rig_calibration.h"
#include "rig_test_pair.h"

using namespace calibd;

namespace {

using calibd::testing::kRigTestRightFromLeft;
using calibd::testing::rigTestBoard;
using calibd::testing::rigTestTruth;

// Each camera's views of `count` instants (named by instant) and its own calibration of them.
struct Scene {
	std::vector<std::vector<ViewObservation>> views; // [camera][instant]
	std::vector<Calibration> own;
};

Scene scene(int count)
{
	const auto cams = rigTestTruth();
	const auto poses = generatePoses(cams[0], rigTestBoard(), count, 5);
	std::vector<RtCamBoard> right;
	for (const RtCamBoard &p : poses)
		right.push_back(composePoses(kRigTestRightFromLeft, p));
	Scene s;
	s.views = { syntheticObservations(cams[0], rigTestBoard(), poses, 0.2, 1),
		    syntheticObservations(cams[1], rigTestBoard(), right, 0.2, 2) };
	for (auto &camera : s.views) {
		for (size_t i = 0; i < camera.size(); ++i)
			camera[i].name = std::to_string(i);
		CalibrationError err;
		const auto cal = Calibrator().calibrate(rigTestBoard(), { 640, 480 }, camera, &err);
		EXPECT_TRUE(cal) << err.message;
		s.own.push_back(cal ? *cal : Calibration{});
	}
	return s;
}

// The rig's views; with `withPoses` each carries its camera's own pose of it.
std::vector<RigView> rigViews(const Scene &s, bool withPoses)
{
	std::vector<RigView> out;
	for (size_t i = 0; i < s.views[0].size(); ++i)
		for (int c = 0; c < 2; ++c) {
			RigView v{ c, int(i), s.views[c][i] };
			const auto &names = s.own[c].viewNames;
			const auto at = std::find(names.begin(), names.end(), v.view.name);
			if (withPoses && at != names.end())
				v.rtCamBoard = s.own[c].poses[size_t(at - names.begin())];
			out.push_back(std::move(v));
		}
	return out;
}

} // namespace

TEST(RigStart, OwnPosesLandWherePnPDoes)
{
	const Scene s = scene(15);
	ASSERT_EQ(s.own[0].poses.size(), 15u);
	const std::vector<CameraModel> start = { s.own[0].model, s.own[1].model };
	CalibrationError err;
	const auto pnp = calibrateRig(rigTestBoard(), start, rigViews(s, false), {}, &err);
	ASSERT_TRUE(pnp) << err.message;
	const auto own = calibrateRig(rigTestBoard(), start, rigViews(s, true), {}, &err);
	ASSERT_TRUE(own) << err.message;
	// The same minimum: within a hundredth of the reported sigma.
	for (int k = 0; k < 3; ++k) {
		EXPECT_NEAR(own->rtCamRef[1].rvec[k], pnp->rtCamRef[1].rvec[k], 0.01 * pnp->rtCamRefSigma[1][k]);
		EXPECT_NEAR(own->rtCamRef[1].tvec[k], pnp->rtCamRef[1].tvec[k], 0.01 * pnp->rtCamRefSigma[1][3 + k]);
	}
	EXPECT_NEAR(own->rms, pnp->rms, 1e-6);
}

// A view that camera 1 alone saw, given a pose far off: the start takes it,
// so its corners are judged there and left out (PnP would have posed it well).
TEST(RigStart, TheGivenPoseIsTheOneTaken)
{
	const Scene s = scene(15);
	const std::vector<CameraModel> start = { s.own[0].model, s.own[1].model };
	for (bool withPoses : { false, true }) {
		std::vector<RigView> views = rigViews(s, withPoses);
		views.erase(views.begin() + 6); // instant 3's camera 0 view: camera 1 alone saw it
		ASSERT_EQ(views[6].camera, 1);
		ASSERT_EQ(views[6].instant, 3);
		if (withPoses)
			views[6].rtCamBoard->rvec[0] += 0.3;
		CalibrationError err;
		const auto rig = calibrateRig(rigTestBoard(), start, views, {}, &err);
		ASSERT_TRUE(rig) << err.message;
		EXPECT_EQ(rig->outliersDropped, withPoses ? int(rigTestBoard().cornerCount()) : 0) << withPoses;
	}
}
