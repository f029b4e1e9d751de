#include <chrono>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <random>

#include <gtest/gtest.h>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "calibrator.h"
#include "coverage.h"
#include "detector.h"
#include "homography.h"
#include "renderer.h"
#include "test_support.h"
#include "zhang.h"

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

// maxAlignedPx: partial views reach the image corners, where the lens bends
// most, and hold the model there less tightly than whole boards.
void expectAccurate(const Errors &e, double maxAlignedPx = 0.1, double maxRayPx = 0.6)
{
	EXPECT_LT(e.fxRel, 1e-3);
	EXPECT_LT(e.fyRel, 1e-3);
	EXPECT_LT(e.cx, 0.5);
	EXPECT_LT(e.cy, 0.5);
	// As compared directly the principal point error shows through (< 0.5 px above).
	EXPECT_LT(e.maxRayPx, maxRayPx);
	EXPECT_LT(e.maxAlignedPx, maxAlignedPx);
	std::printf("fx %.2e  fy %.2e (relative)  cx %.3f px  cy %.3f px  ray error median %.3f max %.3f px; "
		    "after rotation fit median %.3f max %.3f px\n",
		    e.fxRel, e.fyRel, e.cx, e.cy, e.medianRayPx, e.maxRayPx, e.medianAlignedPx, e.maxAlignedPx);
}

// The rendered sessions' images: 4x4 samples a pixel, a little blur and noise.
RenderOptions sensorOptions()
{
	RenderOptions ro;
	ro.supersample = 4;
	ro.blurSigma = 0.6;
	ro.noiseSigma = 2.0;
	return ro;
}

// A ChArUco board of 11x8 corners, 0.44 x 0.32 m of squares.
PatternSpec charucoBoard()
{
	std::string why;
	auto p = PatternSpec::parse("charuco:12x9:0.04:0.03:DICT_5X5_100", &why);
	EXPECT_TRUE(p) << why;
	return p.value_or(PatternSpec{});
}

// The board's centre at camera point (x, y, z) (metres), tilted about the
// camera's x then y axes and rolled, degrees.
RtCamBoard boardCentredAt(const PatternSpec &p, double x, double y, double z, double rxDeg, double ryDeg, double rzDeg)
{
	const double d = CV_PI / 180.0;
	cv::Matx33d Rx, Ry, Rz;
	cv::Rodrigues(cv::Vec3d(rxDeg * d, 0, 0), Rx);
	cv::Rodrigues(cv::Vec3d(0, ryDeg * d, 0), Ry);
	cv::Rodrigues(cv::Vec3d(0, 0, rzDeg * d), Rz);
	const cv::Matx33d R = Rz * Ry * Rx;
	const cv::Vec3d centre(0.5 * (p.cols - 1) * p.squareSize, 0.5 * (p.rows - 1) * p.squareSize, 0.0);
	RtCamBoard pose;
	cv::Rodrigues(R, pose.rvec);
	pose.tvec = cv::Vec3d(x, y, z) - R * centre;
	return pose;
}

// Boards over the whole image, most of them across its edges and corners
// (a third to two thirds of the board out of view), tilted different ways.
std::vector<RtCamBoard> partialPoses(const PatternSpec &p)
{
	const double xs[] = { -0.36, 0.0, 0.36 }, ys[] = { -0.21, 0.0, 0.21 };
	std::vector<RtCamBoard> poses;
	int i = 0;
	for (double y : ys)
		for (double x : xs) {
			const double tilt = 30.0 * ((i % 3) - 1), turn = 25.0 * (((i / 3) % 3) - 1);
			poses.push_back(boardCentredAt(p, x, y, 0.55, tilt + 5.0, turn - 5.0, 8.0 * (i % 2)));
			poses.push_back(boardCentredAt(p, 0.8 * x, 0.8 * y, 0.7, -tilt + 10.0, -turn + 15.0, -6.0));
			poses.push_back(boardCentredAt(p, 0.6 * x, 0.6 * y, 0.42, turn - 20.0, tilt + 25.0, 12.0));
			++i;
		}
	return poses;
}

// The corners of `pose` inside the image (by 4 px), with their ids, and noise
// (none at noisePx 0). A corner far outside the image can fold back into it
// through the distortion polynomial; only those whose pixel undistorts to
// their own ray are seen (what a camera images).
ViewObservation partialView(const CameraModel &cam, const PatternSpec &p, const RtCamBoard &pose, double noisePx,
			    std::mt19937 *rng)
{
	std::normal_distribution<double> n(0.0, 1.0);
	ViewObservation v;
	const std::vector<cv::Point2f> all = projectBoard(cam, p, pose);
	const std::vector<cv::Point3d> board = p.boardPoints();
	cv::Matx33d R;
	cv::Rodrigues(pose.rvec, R);
	for (size_t k = 0; k < all.size(); ++k) {
		const cv::Point2f c = all[k];
		const cv::Vec3d X = R * cv::Vec3d(board[k].x, board[k].y, 0.0) + pose.tvec;
		cv::Point2d xy;
		const bool imaged = cam.undistort(c, &xy) && std::hypot(xy.x - X[0] / X[2], xy.y - X[1] / X[2]) < 1e-4;
		if (imaged && c.x >= 4 && c.y >= 4 && c.x <= cam.imageSize.width - 5 && c.y <= cam.imageSize.height - 5) {
			const double dx = noisePx > 0.0 ? noisePx * n(*rng) : 0.0, dy = noisePx > 0.0 ? noisePx * n(*rng) : 0.0;
			v.imagePoints.emplace_back(static_cast<float>(c.x + dx), static_cast<float>(c.y + dy));
			v.ids.push_back(static_cast<int>(k));
		}
	}
	return v;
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

	const Renderer renderer(cam, sensorOptions());
	const Detector detector(pattern, stillOptions());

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
	RtCamBoard end = poses[0];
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

// Homographies from each partial view's own corners (board points by id) give
// Zhang's K of the pinhole camera; the whole board's points would not.
TEST(CharucoPartialViews, ZhangFromPartialViewsMatchesTheTruth)
{
	const PatternSpec p = charucoBoard();
	const CameraModel pinhole = CameraModel::fromOpenCv(trueCamera().cameraMatrix(), { 0, 0, 0, 0, 0 }, { 1280, 720 });
	std::mt19937 rng(3);
	std::vector<cv::Matx33d> Hs, wrong;
	int partial = 0;
	for (const RtCamBoard &pose : partialPoses(p)) {
		const ViewObservation v = partialView(pinhole, p, pose, 0.0, &rng);
		if (v.ids.size() < 6 || p.cornersCollinear(v.ids))
			continue;
		partial += static_cast<int>(v.ids.size()) < p.cornerCount() ? 1 : 0;
		std::vector<cv::Point2d> board, whole, img;
		for (const cv::Point3d &b : p.boardPoints(v.ids))
			board.emplace_back(b.x, b.y);
		for (size_t k = 0; k < v.ids.size(); ++k)
			whole.emplace_back(p.boardPoints()[k].x, p.boardPoints()[k].y);
		for (const cv::Point2f &c : v.imagePoints)
			img.emplace_back(c.x, c.y);
		const auto H = estimateHomography(board, img);
		ASSERT_TRUE(H);
		Hs.push_back(*H);
		if (const auto W = estimateHomography(whole, img))
			wrong.push_back(*W);
	}
	ASSERT_GE(partial, 10);
	std::string why;
	const auto K = zhangIntrinsics(Hs, true, &why);
	ASSERT_TRUE(K) << why;
	const cv::Matx33d T = pinhole.cameraMatrix();
	printf("Zhang from %zu views (%d partial): fx %.3f fy %.3f cx %.3f cy %.3f\n", Hs.size(), partial, (*K)(0, 0),
	       (*K)(1, 1), (*K)(0, 2), (*K)(1, 2));
	EXPECT_NEAR((*K)(0, 0), T(0, 0), 1e-3 * T(0, 0));
	EXPECT_NEAR((*K)(1, 1), T(1, 1), 1e-3 * T(1, 1));
	EXPECT_NEAR((*K)(0, 2), T(0, 2), 0.5);
	EXPECT_NEAR((*K)(1, 2), T(1, 2), 0.5);
	// Board points taken in board order instead of by id: no such camera.
	const auto bad = zhangIntrinsics(wrong, true, &why);
	EXPECT_TRUE(!bad || std::abs((*bad)(0, 0) - T(0, 0)) > 0.01 * T(0, 0));
}

// Partial views' true corners with noise: the solver recovers the camera.
TEST(CharucoPartialViews, CalibratorRecoversTheTruthFromPartialCorners)
{
	const PatternSpec p = charucoBoard();
	const CameraModel cam = trueCamera();
	std::mt19937 rng(5);
	std::vector<ViewObservation> views;
	std::vector<std::vector<cv::Point2f>> seen;
	for (const RtCamBoard &pose : partialPoses(p)) {
		// 0.03 px per axis, as TrueCornersWithNoise above.
		ViewObservation v = partialView(cam, p, pose, 0.03, &rng);
		if (v.ids.size() < 12 || p.cornersCollinear(v.ids))
			continue;
		v.name = "view" + std::to_string(views.size());
		seen.push_back(partialView(cam, p, pose, 0.0, &rng).imagePoints);
		views.push_back(std::move(v));
	}
	ASSERT_GE(views.size(), 12u);
	CalibrationError err;
	const auto calib = Calibrator().calibrate(p, cam.imageSize, views, &err);
	ASSERT_TRUE(calib) << err.message;
	EXPECT_TRUE(calib->summary.usable) << calib->summary.brief();
	printf("%zu partial views: rms %.4f px; stddev fx %.3f cx %.3f cy %.3f k1 %.2e k3 %.2e\n", views.size(), calib->rms,
	       calib->stddev[CameraModel::Fx], calib->stddev[CameraModel::Cx], calib->stddev[CameraModel::Cy],
	       calib->stddev[CameraModel::K1], calib->stddev[CameraModel::K3]);
	EXPECT_LT(calib->rms, 0.06);
	EXPECT_EQ(calib->outliersDropped, 0);
	expectAccurate(compare(cam, calib->model, seen));

	// Bad ids are a clear error, not a crash.
	auto bad = views;
	std::swap(bad[2].ids[0], bad[2].ids[1]);
	EXPECT_FALSE(Calibrator().calibrate(p, cam.imageSize, bad, &err));
	EXPECT_EQ(err.code, CalibrationError::Code::BadInput);
	EXPECT_NE(err.message.find("ascending"), std::string::npos) << err.message;
	bad = views;
	bad[1].ids.back() = p.cornerCount();
	EXPECT_FALSE(Calibrator().calibrate(p, cam.imageSize, bad, &err));
	EXPECT_NE(err.message.find("not on the board"), std::string::npos) << err.message;
}

// Rendered boards across the image's edges and corners, found by calibd's
// ChArUco detector: every corner within 0.1 px of the truth, no less accurate
// than the chessboard detector's corners on a chessboard of the same squares
// rendered at the same poses, and the calibration from the partial views is
// the true camera.
TEST(CharucoPartialViews, RenderedPartialBoardsThroughTheDetector)
{
	const PatternSpec p = charucoBoard();
	std::string why;
	const PatternSpec chess = *PatternSpec::parse("chessboard:11x8:0.04", &why);
	ASSERT_EQ(chess.cornerCount(), p.cornerCount());
	const CameraModel cam = trueCamera();
	RenderOptions ro;
	ro.supersample = 4;
	ro.blurSigma = 0.5;
	ro.noiseSigma = 0.5;
	const Renderer renderer(cam, ro);
	const BoardImage texture = drawBoard(p, 160);
	DetectorOptions dopt;
	dopt.timeBudgetMs = 5000.0;
	const Detector detector(p, dopt), chessDetector(chess, dopt);

	std::vector<ViewObservation> views;
	std::vector<std::vector<cv::Point2f>> seen;
	int partial = 0, n = 0, off = 0;
	std::vector<double> errors;
	double sq = 0.0, sqChess = 0.0, sqSame = 0.0;
	int nChess = 0, nSame = 0;
	const std::vector<RtCamBoard> poses = partialPoses(p);
	for (size_t i = 0; i < poses.size(); ++i) {
		const RenderedView rv = renderer.renderTexture(texture, p, poses[i], 11 + i);
		const Detection d = detector.detect(rv.image);
		const RenderedView rc = renderer.render(chess, poses[i], 11 + i);
		const Detection dc = chessDetector.detect(rc.image);
		if (dc.found)
			for (size_t k = 0; k < dc.corners.size(); ++k, ++nChess)
				sqChess += std::pow(cv::norm(dc.corners[k] - rc.corners[k]), 2);
		if (!d.found)
			continue;
		ASSERT_EQ(d.ids.size(), d.corners.size());
		for (size_t k = 0; k < d.ids.size(); ++k) {
			errors.push_back(cv::norm(d.corners[k] - rv.corners[d.ids[k]]));
			EXPECT_LT(errors.back(), 0.1) << "view " << i << " corner " << d.ids[k] << " at " << d.corners[k];
			off += errors.back() > 0.1 ? 1 : 0;
			sq += errors.back() * errors.back();
			if (dc.found) {
				sqSame += errors.back() * errors.back();
				++nSame;
			}
			++n;
		}
		partial += static_cast<int>(d.ids.size()) < p.cornerCount() ? 1 : 0;
		views.push_back({ "render" + std::to_string(i), d.corners, d.ids });
		seen.push_back(d.corners);
	}
	ASSERT_GT(n, 0);
	ASSERT_GT(nChess, 0);
	ASSERT_GT(nSame, 0);
	std::sort(errors.begin(), errors.end());
	const double rms = std::sqrt(sq / n), rmsSame = std::sqrt(sqSame / nSame), rmsChess = std::sqrt(sqChess / nChess);
	printf("%zu of %zu rendered boards found (%d partial), %d corners: error median %.3f px, rms %.4f px, %d beyond "
	       "0.1 px, worst %.3f px\n",
	       views.size(), poses.size(), partial, n, errors[errors.size() / 2], rms, off, errors.back());
	printf("where the chessboard is found too: ChArUco rms %.4f px over %d corners, chessboard rms %.4f px over %d\n",
	       rmsSame, nSame, rmsChess, nChess);
	ASSERT_GE(views.size(), 20u);
	EXPECT_GE(partial, 15);
	EXPECT_EQ(off, 0);
	EXPECT_LE(rmsSame, rmsChess);

	CalibrationError err;
	const auto calib = Calibrator().calibrate(p, cam.imageSize, views, &err);
	ASSERT_TRUE(calib) << err.message;
	EXPECT_TRUE(calib->summary.usable) << calib->summary.brief();
	printf("calibration: rms %.4f px, %d corners dropped as outliers\n", calib->rms, calib->outliersDropped);
	EXPECT_LE(calib->outliersDropped, off);
	expectAccurate(compare(cam, calib->model, seen), 0.2);
}

// Kalibr's 6x6 AprilGrid rendered in ten poses, found by the detector and
// calibrated from the closed form: the camera is the true one, each view's pose
// is the rendered one, and the gate's tilt of each pose is the generator's
// (within its 15-50° plus roll), not that of a board seen from behind.
TEST(AprilgridSession, RenderedGridCalibratesToTheTruth)
{
	std::string why;
	const PatternSpec p = *PatternSpec::parse("aprilgrid:6x6:0.04:0.3", &why);
	const CameraModel cam = trueCamera();
	const auto poses = generatePoses(cam, p, 10, 23);
	ASSERT_EQ(poses.size(), 10u);
	const Renderer renderer(cam, sensorOptions());
	const Detector detector(p, stillOptions());

	std::vector<ViewObservation> views;
	std::vector<std::vector<cv::Point2f>> seen;
	std::vector<RtCamBoard> truePoses;
	for (size_t i = 0; i < poses.size(); ++i) {
		const RenderedView rv = renderer.render(p, poses[i], 31 + i);
		const Detection d = detector.detect(rv.image);
		if (!d.found)
			continue;
		views.push_back({ "grid" + std::to_string(i), d.corners, d.ids });
		seen.push_back(rv.corners);
		truePoses.push_back(rv.pose);
	}
	ASSERT_GE(views.size(), 9u) << "the detector found the grid in too few rendered views";

	CalibrationError err;
	const auto calib = Calibrator().calibrate(p, cam.imageSize, views, &err);
	ASSERT_TRUE(calib) << err.message;
	EXPECT_TRUE(calib->summary.usable) << calib->summary.brief();
	std::printf("%zu AprilGrid views: rms %.4f px, %d outliers\n", views.size(), calib->rms, calib->outliersDropped);
	EXPECT_LT(calib->rms, 0.1);
	expectAccurate(compare(cam, calib->model, seen));

	ASSERT_EQ(calib->poses.size(), views.size());
	for (size_t i = 0; i < views.size(); ++i) {
		cv::Matx33d Re, Rt;
		cv::Rodrigues(calib->poses[i].rvec, Re);
		cv::Rodrigues(truePoses[i].rvec, Rt);
		cv::Vec3d dr;
		cv::Rodrigues(Re * Rt.t(), dr);
		EXPECT_LT(cv::norm(dr) * 180.0 / CV_PI, 0.1) << views[i].name;
		EXPECT_LT(cv::norm(calib->poses[i].tvec - truePoses[i].tvec), 1e-3) << views[i].name;
		const Tilt t = boardTilt(calib->poses[i]);
		EXPECT_LT(std::hypot(t.aboutX, t.aboutY), 80.0) << views[i].name << ": tilt " << t.aboutX << ", " << t.aboutY;
	}
}
