// The check of a saved rig: the same rig holds; the second camera turned by
// 0.3 degrees on the rig is found moved in its pose while each camera alone
// still holds; too few instants together leave the pose undecided.
#include <gtest/gtest.h>

#include <cstdio>

#include "renderer.h"
#include "rig_check.h"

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

CameraModel camera(double fx, double k1)
{
	return CameraModel::fromOpenCv(LensKind::OpenCv5, cv::Matx33d(fx, 0.0, 321.4, 0.0, fx - 1.0, 238.7, 0.0, 0.0, 1.0),
				       { k1, 0.01, 0.0006, -0.0004, 0.0 }, { 640, 480 });
}

// The right camera 8 cm to the right of the left, turned 2 degrees towards it.
RtCamBoard rightFromLeft(double extraDeg = 0.0)
{
	RtCamBoard t;
	t.rvec = cv::Vec3d(0.0, -2.0 + extraDeg, 0.0) * (M_PI / 180.0);
	t.tvec = cv::Vec3d(-0.08, 0.0, 0.0);
	return t;
}

// `count` instants of both cameras: board poses for the left, seen by the right through `rig`.
std::vector<RigView> rigViews(const std::vector<CameraModel> &cams, const RtCamBoard &rig, uint32_t seed, int count)
{
	const auto poses = generatePoses(cams[0], board(), count, seed);
	std::vector<RtCamBoard> right;
	for (const RtCamBoard &p : poses)
		right.push_back(composePoses(rig, p));
	const auto left = syntheticObservations(cams[0], board(), poses, 0.1, seed + 1);
	const auto other = syntheticObservations(cams[1], board(), right, 0.1, seed + 2);
	std::vector<RigView> views;
	for (int i = 0; i < count; ++i) {
		views.push_back({ 0, i, left[i] });
		views.push_back({ 1, i, other[i] });
	}
	return views;
}

// The saved rig as a joint solve gives it (from each camera's own
// calibration, on 16 instants of its own): intrinsics and pose together, as
// a camchain holds them (no covariance).
struct SavedRig {
	std::vector<Calibration> cameras;
	std::vector<RtCamBoard> rtCamRef;
};

SavedRig savedRig(const std::vector<CameraModel> &cams)
{
	const std::vector<RigView> views = rigViews(cams, rightFromLeft(), 40, 16);
	std::vector<CameraModel> start;
	for (size_t c = 0; c < cams.size(); ++c) {
		std::vector<ViewObservation> own;
		for (const RigView &v : views)
			if (v.camera == static_cast<int>(c))
				own.push_back(v.view);
		CalibrationError err;
		const auto k = Calibrator(CalibratorOptions{}).calibrate(board(), { 640, 480 }, own, &err);
		EXPECT_TRUE(k) << err.message;
		start.push_back(k ? k->model : cams[c]);
	}
	CalibrationError err;
	const auto rig = calibrateRig(board(), start, views, {}, &err);
	EXPECT_TRUE(rig) << err.message;
	SavedRig out;
	if (!rig)
		return out;
	for (const CameraModel &m : rig->cameras) {
		Calibration c;
		c.model = m;
		out.cameras.push_back(c);
	}
	out.rtCamRef = rig->rtCamRef;
	return out;
}

void print(const char *what, const RigCheck &r)
{
	printf("%s: %s; right alone %s (%.2f sigma); right in the rig: %s\n", what, checkVerdictName(r.verdict),
	       checkVerdictName(r.cameras[1].verdict), r.cameras[1].sigmas, r.poses[1].reason.c_str());
}

} // namespace

TEST(RigCheck, TheSameRigHoldsATurnedCameraHasMoved)
{
	const std::vector<CameraModel> cams = { camera(520.0, -0.05), camera(530.0, -0.08) };
	const SavedRig s = savedRig(cams);
	ASSERT_EQ(s.cameras.size(), 2u);
	const std::vector<Calibration> &saved = s.cameras;
	const std::vector<RtCamBoard> &rig = s.rtCamRef;
	const Calibrator calibrator{ CalibratorOptions{} };
	for (uint32_t seed : { 3u, 7u, 11u }) {
		const RigCheck same = checkRig(saved, rig, calibrator, board(), rigViews(cams, rightFromLeft(), seed, 12));
		print("same rig", same);
		EXPECT_EQ(same.verdict, CheckVerdict::Holds) << same.poses[1].reason;
		EXPECT_EQ(same.poses[1].instants, 12);
		EXPECT_LT(same.poses[1].rotationDeg, 0.05);

		const RigCheck turned =
			checkRig(saved, rig, calibrator, board(), rigViews(cams, rightFromLeft(0.3), seed, 12));
		print("turned 0.3 deg", turned);
		EXPECT_EQ(turned.verdict, CheckVerdict::Moved);
		EXPECT_EQ(turned.cameras[1].verdict, CheckVerdict::Holds) << "the lens did not change";
		EXPECT_EQ(turned.poses[1].verdict, CheckVerdict::Moved) << turned.poses[1].reason;
		EXPECT_NEAR(turned.poses[1].rotationDeg, 0.3, 0.05);
		EXPECT_NE(turned.poses[1].reason.find("moved on the rig"), std::string::npos);
	}
	const RigCheck few = checkRig(saved, rig, calibrator, board(), rigViews(cams, rightFromLeft(), 3, 2));
	EXPECT_EQ(few.poses[1].verdict, CheckVerdict::Undecided);
	EXPECT_NE(few.verdict, CheckVerdict::Holds);
}
