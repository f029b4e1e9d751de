#include <chrono>
#include <algorithm>
#include <cmath>
#include <cstdlib>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "calibrator.h"
#include "detector.h"
#include "renderer.h"

using namespace calibd;

namespace {

PatternSpec board96()
{
	PatternSpec p;
	p.cols = 9;
	p.rows = 6;
	p.squareSize = 0.025;
	return p;
}

CameraModel trueCamera()
{
	return CameraModel::fromOpenCv(cv::Matx33d(901.0, 0.0, 643.2, 0.0, 899.2, 357.6, 0.0, 0.0, 1.0),
				       { -0.25, 0.08, 0.0008, -0.0005, 0.0 }, { 1280, 720 });
}

struct Errors {
	double fxRel, fyRel, cx, cy;
	double maxRayPx, medianRayPx;       // rays compared in the camera frame as they are
	double maxAlignedPx, medianAlignedPx; // after the best rotation between the two frames
};

cv::Vec3d unitRay(const cv::Point2d &xy)
{
	const cv::Vec3d r(xy.x, xy.y, 1.0);
	return r / cv::norm(r);
}

cv::Point2d projectRay(const CameraModel &m, const cv::Vec3d &r)
{
	return m.projectNormalized({ r[0] / r[2], r[1] / r[2] });
}

double median(std::vector<double> v)
{
	std::sort(v.begin(), v.end());
	return v.empty() ? 0.0 : v[v.size() / 2];
}

// Compares an estimate with the truth. Rays are sampled every 8 px over the
// union of the areas the boards covered (the convex hulls of their corners):
// undistorted with the true model, projected with the estimate. A principal
// point error is indistinguishable from a small rotation of the camera frame
// (its uncertainty is ~0.2 px here, whatever the solver), so the error is also
// given after the best-fitting rotation between the two models' frames (as
// mrcal compares models), which leaves the difference in the lens shape.
Errors compare(const CameraModel &truth, const CameraModel &est, const std::vector<std::vector<cv::Point2f>> &seen)
{
	Errors e{};
	e.fxRel = std::abs(est.fx() - truth.fx()) / truth.fx();
	e.fyRel = std::abs(est.fy() - truth.fy()) / truth.fy();
	e.cx = std::abs(est.cx() - truth.cx());
	e.cy = std::abs(est.cy() - truth.cy());
	cv::Mat covered = cv::Mat::zeros(truth.imageSize, CV_8UC1);
	for (const auto &corners : seen) {
		std::vector<cv::Point> hull;
		std::vector<cv::Point> pts;
		for (const auto &p : corners)
			pts.emplace_back(cvRound(p.x), cvRound(p.y));
		cv::convexHull(pts, hull);
		cv::fillConvexPoly(covered, hull, 255);
	}
	std::vector<cv::Point2d> pixels;
	std::vector<cv::Vec3d> raysTrue, raysEst;
	for (int v = 0; v < truth.imageSize.height; v += 8) {
		for (int u = 0; u < truth.imageSize.width; u += 8) {
			cv::Point2d a, b;
			if (covered.at<uint8_t>(v, u) && truth.undistort({ double(u), double(v) }, &a) &&
			    est.undistort({ double(u), double(v) }, &b)) {
				pixels.emplace_back(u, v);
				raysTrue.push_back(unitRay(a));
				raysEst.push_back(unitRay(b));
			}
		}
	}
	EXPECT_GT(pixels.size(), 3000u); // the boards covered a good part of the image

	// Kabsch: the rotation taking the true rays onto the estimated ones.
	cv::Matx33d M = cv::Matx33d::zeros();
	for (size_t i = 0; i < pixels.size(); ++i)
		M += raysEst[i] * raysTrue[i].t();
	cv::Mat w, U, Vt;
	cv::SVD::compute(cv::Mat(M), w, U, Vt);
	cv::Matx33d R = cv::Matx33d(cv::Mat(U * Vt));
	if (cv::determinant(R) < 0.0) {
		cv::Mat D = cv::Mat::eye(3, 3, CV_64F);
		D.at<double>(2, 2) = -1.0;
		R = cv::Matx33d(cv::Mat(U * D * Vt));
	}

	std::vector<double> direct, aligned;
	for (size_t i = 0; i < pixels.size(); ++i) {
		direct.push_back(cv::norm(projectRay(est, raysTrue[i]) - pixels[i]));
		aligned.push_back(cv::norm(projectRay(est, R * raysTrue[i]) - pixels[i]));
	}
	e.maxRayPx = direct.empty() ? 0.0 : *std::max_element(direct.begin(), direct.end());
	e.maxAlignedPx = aligned.empty() ? 0.0 : *std::max_element(aligned.begin(), aligned.end());
	e.medianRayPx = median(direct);
	e.medianAlignedPx = median(aligned);
	return e;
}

void expectAccurate(const Errors &e)
{
	EXPECT_LT(e.fxRel, 1e-3);
	EXPECT_LT(e.fyRel, 1e-3);
	EXPECT_LT(e.cx, 0.5);
	EXPECT_LT(e.cy, 0.5);
	// As compared directly the principal point error shows through (< 0.5 px above).
	EXPECT_LT(e.maxRayPx, 0.6);
	EXPECT_LT(e.maxAlignedPx, 0.1);
	std::printf("fx %.2e  fy %.2e (relative)  cx %.3f px  cy %.3f px  ray error median %.3f max %.3f px; "
		    "after rotation fit median %.3f max %.3f px\n",
		    e.fxRel, e.fyRel, e.cx, e.cy, e.medianRayPx, e.maxRayPx, e.medianAlignedPx, e.maxAlignedPx);
}

} // namespace

TEST(SyntheticCalibration, TrueCornersWithNoise)
{
	const CameraModel cam = trueCamera();
	const PatternSpec pattern = board96();
	const auto poses = generatePoses(cam, pattern, 20, 42);
	ASSERT_EQ(poses.size(), 20u);
	// 0.03 px per axis (0.042 px RMS in 2D): what the sub-pixel detector
	// achieves on the rendered images of the test below.
	const auto views = syntheticObservations(cam, pattern, poses, 0.03, 7);
	CalibrationError err;
	auto calib = Calibrator().calibrate(pattern, cam.imageSize, views, &err);
	ASSERT_TRUE(calib) << err.message;
	EXPECT_TRUE(calib->summary.usable) << calib->summary.brief();
	std::printf("%s; rms %.4f px; stddev fx %.3f cx %.3f k1 %.2e\n", calib->summary.brief().c_str(), calib->rms,
		    calib->stddev[CameraModel::Fx], calib->stddev[CameraModel::Cx], calib->stddev[CameraModel::K1]);
	if (const char *dir = std::getenv("CALIBD_SYNTHETIC_DUMP")) {
		// Debug aid: write the rendered views for inspection.
		const Renderer renderer(cam);
		for (size_t i = 0; i < poses.size(); ++i)
			cv::imwrite(std::string(dir) + "/view" + std::to_string(i) + ".png", renderer.render(pattern, poses[i]).image);
	}
	std::vector<std::vector<cv::Point2f>> seen;
	for (const auto &v : views)
		seen.push_back(v.imagePoints);
	expectAccurate(compare(cam, calib->model, seen));
}

TEST(SyntheticCalibration, RenderedImagesThroughTheDetector)
{
	const CameraModel cam = trueCamera();
	const PatternSpec pattern = board96();
	const auto poses = generatePoses(cam, pattern, 20, 42);
	ASSERT_EQ(poses.size(), 20u);

	RenderOptions ro;
	ro.supersample = 4;
	ro.blurSigma = 0.6;
	ro.noiseSigma = 2.0;
	const Renderer renderer(cam, ro);
	// Accuracy, not speed, is under test here (the machine may be busy).
	DetectorOptions dopt;
	dopt.timeBudgetMs = 5000.0;
	dopt.exhaustive = true;
	const Detector detector(pattern, dopt);

	std::vector<ViewObservation> views;
	std::vector<std::vector<cv::Point2f>> seen;
	double sumSq = 0.0;
	int n = 0;
	for (size_t i = 0; i < poses.size(); ++i) {
		const RenderedView rv = renderer.render(pattern, poses[i], 1 + i);
		ASSERT_TRUE(rv.cornersInside);
		const Detection d = detector.detect(rv.image);
		if (!d.found) {
			std::printf("view %zu: no board (%s)\n", i, detectionFailureName(d.failure));
			continue;
		}
		ASSERT_EQ(d.corners.size(), rv.corners.size());
		for (size_t k = 0; k < d.corners.size(); ++k) {
			const cv::Point2f diff = d.corners[k] - rv.corners[k];
			sumSq += diff.dot(diff);
			++n;
		}
		views.push_back({ "render" + std::to_string(i), d.corners });
		seen.push_back(rv.corners);
	}
	ASSERT_GE(views.size(), 16u) << "the detector found the board in too few rendered views";
	const double detRms = std::sqrt(sumSq / n);
	std::printf("detected %zu/20 boards, corner error RMS %.3f px\n", views.size(), detRms);
	EXPECT_LT(detRms, 0.3) << "detected corners are far from the truth (wrong order or poor refinement)";

	CalibrationError err;
	auto calib = Calibrator().calibrate(pattern, cam.imageSize, views, &err);
	ASSERT_TRUE(calib) << err.message;
	EXPECT_TRUE(calib->summary.usable) << calib->summary.brief();
	expectAccurate(compare(cam, calib->model, seen));
}

TEST(Renderer, RendersTheBoardWhereItsCornersProject)
{
	const CameraModel cam = trueCamera();
	const PatternSpec pattern = board96();
	const auto poses = generatePoses(cam, pattern, 9, 3);
	ASSERT_EQ(poses.size(), 9u);
	RenderOptions ro;
	ro.supersample = 2;
	const Renderer renderer(cam, ro);
	for (const auto &pose : poses) {
		const auto t0 = std::chrono::steady_clock::now();
		const RenderedView rv = renderer.render(pattern, pose);
		const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
		std::printf("render %.1f ms\n", ms);
		ASSERT_EQ(rv.image.type(), CV_8UC1);
		ASSERT_EQ(rv.image.size(), cam.imageSize);
		ASSERT_TRUE(rv.cornersInside);
		// Around every inner corner the four quadrants alternate dark / light:
		// sample along the board's own axes, half a square away from the corner.
		const auto &c = rv.corners;
		for (int q = 1; q + 1 < pattern.rows; ++q) {
			for (int p = 1; p + 1 < pattern.cols; ++p) {
				const cv::Point2f o = c[q * pattern.cols + p];
				const cv::Point2f dx = (c[q * pattern.cols + p + 1] - c[q * pattern.cols + p - 1]) * 0.25f;
				const cv::Point2f dy = (c[(q + 1) * pattern.cols + p] - c[(q - 1) * pattern.cols + p]) * 0.25f;
				auto at = [&](cv::Point2f x) { return int(rv.image.at<uint8_t>(cvRound(x.y), cvRound(x.x))); };
				const int a = at(o + dx + dy), b = at(o - dx - dy), d1 = at(o + dx - dy), d2 = at(o - dx + dy);
				// Square (p, q) in corner coordinates has colour parity p + q.
				EXPECT_LT(std::abs(a - b), 40);
				EXPECT_LT(std::abs(d1 - d2), 40);
				EXPECT_GT(std::abs(a - d1), 150);
			}
		}
	}
	// Outside the board: background grey.
	const RenderedView rv = renderer.render(pattern, poses[0]);
	int bg = 0;
	for (int v = 0; v < rv.image.rows; v += 16)
		for (int u = 0; u < rv.image.cols; u += 16)
			bg += rv.image.at<uint8_t>(v, u) == ro.background;
	EXPECT_GT(bg, 100);
}

TEST(Renderer, MotionBlurSmearsEdges)
{
	const CameraModel cam = trueCamera();
	const PatternSpec pattern = board96();
	const auto poses = generatePoses(cam, pattern, 1, 5);
	ASSERT_EQ(poses.size(), 1u);
	RenderOptions ro;
	ro.supersample = 2;
	const Renderer renderer(cam, ro);
	BoardPose end = poses[0];
	end.tvec[0] += 0.01; // ~15 px at this distance
	const RenderedView sharp = renderer.render(pattern, poses[0]);
	const RenderedView blurred = renderer.render(pattern, poses[0], 0, &end);
	auto gradientEnergy = [](const cv::Mat &img) {
		cv::Mat gx;
		cv::Sobel(img, gx, CV_32F, 1, 0);
		return cv::norm(gx, cv::NORM_L2SQR);
	};
	EXPECT_LT(gradientEnergy(blurred.image), 0.7 * gradientEnergy(sharp.image));
	// The true corners of a moving board are those of the mid-exposure pose.
	EXPECT_NEAR(cv::norm(blurred.pose.tvec - (poses[0].tvec + end.tvec) * 0.5), 0.0, 1e-12);
}
