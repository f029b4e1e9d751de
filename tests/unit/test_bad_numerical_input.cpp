// Numerically hostile input to the calibrator: degenerate geometry, non-finite
// and absurd corners, wrong board geometry, bad image sizes. The calibrator must
// refuse (nullopt with a code and a message) or flag the result (usable false
// with a reason), and never abort.

#include <cfloat>
#include <climits>
#include <cmath>
#include <limits>
#include <random>

#include <gtest/gtest.h>
#include <opencv2/calib3d.hpp>

#include "assessment.h"
#include "calibrator.h"
#include "renderer.h"

using namespace calibd;
using Code = CalibrationError::Code;

namespace {

PatternSpec board96(double square = 0.025)
{
	PatternSpec p;
	p.cols = 9;
	p.rows = 6;
	p.squareSize = square;
	return p;
}

CameraModel trueCamera()
{
	return CameraModel::fromOpenCv(cv::Matx33d(900.0, 0.0, 642.3, 0.0, 903.5, 358.7, 0.0, 0.0, 1.0),
				       { -0.25, 0.08, 0.0012, -0.0007, -0.01 }, { 1280, 720 });
}

// A pose that puts the centre of the board at (x, y, z) in the camera frame,
// rotated by the angle-axis `r` about the board centre.
RtCamBoard centredPose(const PatternSpec &pattern, cv::Vec3d r, cv::Vec3d centre)
{
	cv::Matx33d R;
	cv::Rodrigues(r, R);
	const cv::Vec3d c((pattern.cols - 1) * pattern.squareSize / 2.0, (pattern.rows - 1) * pattern.squareSize / 2.0,
			  0.0);
	return { r, centre - R * c };
}

// What every call must satisfy: a refusal carries a code and a message; a
// result that is not usable says why.
struct Outcome {
	std::optional<Calibration> calib;
	CalibrationError err;
};

std::string describe(const Outcome &o);

Outcome run(const Calibrator &calibrator, const PatternSpec &pattern, cv::Size size,
	    const std::vector<ViewObservation> &views)
{
	Outcome o;
	o.err.code = Code::Cancelled; // must be overwritten
	o.err.message = "stale";
	o.calib = calibrator.calibrate(pattern, size, views, &o.err);
	if (o.calib) {
		EXPECT_EQ(o.err.code, Code::None) << o.err.message;
		EXPECT_TRUE(o.calib->summary.run);
		if (!o.calib->summary.usable) {
			EXPECT_NE(o.calib->summary.termination.find("unusable"), std::string::npos)
				<< o.calib->summary.termination;
		}
	} else {
		EXPECT_NE(o.err.code, Code::None);
		EXPECT_NE(o.err.code, Code::Cancelled) << o.err.message;
		EXPECT_FALSE(o.err.message.empty());
		EXPECT_NE(o.err.message, "stale");
	}
	return o;
}

// Refused, or flagged unusable.
bool refusedOrFlagged(const Outcome &o)
{
	return !o.calib || !o.calib->summary.usable;
}

std::string describe(const Outcome &o)
{
	if (!o.calib)
		return std::string("refused: ") + calibrationErrorCodeName(o.err.code) + ": " + o.err.message;
	const Calibration &c = *o.calib;
	return "result: " + c.summary.brief() + " rms " + std::to_string(c.rms) + " fx " +
	       std::to_string(c.model.fx()) + " +- " + std::to_string(c.stddev[CameraModel::Fx]) + " fy " +
	       std::to_string(c.model.fy()) + " cx " + std::to_string(c.model.cx()) + " cy " +
	       std::to_string(c.model.cy());
}

// A result that claims to be usable must not claim false confidence: the true
// pinhole parameters lie within a few reported standard deviations.
void expectHonestUncertainty(const Outcome &o, const CameraModel &truth, double k = 6.0)
{
	if (refusedOrFlagged(o))
		return;
	const Calibration &c = *o.calib;
	for (int i : { CameraModel::Fx, CameraModel::Fy, CameraModel::Cx, CameraModel::Cy }) {
		const double err = std::abs(c.model.params[i] - truth.params[i]);
		EXPECT_GT(c.stddev[i], 0.0) << "parameter " << i << ": " << describe(o);
		EXPECT_LE(err, k * c.stddev[i] + 1e-6 * std::abs(truth.params[i]))
			<< "parameter " << i << " off by " << err << " with a reported stddev of " << c.stddev[i] << "; "
			<< describe(o);
	}
}

} // namespace

TEST(BadNumericalInput, AllBoardsParallelToTheImagePlane)
{
	const CameraModel cam = trueCamera();
	const PatternSpec pattern = board96();
	Calibrator calibrator;
	for (double noise : { 0.0, 0.2, 1.0 }) {
		std::vector<RtCamBoard> flat;
		// Spread over the image, at different distances and in-plane rolls:
		// still no information on the focal length.
		for (int i = 0; i < 12; ++i)
			flat.push_back(centredPose(pattern, { 0.0, 0.0, -0.6 + 0.1 * i },
						   { -0.15 + 0.03 * (i % 6), -0.08 + 0.05 * (i % 3), 0.5 + 0.04 * i }));
		const auto views = syntheticObservations(cam, pattern, flat, noise, 7);
		const Outcome o = run(calibrator, pattern, cam.imageSize, views);
		EXPECT_TRUE(refusedOrFlagged(o)) << "noise " << noise << ": " << describe(o);
		if (!o.calib && noise == 0.0) {
			EXPECT_EQ(o.err.code, Code::Degenerate) << o.err.message;
		}
	}
}

TEST(BadNumericalInput, SinglePoseRepeated)
{
	const CameraModel cam = trueCamera();
	const PatternSpec pattern = board96();
	Calibrator calibrator;
	const RtCamBoard pose = centredPose(pattern, { 0.3, -0.2, 0.1 }, { 0.02, -0.01, 0.55 });
	for (double noise : { 0.0, 0.1, 0.5 }) {
		// The same pose over and over, each time with fresh noise: the homographies
		// differ only by noise.
		const std::vector<RtCamBoard> poses(15, pose);
		const auto views = syntheticObservations(cam, pattern, poses, noise, 11);
		const Outcome o = run(calibrator, pattern, cam.imageSize, views);
		EXPECT_TRUE(refusedOrFlagged(o)) << "noise " << noise << ": " << describe(o);
	}
}

TEST(BadNumericalInput, BoardSeenFromOneSideOnly)
{
	const CameraModel cam = trueCamera();
	const PatternSpec pattern = board96();
	Calibrator calibrator;
	int results = 0;
	// Tilted always the same way, in a narrow range: about one axis, or about
	// axes spread over a quarter turn (so the focal lengths are not strictly
	// unobservable, only weakly observed).
	for (auto [lo, hi, spread] : { std::tuple{ 4.0, 9.0, 0.0 }, std::tuple{ 15.0, 25.0, 0.0 },
				       std::tuple{ 4.0, 9.0, 90.0 }, std::tuple{ 10.0, 15.0, 90.0 } }) {
		std::mt19937 rng(5);
		std::uniform_real_distribution<double> tilt(lo * M_PI / 180.0, hi * M_PI / 180.0);
		std::uniform_real_distribution<double> axis(0.0, spread * M_PI / 180.0);
		std::uniform_real_distribution<double> off(-0.06, 0.06);
		std::vector<RtCamBoard> poses;
		for (int i = 0; i < 15; ++i) {
			const double t = tilt(rng), a = axis(rng);
			poses.push_back(centredPose(pattern, { t * std::cos(a), t * std::sin(a), 0.0 },
						    { off(rng), off(rng) * 0.5, 0.55 + 0.1 * off(rng) }));
		}
		for (double noise : { 0.1, 0.5 }) {
			const auto views = syntheticObservations(cam, pattern, poses, noise, 13);
			const Outcome o = run(calibrator, pattern, cam.imageSize, views);
			// Weak geometry: refused, flagged, or honest about its uncertainty.
			expectHonestUncertainty(o, cam);
			if (o.calib && o.calib->summary.usable) {
				results++;
				// The weakness shows: the focal length is far less certain than
				// from a varied set of views with the same noise.
				const auto good = syntheticObservations(cam, pattern, generatePoses(cam, pattern, 15, 3),
									noise, 13);
				const Outcome g = run(calibrator, pattern, cam.imageSize, good);
				ASSERT_TRUE(g.calib && g.calib->summary.usable) << describe(g);
				EXPECT_GT(o.calib->stddev[CameraModel::Fx], 3.0 * g.calib->stddev[CameraModel::Fx])
					<< describe(o) << " vs. " << describe(g);
			}
		}
	}
	RecordProperty("usable_results", results);
}

TEST(BadNumericalInput, NonFiniteCornersAnywhere)
{
	const CameraModel cam = trueCamera();
	const PatternSpec pattern = board96();
	const auto clean = syntheticObservations(cam, pattern, generatePoses(cam, pattern, 8, 21), 0.3, 1);
	Calibrator calibrator;
	const float bad[] = { std::numeric_limits<float>::quiet_NaN(), std::numeric_limits<float>::signaling_NaN(),
			      std::numeric_limits<float>::infinity(), -std::numeric_limits<float>::infinity() };
	int cases = 0;
	for (float b : bad) {
		for (size_t view : { size_t(0), clean.size() / 2, clean.size() - 1 }) {
			for (int corner : { 0, 17, pattern.cornerCount() - 1 }) {
				for (int axis = 0; axis < 2; ++axis) {
					auto views = clean;
					(axis ? views[view].imagePoints[corner].y : views[view].imagePoints[corner].x) = b;
					const Outcome o = run(calibrator, pattern, cam.imageSize, views);
					ASSERT_FALSE(o.calib) << "view " << view << " corner " << corner;
					EXPECT_EQ(o.err.code, Code::BadInput) << o.err.message;
					EXPECT_NE(o.err.message.find("non-finite"), std::string::npos) << o.err.message;
					cases++;
				}
			}
		}
	}
	// Every corner of every view non-finite.
	auto views = clean;
	for (auto &v : views)
		for (auto &p : v.imagePoints)
			p = { NAN, NAN };
	const Outcome o = run(calibrator, pattern, cam.imageSize, views);
	EXPECT_FALSE(o.calib);
	EXPECT_EQ(o.err.code, Code::BadInput);
	EXPECT_EQ(cases, 4 * 3 * 3 * 2);
}

TEST(BadNumericalInput, TooFewOrTooManyCorners)
{
	const CameraModel cam = trueCamera();
	const PatternSpec pattern = board96();
	const auto clean = syntheticObservations(cam, pattern, generatePoses(cam, pattern, 8, 22), 0.3, 2);
	Calibrator calibrator;
	for (size_t count : { size_t(0), size_t(1), size_t(4), size_t(pattern.cornerCount() - 1),
			      size_t(pattern.cornerCount() + 1), size_t(10 * pattern.cornerCount()) }) {
		auto views = clean;
		views[3].imagePoints.resize(count, cv::Point2f(100.0f, 100.0f));
		const Outcome o = run(calibrator, pattern, cam.imageSize, views);
		ASSERT_FALSE(o.calib) << count << " corners";
		EXPECT_EQ(o.err.code, Code::BadInput) << o.err.message;
		EXPECT_NE(o.err.message.find(std::to_string(count)), std::string::npos) << o.err.message;
	}
	// Too few views, down to none.
	for (size_t n : { size_t(0), size_t(1) }) {
		const Outcome o = run(calibrator, pattern, cam.imageSize, { clean.begin(), clean.begin() + n });
		ASSERT_FALSE(o.calib);
		EXPECT_EQ(o.err.code, Code::TooFewViews) << o.err.message;
	}
	// A board with too few corners to define a homography at all.
	for (auto [cols, rows] : { std::pair{ 0, 0 }, std::pair{ 1, 1 }, std::pair{ 2, 1 }, std::pair{ -3, 4 } }) {
		PatternSpec tiny = pattern;
		tiny.cols = cols;
		tiny.rows = rows;
		std::vector<ViewObservation> views(5);
		for (auto &v : views)
			v.imagePoints.assign(std::max(0, cols * rows), cv::Point2f(320.0f, 240.0f));
		const Outcome o = run(calibrator, tiny, cam.imageSize, views);
		EXPECT_FALSE(o.calib) << cols << "x" << rows << ": " << describe(o);
	}
	// Every corner of a view on the same pixel.
	auto views = clean;
	for (auto &p : views[2].imagePoints)
		p = { 400.0f, 300.0f };
	const Outcome o = run(calibrator, pattern, cam.imageSize, views);
	EXPECT_TRUE(refusedOrFlagged(o)) << describe(o);
}

TEST(BadNumericalInput, HugeCoordinates)
{
	const CameraModel cam = trueCamera();
	const PatternSpec pattern = board96();
	const auto clean = syntheticObservations(cam, pattern, generatePoses(cam, pattern, 8, 23), 0.3, 3);
	Calibrator calibrator;
	for (float huge : { 1e6f, -1e6f, 1e12f, 1e30f, FLT_MAX, -FLT_MAX }) {
		auto views = clean;
		views[5].imagePoints[20].x = huge;
		const Outcome o = run(calibrator, pattern, cam.imageSize, views);
		ASSERT_FALSE(o.calib) << huge;
		EXPECT_EQ(o.err.code, Code::BadInput) << o.err.message;
	}
	// A huge image with corners to match: in range, so it reaches the solver,
	// which must still come back with an answer or a reason.
	for (int scale : { 1000, 1000000 }) {
		auto views = clean;
		for (auto &v : views)
			for (auto &p : v.imagePoints)
				p *= float(scale);
		const cv::Size size(std::min<long>(INT_MAX, 1280L * scale), std::min<long>(INT_MAX, 720L * scale));
		const Outcome o = run(calibrator, pattern, size, views);
		if (o.calib && o.calib->summary.usable) {
			// Scaling pixels scales the pinhole parameters; the shape is unchanged.
			EXPECT_NEAR(o.calib->model.fx() / scale, cam.fx(), 0.05 * cam.fx()) << describe(o);
			EXPECT_NEAR(o.calib->model.cx() / scale, cam.cx(), 0.05 * cam.cx()) << describe(o);
		}
	}
	// Corners at the limit of the accepted range, scattered at random.
	std::mt19937 rng(9);
	std::uniform_real_distribution<float> ux(-1279.0f, 2559.0f), uy(-719.0f, 1439.0f);
	for (int trial = 0; trial < 10; ++trial) {
		auto views = clean;
		for (auto &v : views)
			for (auto &p : v.imagePoints)
				p = { ux(rng), uy(rng) };
		const Outcome o = run(calibrator, pattern, cam.imageSize, views);
		// Noise explains nothing: if a result comes back usable its RMS says so.
		if (o.calib && o.calib->summary.usable) {
			EXPECT_GT(o.calib->rms, 50.0) << describe(o);
		}
	}
}

TEST(BadNumericalInput, ImageSizeZeroOrNegative)
{
	const CameraModel cam = trueCamera();
	const PatternSpec pattern = board96();
	const auto views = syntheticObservations(cam, pattern, generatePoses(cam, pattern, 8, 24), 0.3, 4);
	Calibrator calibrator;
	for (cv::Size size : { cv::Size(0, 0), cv::Size(0, 720), cv::Size(1280, 0), cv::Size(-1280, 720),
			       cv::Size(1280, -720), cv::Size(INT_MIN, INT_MIN) }) {
		const Outcome o = run(calibrator, pattern, size, views);
		ASSERT_FALSE(o.calib) << size;
		EXPECT_EQ(o.err.code, Code::BadInput) << o.err.message;
		EXPECT_NE(o.err.message.find("image size"), std::string::npos) << o.err.message;
	}
	// An image far smaller than the corners claim: refused as out of range.
	const Outcome o = run(calibrator, pattern, { 1, 1 }, views);
	ASSERT_FALSE(o.calib);
	EXPECT_EQ(o.err.code, Code::BadInput);
}

TEST(BadNumericalInput, BadBoardSpec)
{
	const CameraModel cam = trueCamera();
	const PatternSpec pattern = board96();
	const auto views = syntheticObservations(cam, pattern, generatePoses(cam, pattern, 8, 25), 0.3, 5);
	Calibrator calibrator;
	for (double square : { 0.0, -0.025, double(NAN), double(INFINITY), 1e-300, 1e300 }) {
		const Outcome o = run(calibrator, board96(square), cam.imageSize, views);
		EXPECT_TRUE(refusedOrFlagged(o) || square == 1e-300 || square == 1e300)
			<< "square " << square << ": " << describe(o);
		if (!std::isfinite(square) || square <= 0.0) {
			ASSERT_FALSE(o.calib) << square;
			EXPECT_EQ(o.err.code, Code::BadInput) << o.err.message;
		}
	}
}

// A second board with another square size mixed into the session. For a planar
// target this is invisible to the intrinsics: a board scaled by s at distance d
// projects exactly like the true board at distance d/s, so the corners are
// explained perfectly (same RMS, same intrinsics) and only the poses' distances
// are off. The calibrator cannot and must not flag it; the intrinsics stay right.
TEST(BadNumericalInput, OtherSquareSizeMixedInLeavesIntrinsicsRight)
{
	const CameraModel cam = trueCamera();
	const PatternSpec pattern = board96();
	const PatternSpec other = board96(0.030);
	auto poses = generatePoses(cam, pattern, 16, 31);
	std::vector<RtCamBoard> a(poses.begin(), poses.begin() + 8), b(poses.begin() + 8, poses.end());
	// The other board's views, rendered from the other board at poses that keep
	// it in the image (the same poses, farther away by the size ratio).
	for (auto &p : b)
		p.tvec *= other.squareSize / pattern.squareSize;
	auto views = syntheticObservations(cam, pattern, a, 0.2, 41);
	const auto otherViews = syntheticObservations(cam, other, b, 0.2, 42);
	views.insert(views.end(), otherViews.begin(), otherViews.end());
	const auto reference = syntheticObservations(cam, pattern, poses, 0.2, 41);

	Calibrator calibrator;
	const Outcome mixed = run(calibrator, pattern, cam.imageSize, views);
	const Outcome ref = run(calibrator, pattern, cam.imageSize, reference);
	ASSERT_TRUE(mixed.calib && mixed.calib->summary.usable) << describe(mixed);
	ASSERT_TRUE(ref.calib && ref.calib->summary.usable) << describe(ref);
	EXPECT_LT(mixed.calib->rms, 1.5 * ref.calib->rms + 0.05) << describe(mixed) << " vs. " << describe(ref);
	expectHonestUncertainty(mixed, cam);
	// The views of the other board are placed at 25/30 of their true distance.
	for (size_t i = 8; i < mixed.calib->poses.size(); ++i) {
		EXPECT_NEAR(cv::norm(mixed.calib->poses[i].tvec), cv::norm(poses[i].tvec), 0.02 * cv::norm(poses[i].tvec));
	}
}

// A board printed with a scaled axis (25 mm squares across, 23 mm down) mixed
// into a session with the true board: no camera explains both, so the RMS is
// clearly higher than the clean session's, and the per-view RMS points at the
// views of the other print.
TEST(BadNumericalInput, DistortedPrintMixedInRaisesRms)
{
	const CameraModel cam = trueCamera();
	const PatternSpec pattern = board96();
	const auto poses = generatePoses(cam, pattern, 16, 32);
	auto views = syntheticObservations(cam, pattern, poses, 0.2, 51);
	const auto clean = views;
	// Re-project the other print's corners for views 10..15.
	const auto boardPts = pattern.boardPoints();
	for (size_t i = 10; i < poses.size(); ++i) {
		cv::Matx33d R;
		cv::Rodrigues(poses[i].rvec, R);
		for (size_t k = 0; k < boardPts.size(); ++k) {
			const cv::Vec3d c(boardPts[k].x, boardPts[k].y * 0.023 / 0.025, 0.0);
			const cv::Vec3d pc = R * c + poses[i].tvec;
			const cv::Point2d px = cam.project({ pc[0], pc[1], pc[2] });
			views[i].imagePoints[k] = cv::Point2f(float(px.x), float(px.y));
		}
	}
	Calibrator calibrator;
	const Outcome bad = run(calibrator, pattern, cam.imageSize, views);
	const Outcome ref = run(calibrator, pattern, cam.imageSize, clean);
	ASSERT_TRUE(ref.calib && ref.calib->summary.usable) << describe(ref);
	ASSERT_TRUE(bad.calib) << describe(bad); // the input is valid; it is the board that is wrong
	EXPECT_GT(bad.calib->rms, 3.0 * ref.calib->rms) << describe(bad) << " vs. " << describe(ref);
	ASSERT_EQ(bad.calib->perViewRms.size(), views.size());
	// Not every clean view fits well once the other print pulls the solution,
	// but on average the worst views are the other print's.
	double goodMean = 0.0, badMean = 0.0;
	for (size_t i = 0; i < views.size(); ++i)
		(i >= 10 ? badMean : goodMean) += bad.calib->perViewRms[i];
	goodMean /= 10.0;
	badMean /= double(views.size() - 10);
	EXPECT_GT(badMean, 1.5 * goodMean) << describe(bad);

	// The stop rule flags it: a warning naming the RMS and never "done"; a
	// view budget ends the collection, but the result carries the warning.
	auto kept = [&](const std::vector<ViewObservation> &obs) {
		std::vector<View> out;
		for (const auto &o : obs) {
			View v;
			v.id = out.size();
			v.frameName = o.name;
			v.imageSize = cam.imageSize;
			v.corners = o.imagePoints;
			out.push_back(v);
		}
		return out;
	};
	StopOptions stop;
	stop.maxRmsPx = 3.0 * ref.calib->rms;
	stop.targetUncertaintyPx = 10.0; // loose: only the RMS can keep it from being done
	stop.requireImageCorners = false;
	const Assessment aRef = assessCalibration(pattern, *ref.calib, kept(clean), stop);
	EXPECT_TRUE(aRef.warnings.empty()) << aRef.brief();
	EXPECT_TRUE(aRef.done) << aRef.brief();
	const Assessment aBad = assessCalibration(pattern, *bad.calib, kept(views), stop);
	ASSERT_EQ(aBad.warnings.size(), 1u) << aBad.brief();
	EXPECT_NE(aBad.warnings[0].find("reprojection RMS"), std::string::npos) << aBad.warnings[0];
	EXPECT_FALSE(aBad.done) << aBad.brief();
	stop.maxViews = 10;
	const Assessment aBudget = assessCalibration(pattern, *bad.calib, kept(views), stop);
	EXPECT_TRUE(aBudget.done);
	EXPECT_EQ(aBudget.warnings.size(), 1u) << aBudget.brief();
}

// Random junk in every view must come back as a refusal or a result that owns up.
TEST(BadNumericalInput, RandomCornersNeverAbort)
{
	const CameraModel cam = trueCamera();
	const PatternSpec pattern = board96();
	Calibrator calibrator;
	std::mt19937 rng(77);
	std::uniform_real_distribution<float> ux(0.0f, 1279.0f), uy(0.0f, 719.0f);
	std::uniform_int_distribution<int> nViews(0, 12);
	int refused = 0, flagged = 0, usable = 0;
	for (int trial = 0; trial < 40; ++trial) {
		std::vector<ViewObservation> views(nViews(rng));
		for (auto &v : views) {
			v.name = "junk";
			for (int k = 0; k < pattern.cornerCount(); ++k)
				v.imagePoints.emplace_back(ux(rng), uy(rng));
		}
		const Outcome o = run(calibrator, pattern, cam.imageSize, views);
		if (!o.calib)
			refused++;
		else if (!o.calib->summary.usable)
			flagged++;
		else {
			usable++;
			EXPECT_GT(o.calib->rms, 50.0) << describe(o);
		}
	}
	EXPECT_EQ(refused + flagged + usable, 40);
	RecordProperty("refused", refused);
	RecordProperty("flagged", flagged);
	RecordProperty("usable", usable);
}
