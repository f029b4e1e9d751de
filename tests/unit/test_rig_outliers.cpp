// The rig's outlier pass on a printed board a little off its nominal size: a
// board 1.5 % wider than tall (a printer's stretch) seen by three
// narrow cameras rolled 120 degrees from each other. Each camera alone absorbs
// most of the stretch; the rig's start, which poses each instant's board from
// one camera and predicts the others through the rig, does not: judged there,
// whole views of the other cameras sat beyond the outlier threshold and were
// dropped. Judged under each view's own pose, the start keeps them, and so
// does each solve after it.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <random>

#include <opencv2/calib3d.hpp>

#include "renderer.h"
#include "rig_calibration.h"
#include "uncertainty.h"

using namespace calibd;

namespace {

PatternSpec board()
{
	PatternSpec p;
	p.cols = 9;
	p.rows = 6;
	p.squareSize = 0.02;
	return p;
}

CameraModel camera(double fx, double cx, double cy)
{
	return CameraModel::fromOpenCv(LensKind::OpenCv5, cv::Matx33d(fx, 0.0, cx, 0.0, fx * 1.001, cy, 0.0, 0.0, 1.0),
				       { -0.3, 0.8, 0.0005, -0.0003, 0.0 }, { 1280, 1024 });
}

// Camera c rolled by 120 c degrees about its axis, 38 mm from the reference, all
// looking at a point 0.45 m ahead.
RtCamBoard camFromRef(int c)
{
	const double roll = c * 2.0 * M_PI / 3.0;
	const cv::Vec3d position(0.038 * std::cos(roll + 0.3) * (c > 0), 0.038 * std::sin(roll + 0.3) * (c > 0), 0.0);
	const cv::Vec3d toward = cv::Vec3d(0.0, 0.0, 0.45) - position;
	// Turn the axis toward the target, then roll.
	const cv::Vec3d z = toward / cv::norm(toward);
	const cv::Vec3d axis = cv::Vec3d(0, 0, 1).cross(z);
	const double angle = std::asin(std::min(1.0, cv::norm(axis)));
	cv::Matx33d turn, rollM;
	cv::Rodrigues(cv::norm(axis) > 0 ? cv::Vec3d(axis * (angle / cv::norm(axis))) : cv::Vec3d(), turn);
	cv::Rodrigues(cv::Vec3d(0, 0, roll), rollM);
	const cv::Matx33d R_ref_cam = turn * rollM; // camera axes in the reference
	const cv::Matx33d R = R_ref_cam.t();
	RtCamBoard p;
	cv::Rodrigues(R, p.rvec);
	p.tvec = -(R * position);
	return p;
}

} // namespace

TEST(RigOutliers, AStretchedBoardKeepsEveryCamerasViews)
{
	const PatternSpec pattern = board();
	std::vector<CameraModel> truth = { camera(2800.0, 641.0, 512.0), camera(2830.0, 650.0, 505.0),
					   camera(2790.0, 630.0, 520.0) };
	std::vector<cv::Point3d> stretched = pattern.boardPoints();
	for (cv::Point3d &p : stretched) {
		p.x *= 1.0075;
		p.y *= 0.9925;
	}
	PoseSetOptions po;
	po.minCoverage = 0.04; // small boards: each view's own pose is the less certain
	po.maxCoverage = 0.1;
	const auto poses = generatePoses(truth[0], pattern, 24, 3, po);
	std::mt19937 rng(9);
	std::normal_distribution<double> noise(0.0, 0.3);
	std::vector<RigView> views;
	std::vector<std::vector<ViewObservation>> own(truth.size());
	for (size_t i = 0; i < poses.size(); ++i)
		for (int c = 0; c < 3; ++c) {
			std::vector<cv::Point2d> px;
			if (!projectBoard(truth[c], composePoses(camFromRef(c), poses[i]), stretched, &px))
				continue;
			ViewObservation v{ "c" + std::to_string(c) + "_" + std::to_string(i), {}, {} };
			bool inside = true;
			for (const cv::Point2d &q : px) {
				inside = inside && q.x > 2 && q.y > 2 && q.x < 1277 && q.y < 1021;
				v.imagePoints.emplace_back(float(q.x + noise(rng)), float(q.y + noise(rng)));
			}
			if (!inside)
				continue;
			views.push_back({ c, int(i), v });
			own[c].push_back(v);
		}
	std::vector<CameraModel> start;
	for (int c = 0; c < 3; ++c) {
		CalibrationError err;
		const auto k = Calibrator(CalibratorOptions{}).calibrate(pattern, { 1280, 1024 }, own[c], &err);
		ASSERT_TRUE(k) << err.message;
		printf("camera %d alone: %zu views, RMS %.3f px\n", c, own[c].size(), k->rms);
		start.push_back(k->model);
	}
	CalibrationError err;
	const auto rig = calibrateRig(pattern, start, views, {}, &err);
	ASSERT_TRUE(rig) << err.message;
	const int corners = int(views.size()) * int(pattern.boardPoints().size());
	printf("rig: %zu views, %d corners, %d dropped (threshold %.2f px), RMS %.3f px (%.3f %.3f %.3f)\n", views.size(),
	       corners, rig->outliersDropped, rig->outlierThresholdPx, rig->rms, rig->cameraRms[0], rig->cameraRms[1],
	       rig->cameraRms[2]);
	EXPECT_LT(rig->outliersDropped, corners / 50) << "the rig's start dropped good corners";
	for (int c = 1; c < 3; ++c) {
		EXPECT_TRUE(std::isfinite(poseSigmaOf(*rig, c).rotationDeg));
		EXPECT_LT(rig->cameraRms[c], 1.5);
	}
}
