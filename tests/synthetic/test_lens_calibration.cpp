// The solver on rendered rational and fisheye sets: the images are rendered
// through the true lens, the corners found by calibd's detector, the lens
// fitted with the matching model, and compared with the truth after the
// rotation the board poses absorb; beside OpenCV's own fit of the same
// model (cv::calibrateCamera with CALIB_RATIONAL_MODEL, cv::fisheye::calibrate)
// on the same detections.

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>

#include <gtest/gtest.h>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

#include "assessment.h"
#include "calibrator.h"
#include "detector.h"
#include "model_selection.h"
#include "renderer.h"

using namespace calibd;

namespace {

PatternSpec board(int cols, int rows, double square)
{
	PatternSpec p;
	p.cols = cols;
	p.rows = rows;
	p.squareSize = square;
	return p;
}

LensModel makeLens(LensKind kind, const cv::Matx33d &K, const std::vector<double> &d, cv::Size size)
{
	std::string error;
	const std::optional<LensModel> m = LensModel::create(kind, K, d, size, &error);
	EXPECT_TRUE(m) << error;
	return m ? *m : LensModel{};
}

// A wide rational lens (the renderer's test lens).
LensModel rationalLens()
{
	return makeLens(LensKind::OpenCv8, { 610, 0, 401, 0, 612, 298, 0, 0, 1 },
			{ 2.1, 0.55, 0.0006, -0.0003, 0.012, 2.45, 1.1, 0.09 }, { 800, 600 });
}

// 800x600, about 200 degrees across the diagonal.
LensModel fisheyeLens()
{
	return makeLens(LensKind::Fisheye, { 280.0, 0.0, 399.5, 0.0, 280.5, 299.5, 0.0, 0.0, 1.0 },
			{ 0.012, -0.002, 0.0002, -0.00001 }, { 800, 600 });
}

struct RenderedSet {
	std::vector<ViewObservation> views;
	std::vector<std::vector<cv::Point2f>> found;
	int rendered = 0;
};

// Renders `count` poses through the lens and keeps the views the detector
// finds, each corner with the covariance its detection measured (as the
// pipeline's views carry it: the solver weighs the corners by it,
// corner_weights.h). A detector per view: a search that overruns its budget
// (the rim's boards under load) costs its own view only.
RenderedSet renderSet(const LensModel &lens, const PatternSpec &pattern, int count, uint32_t seed,
		      const PoseSetOptions &poseOptions = {}, double detectionBudgetMs = 5000.0, int supersample = 4)
{
	RenderOptions ro;
	ro.supersample = supersample;
	ro.blurSigma = 0.6;
	ro.noiseSigma = 2.0;
	const Renderer renderer(lens, ro);
	DetectorOptions dopt;
	dopt.timeBudgetMs = detectionBudgetMs;
	dopt.exhaustive = true; // stills, as the pipeline searches them
	RenderedSet set;
	const std::vector<RtCamBoard> poses = generatePoses(lens, pattern, count, seed, poseOptions);
	for (size_t i = 0; i < poses.size(); ++i) {
		const RenderedView rv = renderer.render(pattern, poses[i], 1 + i);
		++set.rendered;
		const Detection d = Detector(pattern, dopt).detect(rv.image);
		if (!d.found) {
			std::printf("  view %zu: no board (%s)\n", i, detectionFailureName(d.failure));
			continue;
		}
		set.views.push_back({ "render" + std::to_string(i), d.corners, {}, d.cornerCovariance });
		set.found.push_back(d.corners);
	}
	return set;
}

struct ModelError {
	double fxRel = 1.0, fyRel = 1.0;
	double meanPx = 1e9, maxPx = 1e9; // after the best rotation, over the covered area
	int pixels = 0;
};

// The estimate against the truth: the pixels every 4 px of the area the boards
// covered (convex hulls of the found corners), unprojected by the truth,
// rotated by the rotation that best takes the true rays onto the estimate's
// (Kabsch), projected by the estimate.
ModelError compare(const LensModel &truth, const CameraModel &est, const std::vector<std::vector<cv::Point2f>> &seen)
{
	ModelError e;
	e.fxRel = std::abs(est.fx() - truth.fx()) / truth.fx();
	e.fyRel = std::abs(est.fy() - truth.fy()) / truth.fy();
	cv::Mat covered = cv::Mat::zeros(truth.imageSize, CV_8UC1);
	for (const auto &corners : seen) {
		std::vector<cv::Point> pts, hull;
		for (const auto &p : corners)
			pts.emplace_back(cvRound(p.x), cvRound(p.y));
		cv::convexHull(pts, hull);
		cv::fillConvexPoly(covered, hull, 255);
	}
	std::vector<cv::Point2d> pixels;
	std::vector<cv::Vec3d> rt, re;
	const double rValid = truth.validRadius();
	for (int v = 0; v < truth.imageSize.height; v += 4)
		for (int u = 0; u < truth.imageSize.width; u += 4) {
			cv::Vec3d a, b;
			if (covered.at<uint8_t>(v, u) && truth.unproject({ double(u), double(v) }, &a, rValid) &&
			    est.unprojectRay({ double(u), double(v) }, &b)) {
				pixels.emplace_back(u, v);
				rt.push_back(a);
				re.push_back(b);
			}
		}
	e.pixels = static_cast<int>(pixels.size());
	if (pixels.empty())
		return e;
	cv::Matx33d M = cv::Matx33d::zeros();
	for (size_t i = 0; i < pixels.size(); ++i)
		M += re[i] * rt[i].t();
	cv::Mat w, U, Vt;
	cv::SVD::compute(cv::Mat(M), w, U, Vt);
	cv::Mat D = cv::Mat::eye(3, 3, CV_64F);
	if (cv::determinant(U * Vt) < 0.0)
		D.at<double>(2, 2) = -1.0;
	const cv::Matx33d R(cv::Mat(U * D * Vt));
	double sum = 0.0;
	e.maxPx = 0.0;
	for (size_t i = 0; i < pixels.size(); ++i) {
		const cv::Vec3d r = R * rt[i];
		const double d = cv::norm(est.project({ r[0], r[1], r[2] }) - pixels[i]);
		sum += d;
		e.maxPx = std::max(e.maxPx, d);
	}
	e.meanPx = sum / pixels.size();
	return e;
}

void print(const char *who, const ModelError &e)
{
	std::printf("  %-34s fx %.2e fy %.2e (relative); model error after rotation mean %.4f max %.4f px over %d px\n",
		    who, e.fxRel, e.fyRel, e.meanPx, e.maxPx, e.pixels);
}

std::vector<std::vector<cv::Point3f>> objectPoints(const PatternSpec &pattern, size_t views)
{
	const std::vector<cv::Point3d> b = pattern.boardPoints();
	return std::vector<std::vector<cv::Point3f>>(views, std::vector<cv::Point3f>(b.begin(), b.end()));
}

CameraModel opencvRational(const RenderedSet &set, const PatternSpec &pattern, cv::Size size)
{
	cv::Mat K, D;
	std::vector<cv::Mat> r, t;
	cv::calibrateCamera(objectPoints(pattern, set.found.size()), set.found, size, K, D, r, t,
			    cv::CALIB_RATIONAL_MODEL);
	return CameraModel::fromOpenCv(LensKind::OpenCv8, cv::Matx33d(K), std::vector<double>(D.begin<double>(), D.end<double>()),
				       size);
}

CameraModel opencvFisheye(const RenderedSet &set, const PatternSpec &pattern, cv::Size size)
{
	std::vector<std::vector<cv::Point3d>> obj;
	std::vector<std::vector<cv::Point2d>> img;
	const std::vector<cv::Point3d> b = pattern.boardPoints();
	for (const auto &f : set.found) {
		obj.push_back(b);
		img.emplace_back(f.begin(), f.end());
	}
	cv::Matx33d K;
	cv::Vec4d D;
	std::vector<cv::Vec3d> r, t;
	const double rms = cv::fisheye::calibrate(obj, img, size, K, D, r, t,
			       cv::fisheye::CALIB_RECOMPUTE_EXTRINSIC | cv::fisheye::CALIB_FIX_SKEW,
			       cv::TermCriteria(cv::TermCriteria::COUNT + cv::TermCriteria::EPS, 200, 1e-12));
	std::printf("cv::fisheye::calibrate rms %.4f px\n", rms);
	return CameraModel::fromOpenCv(LensKind::Fisheye, K, { D[0], D[1], D[2], D[3] }, size);
}

void expectAcceptance(const LensModel &truth, const RenderedSet &set, const PatternSpec &pattern,
		      const CameraModel &theirs, const char *theirName)
{
	CalibratorOptions o;
	o.lens = truth.kind;
	CalibrationError err;
	const auto calib = Calibrator(o).calibrate(pattern, truth.imageSize, set.views, &err);
	ASSERT_TRUE(calib) << err.message;
	EXPECT_EQ(calib->model.kind, truth.kind);
	EXPECT_TRUE(calib->summary.usable) << calib->summary.brief();
	const ModelError ours = compare(truth, calib->model, set.found);
	const ModelError cv = compare(truth, theirs, set.found);
	std::printf("%s: %zu of %d rendered views found, rms %.4f px, %s\n", lensKindName(truth.kind),
		    set.views.size(), set.rendered, calib->rms, calib->summary.brief().c_str());
	print("calibd", ours);
	print(theirName, cv);
	EXPECT_GT(ours.pixels, 12000); // 40 % of the image
	EXPECT_LT(ours.fxRel, 1e-3);
	EXPECT_LT(ours.fyRel, 1e-3);
	EXPECT_LE(ours.meanPx, 0.05);
	// No worse than OpenCV on the same detections (to rounding of the figure).
	EXPECT_LE(ours.meanPx, cv.meanPx + 1e-3);
	// The rational model's cubic terms k3 k6 are held (their standard
	// deviation 0) when the fit keeps its fold out of the image.
	const bool cubicHeld = calib->model.kind == LensKind::OpenCv8 && calib->stddev[CameraModel::K3] == 0.0 &&
			       calib->stddev[CameraModel::K6] == 0.0;
	for (int i = 0; i < CameraModel::kIntrinsicCount; ++i) {
		if (i == CameraModel::Skew || (cubicHeld && (i == CameraModel::K3 || i == CameraModel::K6)))
			continue;
		EXPECT_EQ(calib->stddev[i] > 0.0, calib->model.usesParameter(i)) << "parameter " << i;
	}
}

} // namespace

// 16x16 samples a pixel: at 4x4 the area quantization of the edge pixels
// moves the corners by 0.015 px RMS, two to three times what their saddle
// fits measure and alike for every corner, whatever its covariance (0.0065
// px at 16x16).
TEST(LensCalibration, RationalRenderedSet)
{
	const LensModel truth = rationalLens();
	const PatternSpec pattern = board(9, 6, 0.03);
	const RenderedSet set = renderSet(truth, pattern, 24, 11, {}, 5000.0, 16);
	ASSERT_GE(set.views.size(), 16u);
	expectAcceptance(truth, set, pattern, opencvRational(set, pattern, truth.imageSize),
			 "cv::calibrateCamera(RATIONAL)");
}

TEST(LensCalibration, FisheyeRenderedSet)
{
	const LensModel truth = fisheyeLens();
	const PatternSpec pattern = board(7, 5, 0.03);
	const RenderedSet set = renderSet(truth, pattern, 30, 12, {}, 5000.0, 16);
	std::printf("%zu of %d rendered views found\n", set.views.size(), set.rendered);
	ASSERT_GE(set.views.size(), 14u);
	expectAcceptance(truth, set, pattern, opencvFisheye(set, pattern, truth.imageSize), "cv::fisheye::calibrate");
}

namespace {

void printSelection(const char *set, const ModelSelection &s)
{
	std::printf("%s: model auto chose %s: %s\n", set, lensKindName(s.chosen), s.reason.c_str());
	for (const ModelCandidate &c : s.candidates)
		std::printf("  %-8s %2d parameters  held-out RMS %s\n", lensKindName(c.kind), c.parameters,
			    c.ok ? std::to_string(c.heldOutRms).c_str() : c.error.c_str());
}

} // namespace

namespace {

// Beyond 180 degrees on 800x600, the image circle of the field inside the
// image's height: the double sphere with 220 degrees across 606 px (its valid
// region ends 122 degrees off the axis), eucm with 190 degrees across 587 px.
LensModel doubleSphereLens()
{
	return makeLens(LensKind::DoubleSphere, { 140.0, 0.0, 401.0, 0.0, 140.3, 298.5, 0.0, 0.0, 1.0 }, { -0.2, 0.6 },
			{ 800, 600 });
}

LensModel eucmLens()
{
	return makeLens(LensKind::Eucm, { 175.0, 0.0, 398.5, 0.0, 175.3, 300.5, 0.0, 0.0, 1.0 }, { 0.6, 1.1 },
			{ 800, 600 });
}

// The widest ray the found corners reach, degrees off the axis of the truth.
double widestCorner(const LensModel &truth, const RenderedSet &set)
{
	double widest = 0.0;
	for (const auto &corners : set.found)
		for (const cv::Point2f &c : corners) {
			cv::Vec3d ray;
			if (truth.unproject({ c.x, c.y }, &ray))
				widest = std::max(widest, std::acos(ray[2]) * 180.0 / CV_PI);
		}
	return widest;
}

ModelError fitAndCompare(const LensModel &truth, const RenderedSet &set, const PatternSpec &pattern, LensKind kind)
{
	CalibratorOptions o;
	o.lens = kind;
	CalibrationError err;
	const auto calib = Calibrator(o).calibrate(pattern, truth.imageSize, set.views, &err);
	EXPECT_TRUE(calib) << lensKindName(kind) << ": " << err.message;
	if (!calib)
		return {};
	EXPECT_TRUE(calib->summary.usable) << calib->summary.brief();
	const ModelError e = compare(truth, calib->model, set.found);
	std::printf("  %-8s rms %.4f px, %s\n", lensKindName(kind), calib->rms, calib->summary.brief().c_str());
	print(lensKindName(kind), e);
	return e;
}

} // namespace

// ds and eucm on rendered sets beyond 180 degrees: boards reaching behind the
// image plane, the lens fitted with its own model (and, beside it, with the
// fisheye model) and compared with the truth over the area the boards covered.
TEST(LensCalibration, UnifiedModelsBeyond180Degrees)
{
	const PatternSpec pattern = board(7, 5, 0.03);
	// Boards of a few per cent of the image: on these short focal lengths a
	// board of the usual size spans most of the field and bends beyond what a
	// detector (or a real session) takes.
	// Tilted less than usual: past 90 degrees the lens already foreshortens
	// a board's far squares to a few pixels.
	PoseSetOptions small;
	small.minCoverage = 0.04;
	small.maxCoverage = 0.10;
	small.minTiltDeg = 5.0;
	small.maxTiltDeg = 35.0;
	for (const LensModel &truth : { doubleSphereLens(), eucmLens() }) {
		SCOPED_TRACE(lensKindName(truth.kind));
		// The rim's boards take the detector seconds: a budget that a loaded
		// machine does not run out of. 16x16 samples a pixel: the squares
		// foreshortened past 90 degrees are a few pixels across, and at 4x4
		// the area quantization of their edge pixels moves the corners by as
		// much as the noise (0.015-0.018 px RMS at 50-90 degrees, 0.008-0.010
		// at 16x16).
		// The corners at 100-120 degrees are placed several times worse
		// than the rest, and their saddle fits tell (their errors against
		// the truth are 0.7-1.4 times the fits' standard deviations at
		// every angle): the solver weighs them by it.
		const RenderedSet set = renderSet(truth, pattern, 36, 12, small, 30000.0, 16);
		const double widest = widestCorner(truth, set);
		std::printf("%s: %zu of %d rendered views found, corners out to %.1f degrees off the axis\n",
			    lensKindName(truth.kind), set.views.size(), set.rendered, widest);
		ASSERT_GE(set.views.size(), 14u);
		EXPECT_GT(widest, 100.0);
		const ModelError own = fitAndCompare(truth, set, pattern, truth.kind);
		const ModelError fisheye = fitAndCompare(truth, set, pattern, LensKind::Fisheye);
		EXPECT_GT(own.pixels, 9000); // 30 % of the image
		EXPECT_LT(own.fxRel, 1e-3);
		EXPECT_LT(own.fyRel, 1e-3);
		// Both within 0.01 px of the truth. ds's boards reach 112 degrees:
		// its corners at 100-120 degrees (squares of a few pixels, their
		// edges bent more strongly than anywhere else) are 0.015-0.035 px
		// RMS from the truth, 0.006 within 90 degrees; weighed by their
		// covariances ds is 0.0086 px from the truth (0.0141 unweighted),
		// eucm 0.0019 (0.0024).
		EXPECT_LE(own.meanPx, 0.01);
		// The fisheye model fits these lenses as well; the error both have is
		// the corners' (boards foreshortened past 90 degrees).
		EXPECT_LE(own.meanPx, fisheye.meanPx + 2e-3);
		// model: auto on views past 90 degrees off the axis: OpenCV's
		// cv::fisheye undistorts to a pinhole, which has no point for those
		// rays (it projects a ray at 95 degrees to the other side of the
		// image), so that it loads the fisheye is worth nothing there, ds and
		// eucm are tried and the lowest held-out RMS wins: the lens' own model.
		const ModelSelection s = selectLensModel({}, pattern, truth.imageSize, set.views);
		printSelection(lensKindName(truth.kind), s);
		ASSERT_TRUE(s.ran) << s.reason;
		EXPECT_EQ(s.candidates.size(), 5u);
		for (const ModelCandidate &k : s.candidates)
			if (k.kind == truth.kind) {
				EXPECT_TRUE(k.ok) << k.error;
			}
		EXPECT_EQ(s.chosen, truth.kind);
		EXPECT_NE(s.reason.find("lowest held-out error wins"), std::string::npos) << s.reason;
	}
}

// model: auto on the rendered sets: each picks the model it was rendered with.
TEST(LensCalibration, AutoPicksTheRenderingModel)
{
	struct Case {
		LensModel lens;
		PatternSpec pattern;
		int count;
		uint32_t seed;
	};
	for (const Case &c : { Case{ rationalLens(), board(9, 6, 0.03), 24, 11 }, Case{ fisheyeLens(), board(7, 5, 0.03), 30, 12 } }) {
		const RenderedSet set = renderSet(c.lens, c.pattern, c.count, c.seed);
		const ModelSelection s = selectLensModel({}, c.pattern, c.lens.imageSize, set.views);
		printSelection(lensKindName(c.lens.kind), s);
		ASSERT_TRUE(s.ran) << s.reason;
		EXPECT_EQ(s.rule, "even_odd");
		EXPECT_EQ(s.chosen, c.lens.kind);
		// ds and eucm are tried on the wide lens only.
		EXPECT_EQ(s.candidates.size(), c.lens.kind == LensKind::Fisheye ? 5u : 3u);
	}
}

// Held-out poses kept from the last scoring start the next one's pose fits:
// the same RMS; a view no longer at its place is posed from scratch.
TEST(LensCalibration, HeldOutPosesFromTheLastScoringGiveTheSameRms)
{
	const LensModel lens = rationalLens();
	const PatternSpec pattern = board(9, 6, 0.03);
	const RenderedSet set = renderSet(lens, pattern, 16, 12);
	std::vector<ViewObservation> fitOn, scored;
	for (size_t i = 0; i < set.views.size(); ++i)
		(i % 2 ? scored : fitOn).push_back(set.views[i]);
	CalibratorOptions o;
	o.lens = LensKind::OpenCv8;
	CalibrationError err;
	const auto fit = Calibrator(o).calibrate(pattern, lens.imageSize, fitOn, &err);
	ASSERT_TRUE(fit) << err.message;
	const double cold = heldOutRms(fit->model, pattern, scored);
	HeldOutPoses poses;
	EXPECT_DOUBLE_EQ(heldOutRms(fit->model, pattern, scored, &poses), cold);
	ASSERT_EQ(poses.byPlace.size(), scored.size());
	for (const auto &e : poses.byPlace)
		EXPECT_TRUE(e.has_value());
	EXPECT_NEAR(heldOutRms(fit->model, pattern, scored, &poses), cold, 1e-6 * cold);
	std::reverse(scored.begin(), scored.end());
	EXPECT_NEAR(heldOutRms(fit->model, pattern, scored, &poses), cold, 1e-6 * cold);
	ASSERT_GT(cold, 0.0);
}

// The pipeline's selections start from the last selection's fits: the same
// choice and held-out errors as from cold starts, from warm starts.
TEST(LensCalibration, AutoFromTheLastSelectionsFitsChoosesAsFromColdStarts)
{
	const LensModel lens = rationalLens();
	const PatternSpec pattern = board(9, 6, 0.03);
	const RenderedSet set = renderSet(lens, pattern, 24, 11);
	ASSERT_GE(set.views.size(), 20u);
	const std::vector<ViewObservation> earlier(set.views.begin(), set.views.end() - 6);
	ModelSelectionMemory memory;
	ModelSelectionOptions everyTime;
	everyTime.carryOver = false;
	(void)selectLensModel({}, pattern, lens.imageSize, earlier, nullptr, everyTime, &memory);
	ASSERT_EQ(memory.fits.size(), 3u);
	const ModelSelection warm = selectLensModel({}, pattern, lens.imageSize, set.views, nullptr, everyTime, &memory);
	const ModelSelection cold = selectLensModel({}, pattern, lens.imageSize, set.views);
	ASSERT_TRUE(warm.ran) << warm.reason;
	ASSERT_TRUE(cold.ran) << cold.reason;
	EXPECT_EQ(warm.chosen, cold.chosen);
	ASSERT_EQ(warm.candidates.size(), cold.candidates.size());
	// The scores agree far within what the choice tells apart (its tolerance,
	// a few per cent of the RMS): to a tenth of it.
	const double tolerance = cold.toleranceFraction;
	ASSERT_GT(tolerance, 0.0);
	for (size_t i = 0; i < cold.candidates.size(); ++i) {
		SCOPED_TRACE(lensKindName(cold.candidates[i].kind));
		ASSERT_TRUE(warm.candidates[i].ok) << warm.candidates[i].error;
		EXPECT_NEAR(warm.candidates[i].heldOutRms, cold.candidates[i].heldOutRms,
			    0.1 * tolerance * cold.candidates[i].heldOutRms);
	}
	for (const auto &[kind, fits] : memory.fits)
		for (const auto &fit : fits) {
			ASSERT_TRUE(fit.has_value()) << lensKindName(kind);
			EXPECT_TRUE(fit->summary.warmStarted) << lensKindName(kind);
			EXPECT_EQ(fit->viewNames.size() + fit->droppedViews.size(), set.views.size() / 2) << lensKindName(kind);
		}
}

// A candidate that stood no chance at the last selection (here: the fisheye
// and the rational model on a 5-coefficient lens, or whichever the
// selection's figures say) keeps its score at the next and is fitted again
// at the one after; the choice is the cold selection's each time.
TEST(LensCalibration, AutoCarriesAHopelessCandidateOverEveryOtherSelection)
{
	const CameraModel cam = CameraModel::fromOpenCv(cv::Matx33d(900.0, 0.0, 642.3, 0.0, 903.5, 358.7, 0.0, 0.0, 1.0),
							{ -0.25, 0.08, 0.0012, -0.0007, -0.01 }, { 1280, 720 });
	const PatternSpec pattern = board(9, 6, 0.03);
	const RenderedSet set = renderSet(cam.lens(), pattern, 36, 5);
	ASSERT_GE(set.views.size(), 30u);
	const size_t sizes[] = { set.views.size() - 12, set.views.size() - 6, set.views.size() };
	ModelSelectionMemory memory;
	std::vector<ModelSelection> runs;
	for (size_t n : sizes) {
		const std::vector<ViewObservation> views(set.views.begin(), set.views.begin() + n);
		runs.push_back(selectLensModel({}, pattern, cam.imageSize, views, nullptr, {}, &memory));
		const ModelSelection cold = selectLensModel({}, pattern, cam.imageSize, views);
		ASSERT_TRUE(runs.back().ran && cold.ran) << runs.back().reason << cold.reason;
		EXPECT_EQ(runs.back().chosen, cold.chosen) << n << " views";
		for (const ModelCandidate &c : runs.back().candidates)
			printf("%zu views: %-8s held-out %.4f px, scored on %d views %s\n", n, lensKindName(c.kind), c.heldOutRms,
			       c.views, c.error.c_str());
	}
	int carried = 0;
	for (size_t i = 0; i < runs[1].candidates.size(); ++i) {
		const ModelCandidate &c = runs[1].candidates[i];
		SCOPED_TRACE(lensKindName(c.kind));
		if (c.views == runs[1].views)
			continue;
		++carried;
		// The score it had, and the one after fits it again.
		EXPECT_EQ(c.views, runs[0].views);
		EXPECT_EQ(c.heldOutRms, runs[0].candidates[i].heldOutRms);
		EXPECT_NE(c.kind, runs[0].chosen);
		EXPECT_EQ(runs[2].candidates[i].views, runs[2].views);
	}
	EXPECT_GE(carried, 1);
}

namespace {

// 640x480, about 190 degrees across the diagonal.
LensModel smallFisheyeLens()
{
	return makeLens(LensKind::Fisheye, { 224.0, 0.0, 319.5, 0.0, 224.4, 239.5, 0.0, 0.0, 1.0 },
			{ 0.012, -0.002, 0.0002, -0.00001 }, { 640, 480 });
}

// 640x480, a mild barrel distortion that the 5-coefficient model describes.
LensModel mildLens()
{
	return makeLens(LensKind::OpenCv5, { 520.0, 0.0, 321.0, 0.0, 521.0, 241.0, 0.0, 0.0, 1.0 },
			{ -0.12, 0.05, 0.0005, -0.0003, 0.0 }, { 640, 480 });
}

std::vector<ViewObservation> firstViews(const RenderedSet &set, size_t n)
{
	return { set.views.begin(), set.views.begin() + static_cast<std::ptrdiff_t>(std::min(n, set.views.size())) };
}

} // namespace

// model: auto on 4-7 views, too few to halve: leave-one-out picks the fisheye
// model for a fisheye lens and keeps the 5-coefficient model for a mild one,
// and says which rule chose.
TEST(LensCalibration, AutoOnSmallSessionsLeavesOneOut)
{
	const PatternSpec pattern = board(7, 5, 0.03);
	struct Case {
		LensModel lens;
		LensKind expected;
		uint32_t seed;
	};
	for (const Case &c : { Case{ smallFisheyeLens(), LensKind::Fisheye, 21 }, Case{ mildLens(), LensKind::OpenCv5, 22 } }) {
		SCOPED_TRACE(lensKindName(c.lens.kind));
		const RenderedSet set = renderSet(c.lens, pattern, 8, c.seed);
		ASSERT_GE(set.views.size(), 7u);
		for (size_t n : { size_t(4), size_t(7) }) {
			SCOPED_TRACE(n);
			const auto t0 = std::chrono::steady_clock::now();
			const ModelSelection s = selectLensModel({}, pattern, c.lens.imageSize, firstViews(set, n));
			const auto t1 = std::chrono::steady_clock::now();
			CalibratorOptions one;
			one.lens = s.chosen;
			CalibrationError err;
			(void)Calibrator(one).calibrate(pattern, c.lens.imageSize, firstViews(set, n), &err);
			const auto t2 = std::chrono::steady_clock::now();
			using Ms = std::chrono::duration<double, std::milli>;
			std::printf("%zu views: the selection %.0f ms, one solve of the choice %.1f ms\n", n, Ms(t1 - t0).count(),
				    Ms(t2 - t1).count());
			printSelection(lensKindName(c.lens.kind), s);
			ASSERT_TRUE(s.ran) << s.reason;
			EXPECT_EQ(s.rule, "leave_one_out");
			EXPECT_EQ(s.chosen, c.expected);
			EXPECT_EQ(s.views, static_cast<int>(n));
			ASSERT_GE(s.candidates.size(), 3u);
			if (c.expected == LensKind::Fisheye) {
				EXPECT_EQ(s.candidates.size(), 5u); // ds and eucm too, scored and not chosen
			}
			for (const ModelCandidate &k : s.candidates) {
				if (k.kind == c.expected || k.kind == LensKind::DoubleSphere || k.kind == LensKind::Eucm) {
					EXPECT_TRUE(k.ok) << k.error;
				}
			}
		}
	}
}

// Fewer than 4 views: no rule chooses, and the selection says why.
TEST(LensCalibration, AutoOnThreeViewsSaysWhyNoRuleChose)
{
	const PatternSpec pattern = board(7, 5, 0.03);
	const RenderedSet set = renderSet(mildLens(), pattern, 3, 23);
	ASSERT_EQ(set.views.size(), 3u);
	const ModelSelection s = selectLensModel({}, pattern, mildLens().imageSize, set.views);
	EXPECT_FALSE(s.ran);
	EXPECT_TRUE(s.rule.empty());
	EXPECT_TRUE(s.candidates.empty());
	EXPECT_NE(s.reason.find("needs at least 4 views, has 3"), std::string::npos) << s.reason;
	EXPECT_EQ(modelSelectionMinViews({}), 4);
	EXPECT_EQ(evenOddMinViews({}), 8);
}

// A fisheye set solved with the 5-coefficient model ends above the stop
// rule's RMS; the warning names the model that fits, with its RMS.
TEST(LensCalibration, WarningNamesTheModelThatFits)
{
	const LensModel lens = smallFisheyeLens();
	const PatternSpec pattern = board(7, 5, 0.03);
	const RenderedSet set = renderSet(lens, pattern, 8, 21);
	const std::vector<ViewObservation> views = firstViews(set, 7);
	ASSERT_EQ(views.size(), 7u);
	CalibratorOptions o; // opencv5
	CalibrationError err;
	const auto calib = Calibrator(o).calibrate(pattern, lens.imageSize, views, &err);
	ASSERT_TRUE(calib) << err.message;
	// The in-sample RMS of the wrong model looks fine (under 1 px) on these
	// clean corners; a stop rule of 0.5 px flags it.
	const double maxRms = 0.5;
	std::printf("opencv5 on 7 fisheye views: rms %.3f px, %s\n", calib->rms, calib->summary.brief().c_str());
	const double rms = calib->summary.usable ? calib->rms : -1.0;
	ASSERT_TRUE(rms < 0.0 || rms > maxRms);
	const auto better = suggestLensModel(o, pattern, lens.imageSize, views, rms, maxRms);
	ASSERT_TRUE(better);
	EXPECT_EQ(better->kind, LensKind::Fisheye);
	EXPECT_LT(better->rms, maxRms);
	EXPECT_EQ(better->views, 7);

	std::vector<View> kept;
	for (size_t i = 0; i < views.size(); ++i) {
		View v;
		v.id = i + 1;
		v.frameName = views[i].name;
		v.imageSize = lens.imageSize;
		v.corners = views[i].imagePoints;
		kept.push_back(v);
	}
	StopOptions stop;
	stop.maxRmsPx = maxRms;
	const Assessment a = assessCalibration(pattern, *calib, kept, stop, &*better);
	ASSERT_FALSE(a.warnings.empty());
	std::printf("warning: %s\n", a.warnings.front().c_str());
	EXPECT_NE(a.warnings.front().find("the fisheye model fits these views at"), std::string::npos);
	EXPECT_NE(a.warnings.front().find("--model fisheye"), std::string::npos);
	EXPECT_FALSE(a.done);

	// A solve that is not usable says so, and names the model too.
	Calibration unusable = *calib;
	unusable.summary.usable = false;
	unusable.summary.termination = "NO_CONVERGENCE";
	const Assessment u = assessCalibration(pattern, unusable, kept, stop, &*better);
	ASSERT_FALSE(u.warnings.empty());
	EXPECT_EQ(u.warnings.front().rfind("the opencv5 solve is not usable (NO_CONVERGENCE): the fisheye model fits", 0),
		  0u)
		<< u.warnings.front();
	EXPECT_TRUE(assessCalibration(pattern, unusable, kept, stop).warnings.empty());

	// Where the model asked for fits, there is nothing to suggest.
	o.lens = LensKind::Fisheye;
	const auto fisheye = Calibrator(o).calibrate(pattern, lens.imageSize, views, &err);
	ASSERT_TRUE(fisheye && fisheye->summary.usable);
	EXPECT_FALSE(suggestLensModel(o, pattern, lens.imageSize, views, fisheye->rms, maxRms));
}
