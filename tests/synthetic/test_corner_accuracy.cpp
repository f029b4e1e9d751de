// Corner accuracy against the renderer's truth, beside plain OpenCV
// (findChessboardCorners + cornerSubPix 11x11, EPS|COUNT 30 0.001), and boards
// at the image border under strong distortion.

#include <algorithm>
#include <cmath>
#include <cstdio>

#include <gtest/gtest.h>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

#include "calibrator.h"
#include "cross_validation.h"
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

CameraModel camera640(double k1, double k2, double k3)
{
	return CameraModel::fromOpenCv(cv::Matx33d(520.0, 0.0, 321.4, 0.0, 519.0, 238.7, 0.0, 0.0, 1.0),
				       { k1, k2, 0.0006, -0.0004, k3 }, { 640, 480 });
}

// OpenCV's corners in the truth's order (nearest of the four grid orderings).
std::vector<cv::Point2f> inOrderOf(const std::vector<cv::Point2f> &c, const std::vector<cv::Point2f> &truth, int cols,
				   int rows)
{
	std::vector<cv::Point2f> best;
	double bestSum = HUGE_VAL;
	for (int flip = 0; flip < 4; ++flip) {
		std::vector<cv::Point2f> o(c.size());
		for (int q = 0; q < rows; ++q)
			for (int p = 0; p < cols; ++p)
				o[q * cols + p] = c[((flip & 2) ? rows - 1 - q : q) * cols + ((flip & 1) ? cols - 1 - p : p)];
		double sum = 0.0;
		for (size_t k = 0; k < o.size(); ++k)
			sum += cv::norm(o[k] - truth[k]);
		if (sum < bestSum) {
			bestSum = sum;
			best = o;
		}
	}
	return best;
}

struct Accuracy {
	double sumSq = 0.0;
	int n = 0, views = 0;
	void add(const std::vector<cv::Point2f> &c, const std::vector<cv::Point2f> &truth)
	{
		++views;
		for (size_t k = 0; k < c.size(); ++k) {
			const cv::Point2f d = c[k] - truth[k];
			sumSq += d.dot(d);
			++n;
		}
	}
	double rms() const { return n ? std::sqrt(sumSq / n) : HUGE_VAL; }
};

struct Comparison {
	Accuracy plain, subPixOnly, ours;
};

// The same views through plain OpenCV, our refinement without the saddle fit and ours.
Comparison compare(const RenderOptions &ro, int count)
{
	const CameraModel cam = camera640(-0.28, 0.09, 0.0);
	const PatternSpec pattern = board96();
	const Renderer renderer(cam, ro);
	DetectorOptions withFit, without;
	withFit.timeBudgetMs = without.timeBudgetMs = 5000.0;
	withFit.exhaustive = without.exhaustive = true;
	without.saddleFit = false;
	const Detector ours(pattern, withFit), subPixOnly(pattern, without);
	Comparison c;
	const auto poses = generatePoses(cam, pattern, count, 7);
	for (size_t i = 0; i < poses.size(); ++i) {
		const RenderedView rv = renderer.render(pattern, poses[i], 1 + i);
		std::vector<cv::Point2f> plain;
		if (cv::findChessboardCorners(rv.image, pattern.size(), plain)) {
			cv::cornerSubPix(rv.image, plain, cv::Size(11, 11), cv::Size(-1, -1),
					 cv::TermCriteria(cv::TermCriteria::EPS | cv::TermCriteria::COUNT, 30, 0.001));
			c.plain.add(inOrderOf(plain, rv.corners, 9, 6), rv.corners);
		}
		const Detection a = ours.detect(rv.image), b = subPixOnly.detect(rv.image);
		if (a.found)
			c.ours.add(a.corners, rv.corners);
		if (b.found)
			c.subPixOnly.add(b.corners, rv.corners);
	}
	return c;
}

void print(const char *what, const Comparison &c)
{
	std::printf("%s: corner error RMS vs truth: plain OpenCV %.4f px (%d views), calibd without the saddle fit "
		    "%.4f px (%d), calibd %.4f px (%d)\n",
		    what, c.plain.rms(), c.plain.views, c.subPixOnly.rms(), c.subPixOnly.views, c.ours.rms(), c.ours.views);
}

} // namespace

TEST(CornerAccuracy, NoiseFreeRendersBeatPlainCornerSubPix)
{
	RenderOptions ro;
	ro.supersample = 8;
	const Comparison c = compare(ro, 12);
	print("640x480, noise-free", c);
	ASSERT_GE(c.ours.views, c.plain.views);
	EXPECT_LE(c.ours.rms(), c.plain.rms());
	EXPECT_LE(c.ours.rms(), 0.025);
}

TEST(CornerAccuracy, BlurredNoisyRendersNoWorseThanPlainCornerSubPix)
{
	RenderOptions ro;
	ro.supersample = 4;
	ro.blurSigma = 0.6;
	ro.noiseSigma = 2.0;
	const Comparison c = compare(ro, 12);
	print("640x480, blur 0.6 px, noise 2 grey levels", c);
	ASSERT_GE(c.ours.views, c.plain.views);
	EXPECT_LE(c.ours.rms(), c.plain.rms());
}

namespace {

// Mean radial error (px, + outwards) of the detected corners farther than
// `fromRadius` from the principal point, and their RMS error.
struct RadialBias {
	double mean = 0.0, rms = 0.0;
	int n = 0;
};

RadialBias radialBias(const CameraModel &cam, const Renderer &renderer, const PatternSpec &pattern,
		      const std::vector<RtCamBoard> &poses, bool bentEdges, double fromRadius)
{
	DetectorOptions o;
	o.exhaustive = true;
	o.timeBudgetMs = 5000.0;
	o.bentEdges = bentEdges;
	const Detector detector(pattern, o);
	const cv::Point2d centre(cam.cx(), cam.cy());
	double sum = 0.0, sumSq = 0.0;
	RadialBias b;
	for (size_t i = 0; i < poses.size(); ++i) {
		const RenderedView rv = renderer.render(pattern, poses[i], 1 + i);
		const Detection d = detector.detect(rv.image);
		if (!d.found)
			continue;
		for (size_t k = 0; k < rv.corners.size(); ++k) {
			const cv::Point2d out = cv::Point2d(rv.corners[k]) - centre, err = cv::Point2d(d.corners[k] - rv.corners[k]);
			if (cv::norm(out) < fromRadius)
				continue;
			sum += err.dot(out / cv::norm(out));
			sumSq += err.dot(err);
			++b.n;
		}
	}
	if (b.n) {
		b.mean = sum / b.n;
		b.rms = std::sqrt(sumSq / b.n);
	}
	return b;
}

} // namespace

// A fisheye bends the board's edges within a corner's window; a saddle with
// straight edges puts the corner on their concave side, towards the centre.
TEST(CornerAccuracy, FisheyeCornersHaveNoRadialBias)
{
	const CameraModel cam = CameraModel::fromOpenCv(LensKind::Fisheye,
							cv::Matx33d(260.0, 0.0, 319.5, 0.0, 260.5, 239.5, 0.0, 0.0, 1.0),
							{ 0.02, -0.004, 0.0006, -0.00005 }, { 640, 480 });
	const PatternSpec pattern = board96();
	RenderOptions ro;
	ro.supersample = 8;
	ro.blurSigma = 0.5;
	ro.noiseSigma = 2.0;
	const Renderer renderer(cam.lens(), ro);
	const auto poses = generatePoses(cam.lens(), pattern, 30, 5);
	const RadialBias bent = radialBias(cam, renderer, pattern, poses, true, 180.0);
	const RadialBias straight = radialBias(cam, renderer, pattern, poses, false, 180.0);
	std::printf("fisheye fx 260, corners beyond 180 px: radial bias %+.4f px, RMS %.4f (%d corners); straight edges "
		    "%+.4f px, RMS %.4f\n",
		    bent.mean, bent.rms, bent.n, straight.mean, straight.rms);
	ASSERT_GE(bent.n, 300);
	EXPECT_LT(straight.mean, -0.010) << "the renders no longer bend the edges enough to test this";
	EXPECT_LT(std::abs(bent.mean), 0.004);
	EXPECT_LT(bent.rms, 0.6 * straight.rms);
}

TEST(CornerAccuracy, BoardsTouchingEveryImageEdgeUnderStrongDistortionAreUsed)
{
	// k1 = -0.35: boards pushed against the four edges and the four image
	// corners, their outer squares cut by the border, the outer inner corners
	// 0.4 squares + 1 px from it.
	const CameraModel cam = camera640(-0.35, 0.15, -0.03);
	const PatternSpec pattern = board96();
	PoseSetOptions po;
	po.marginSquares = -0.6;
	po.borderPx = 1.0;
	po.minCoverage = 0.10;
	po.maxCoverage = 0.25;
	const auto poses = generatePoses(cam, pattern, 18, 11, po);
	RenderOptions ro;
	ro.supersample = 4;
	ro.blurSigma = 0.5;
	ro.noiseSigma = 1.0;
	const Renderer renderer(cam, ro);
	DetectorOptions o;
	o.timeBudgetMs = 10000.0;
	o.exhaustive = true;
	const Detector det(pattern, o);
	int visible = 0, used = 0, nearEdge = 0;
	Accuracy acc;
	for (size_t i = 0; i < poses.size(); ++i) {
		const RenderedView rv = renderer.render(pattern, poses[i], 1 + i);
		if (!rv.cornersInside)
			continue;
		++visible;
		double edge = HUGE_VAL;
		for (const auto &p : rv.corners)
			edge = std::min({ edge, static_cast<double>(p.x), static_cast<double>(p.y), 639.0 - p.x, 479.0 - p.y });
		nearEdge += edge < 20.0;
		const Detection d = det.detect(rv.image);
		EXPECT_TRUE(d.found) << "view " << i << ": " << detectionFailureName(d.failure) << ", nearest corner "
				     << edge << " px from the border";
		if (!d.found)
			continue;
		++used;
		acc.add(d.corners, rv.corners);
	}
	std::printf("strong distortion, boards at the border: %d of %d fully visible boards used (%d with a corner "
		    "within 20 px of the border), corner error RMS %.4f px\n",
		    used, visible, nearEdge, acc.rms());
	EXPECT_GE(visible, 12);
	EXPECT_GE(nearEdge, 6);
	EXPECT_EQ(used, visible);
	EXPECT_LT(acc.rms(), 0.1);
}

namespace {

// Views calibd uses from renders of `poses`, with the detector's border margin
// at `marginSquares` (0 now; 0.5 squares was the earlier rule).
std::vector<ViewObservation> usedViews(const Renderer &renderer, const PatternSpec &pattern,
				       const std::vector<RtCamBoard> &poses, double marginSquares, const char *prefix)
{
	DetectorOptions o;
	o.timeBudgetMs = 10000.0;
	o.exhaustive = true;
	o.borderMarginSquares = marginSquares;
	const Detector det(pattern, o);
	std::vector<ViewObservation> views;
	for (size_t i = 0; i < poses.size(); ++i) {
		const RenderedView rv = renderer.render(pattern, poses[i], 100 + i);
		const Detection d = det.detect(rv.image);
		if (d.found)
			views.push_back({ prefix + std::to_string(i), d.corners });
	}
	return views;
}

} // namespace

TEST(CornerAccuracy, EdgeViewsLowerTheModelErrorAtTheImageCorners)
{
	// The same session (central boards and boards against the four edges at
	// k1 = -0.35) calibrated with the views each border rule lets through; the
	// model error against the truth (camera rotation taken out) is worst at the
	// image corners, where only the edge views reach.
	const CameraModel cam = camera640(-0.35, 0.15, -0.03);
	const PatternSpec pattern = board96();
	RenderOptions ro;
	ro.supersample = 4;
	ro.blurSigma = 0.5;
	ro.noiseSigma = 1.0;
	const Renderer renderer(cam, ro);
	PoseSetOptions edge;
	edge.marginSquares = -0.6;
	edge.borderPx = 1.0;
	edge.minCoverage = 0.10;
	edge.maxCoverage = 0.25;
	const auto central = generatePoses(cam, pattern, 8, 5);
	const auto atEdges = generatePoses(cam, pattern, 18, 11, edge);
	auto solve = [&](double margin, double *mean, double *worst, size_t *count) {
		auto views = usedViews(renderer, pattern, central, margin, "c");
		const auto e = usedViews(renderer, pattern, atEdges, margin, "e");
		views.insert(views.end(), e.begin(), e.end());
		*count = views.size();
		CalibrationError error;
		const auto c = Calibrator().calibrate(pattern, cam.imageSize, views, &error);
		ASSERT_TRUE(c) << error.message;
		cv::Point2d at;
		ASSERT_TRUE(modelDifference(cam, c->model, 16, 12, true, mean, worst, &at));
	};
	double meanNow = 0, worstNow = 0, meanBefore = 0, worstBefore = 0;
	size_t nNow = 0, nBefore = 0;
	solve(0.0, &meanNow, &worstNow, &nNow);
	solve(0.5, &meanBefore, &worstBefore, &nBefore);
	std::printf("model error vs truth (rotation aligned), mean / worst over a 16x12 grid: border margin 0: %zu "
		    "views, %.4f / %.4f px; margin 0.5 squares: %zu views, %.4f / %.4f px\n",
		    nNow, meanNow, worstNow, nBefore, meanBefore, worstBefore);
	EXPECT_GT(nNow, nBefore);
	EXPECT_LT(worstNow, worstBefore);
	EXPECT_LT(meanNow, meanBefore);
}
