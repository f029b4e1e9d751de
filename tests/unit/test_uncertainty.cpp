// The information machinery, the projection uncertainty, the stopping rule and
// the guidance, checked against OpenCV's calibrateCamera and against the spread
// of repeated noisy calibrations.

#include <gtest/gtest.h>

#include <random>

#include <Eigen/Dense>
#include <opencv2/calib3d.hpp>

#include "../gate/synthetic_views.h"
#include "assessment.h"
#include "calibrator.h"
#include "cross_validation.h"
#include "reprojection_cost.h"
#include "uncertainty.h"
#include "view_quality.h"

using namespace calibd;
using namespace calibd::testing;

namespace {

// 13 views, fully inside the image, reaching its corners and edges, tilted.
std::vector<RtCamBoard> spreadPoses(const CameraModel &m, const PatternSpec &p)
{
	const int dirs[][2] = { { 0, 0 }, { -1, -1 }, { 1, -1 }, { -1, 1 }, { 1, 1 }, { 0, -1 }, { 0, 1 },
				{ -1, 0 }, { 1, 0 }, { -1, -1 }, { 1, 1 }, { 1, -1 }, { -1, 1 } };
	const double tilts[][2] = { { 0, 0 }, { 30, 0 }, { -30, 0 }, { 0, 35 }, { 0, -35 }, { 20, 25 }, { -25, 20 },
				    { 15, -30 }, { -20, -20 }, { 35, 10 }, { -10, 35 }, { 25, -25 }, { -30, -15 } };
	std::vector<RtCamBoard> poses;
	for (int i = 0; i < 13; i++)
		poses.push_back(poseReaching(m, p, dirs[i][0], dirs[i][1], 0.36, tilts[i][0], tilts[i][1],
					     (i % 3 - 1) * 10.0));
	return poses;
}

struct OpenCvCalib {
	cv::Matx33d K;
	cv::Mat dist;
	std::vector<cv::Mat> rvecs, tvecs;
	cv::Mat stddev;
	double rms;
};

OpenCvCalib opencvCalibrate(const CameraModel &m, const PatternSpec &p, const std::vector<RtCamBoard> &poses,
			    double noise, std::mt19937 *rng)
{
	std::vector<std::vector<cv::Point3f>> obj;
	std::vector<std::vector<cv::Point2f>> img;
	const auto bp = p.boardPoints();
	for (const auto &pose : poses) {
		obj.emplace_back(bp.begin(), bp.end());
		img.push_back(cornersAt(m, p, pose, noise, rng));
	}
	OpenCvCalib c;
	cv::Mat K = cv::initCameraMatrix2D(obj, img, m.imageSize);
	cv::Mat ext, perView;
	c.rms = cv::calibrateCamera(obj, img, m.imageSize, K, c.dist, c.rvecs, c.tvecs, c.stddev, ext, perView, 0,
				    cv::TermCriteria(cv::TermCriteria::COUNT + cv::TermCriteria::EPS, 100, 1e-12));
	c.K = K;
	return c;
}

CameraModel modelOf(const OpenCvCalib &c, cv::Size size)
{
	CameraModel m;
	m.imageSize = size;
	m.params = { c.K(0, 0), c.K(1, 1), c.K(0, 2), c.K(1, 2), 0.0,
		     c.dist.at<double>(0), c.dist.at<double>(1), c.dist.at<double>(2), c.dist.at<double>(3),
		     c.dist.at<double>(4) };
	return m;
}

} // namespace

TEST(Uncertainty, UndistortInvertsTheModel)
{
	const CameraModel m = trueCamera();
	for (double x = -0.6; x <= 0.6; x += 0.15)
		for (double y = -0.45; y <= 0.45; y += 0.15) {
			double u, v;
			CameraModel::projectNormalized(m.kind, m.params.data(), x, y, &u, &v);
			cv::Point2d xy;
			ASSERT_TRUE(m.undistort({ u, v }, &xy)) << x << "," << y;
			EXPECT_NEAR(xy.x, x, 1e-7);
			EXPECT_NEAR(xy.y, y, 1e-7);
		}
}

TEST(Uncertainty, EstimatePoseRecoversTheTruePose)
{
	const CameraModel m = trueCamera();
	const PatternSpec p = board9x6();
	const RtCamBoard truth = poseAt(m, p, { 200, 150 }, 0.35, 25, -30, 10);
	const auto pose = estimatePose(m, p.boardPoints(), cornersAt(m, p, truth));
	ASSERT_TRUE(pose);
	EXPECT_LT(cv::norm(pose->tvec - truth.tvec), 1e-4);
	EXPECT_LT(cv::norm(pose->rvec - truth.rvec), 1e-4);
}

// The Schur-complement information of the views, scaled by OpenCV's residual
// variance, gives the standard deviations calibrateCamera reports.
TEST(Uncertainty, ViewInformationMatchesOpenCvStandardDeviations)
{
	const CameraModel truth = trueCamera();
	const PatternSpec p = board9x6();
	const auto poses = spreadPoses(truth, p);
	std::mt19937 rng(7);
	const OpenCvCalib cv = opencvCalibrate(truth, p, poses, 0.2, &rng);
	const CameraModel est = modelOf(cv, truth.imageSize);

	IntrinsicMatrix info = IntrinsicMatrix::Zero(), v;
	for (size_t i = 0; i < poses.size(); i++) {
		RtCamBoard pose{ cv::Vec3d(cv.rvecs[i]), cv::Vec3d(cv.tvecs[i]) };
		ASSERT_TRUE(viewInformation(est, pose, p.boardPoints(), &v));
		info += v;
	}
	const IntrinsicMask mask = defaultFreeIntrinsics(est);
	IntrinsicMatrix cov;
	ASSERT_TRUE(covarianceFromInformation(info, mask, &cov));
	// OpenCV scales by sigma^2 = sum r^2 / (N - free parameters) with N the
	// number of corners, not of residuals (twice as many), so its sigmas are
	// ~1.46x those of the per-coordinate noise; use its scale to compare the
	// J^T J structure (the Monte-Carlo test below checks our own scale).
	const int N = static_cast<int>(poses.size()) * p.cornerCount();
	const int params = 9 + 6 * static_cast<int>(poses.size());
	const double sigma2 = cv.rms * cv.rms * N / (N - params);
	// calibrateCamera's order: fx fy cx cy k1 k2 p1 p2 k3 ...
	const int ours[] = { CameraModel::Fx, CameraModel::Fy, CameraModel::Cx, CameraModel::Cy, CameraModel::K1,
			     CameraModel::K2, CameraModel::P1, CameraModel::P2, CameraModel::K3 };
	for (int i = 0; i < 9; i++) {
		const double theirs = cv.stddev.at<double>(i);
		const double mine = std::sqrt(sigma2 * cov(ours[i], ours[i]));
		EXPECT_NEAR(mine / theirs, 1.0, 0.05) << "parameter " << i << ": " << mine << " vs " << theirs;
	}
	EXPECT_EQ(cov(CameraModel::Skew, CameraModel::Skew), 0.0);
}

// The predicted projection uncertainty matches the spread of the projections
// of fixed rays over repeated noisy calibrations.
// The information of a view is the Schur complement of its pose in J^T J: the
// closed-form Jacobian it is computed from agrees with automatic
// differentiation of the same residuals, for every lens kind, with skew free.
TEST(Uncertainty, ViewInformationIsTheSchurComplementOfTheAutodiffJacobian)
{
	const PatternSpec p = board9x6();
	const CameraModel opencv5 = trueCamera();
	const CameraModel opencv8 = CameraModel::fromOpenCv(
		LensKind::OpenCv8, cv::Matx33d(520, 0.4, 322, 0, 515, 238, 0, 0, 1),
		{ 2.1, 0.55, 0.0006, -0.0003, 0.012, 2.45, 1.1, 0.09 }, { 640, 480 });
	const CameraModel fisheye = CameraModel::fromOpenCv(
		LensKind::Fisheye, cv::Matx33d(280, 0, 321, 0, 281, 241, 0, 0, 1), { 0.012, -0.002, 0.0002, -0.00001 },
		{ 640, 480 });
	for (const CameraModel &m : { opencv5, opencv8, fisheye }) {
		SCOPED_TRACE(lensKindName(m.kind));
		const RtCamBoard pose = poseReaching(m, p, 1, -1, 0.3, 25.0, -15.0, 10.0, 20.0);
		std::vector<ReprojectionCorner> corners;
		for (const auto &b : p.boardPoints())
			corners.push_back({ b.x, b.y, 0.0, 0.0 });
		const auto autodiff = ReprojectionFunctor::create(corners, m.kind);
		const int rows = 2 * static_cast<int>(corners.size());
		const int n = m.parameterCount();
		ASSERT_EQ(autodiff->parameter_block_sizes()[0], n);
		Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> jI(rows, n);
		Eigen::Matrix<double, Eigen::Dynamic, 6, Eigen::RowMajor> jP(rows, 6);
		std::vector<double> residuals(rows);
		const double pose6[6] = { pose.rvec[0], pose.rvec[1], pose.rvec[2], pose.tvec[0], pose.tvec[1], pose.tvec[2] };
		const double *params[2] = { m.params.data(), pose6 };
		double *jac[2] = { jI.data(), jP.data() };
		ASSERT_TRUE(autodiff->Evaluate(params, residuals.data(), jac));
		const Eigen::Matrix<double, 6, 6> C = jP.transpose() * jP;
		const Eigen::MatrixXd JtP = jI.transpose() * jP;
		IntrinsicMatrix expected = IntrinsicMatrix::Zero();
		expected.topLeftCorner(n, n) = jI.transpose() * jI - JtP * C.ldlt().solve(JtP.transpose());
		IntrinsicMatrix info;
		ASSERT_TRUE(viewInformation(m, pose, p.boardPoints(), &info));
		EXPECT_LT((info - expected).norm(), 1e-6 * expected.norm()) << info << "\n\n" << expected;
		EXPECT_GT(info(CameraModel::Skew, CameraModel::Skew), 0.0);
		for (int i = m.parameterCount(); i < kIntrinsics; i++)
			EXPECT_EQ(info.row(i).norm(), 0.0) << "parameter " << i << " is not the kind's";
	}
}

TEST(Uncertainty, ProjectionUncertaintyMatchesMonteCarloSpread)
{
	const CameraModel truth = trueCamera();
	const PatternSpec p = board9x6();
	const auto poses = spreadPoses(truth, p);
	const double noise = 0.3;
	const Calibration predicted = calibrationFrom(truth, p, poses, noise);
	UncertaintyOptions opt;
	opt.gridCols = 5;
	opt.gridRows = 4;
	const ProjectionUncertainty u = projectionUncertainty(predicted, opt);
	ASSERT_TRUE(u.valid);
	ASSERT_GT(u.worstPx, 0.0);

	// The spread of the projection differences of re-calibrations from noisy
	// corners against the truth, each after the rotation that best aligns the
	// two camera frames (which is what the predicted figure leaves out).
	std::mt19937 rng(11);
	const int trials = 60;
	std::vector<std::vector<cv::Point2d>> diff;
	for (int t = 0; t < trials; t++) {
		const CameraModel est = modelOf(opencvCalibrate(truth, p, poses, noise, &rng), truth.imageSize);
		std::vector<cv::Point2d> px, d;
		ASSERT_TRUE(projectionDifferences(truth, est, opt.gridCols, opt.gridRows, true, &px, &d));
		ASSERT_EQ(d.size(), u.grid.size());
		diff.resize(d.size());
		for (size_t i = 0; i < d.size(); i++)
			diff[i].push_back(d[i]);
	}
	double worstMc = 0.0;
	for (size_t i = 0; i < diff.size(); i++) {
		cv::Point2d mean(0, 0);
		for (const auto &q : diff[i])
			mean += q;
		mean *= 1.0 / trials;
		double a = 0, b = 0, d = 0;
		for (const auto &q : diff[i]) {
			a += (q.x - mean.x) * (q.x - mean.x);
			b += (q.x - mean.x) * (q.y - mean.y);
			d += (q.y - mean.y) * (q.y - mean.y);
		}
		a /= trials - 1;
		b /= trials - 1;
		d /= trials - 1;
		const double s = std::sqrt(0.5 * (a + d) + std::sqrt(0.25 * (a - d) * (a - d) + b * b));
		worstMc = std::max(worstMc, s);
		EXPECT_NEAR(s / u.grid[i], 1.0, 0.35) << "grid point " << i << ": " << s << " vs " << u.grid[i];
	}
	// Without the alignment the raw figure is much larger (cx, cy trade
	// against a rotation of all boards): the alignment matters.
	opt.alignRotation = false;
	EXPECT_GT(projectionUncertainty(predicted, opt).worstPx, 1.3 * u.worstPx);
	EXPECT_NEAR(worstMc / u.worstPx, 1.0, 0.25) << worstMc << " vs predicted " << u.worstPx;
}

TEST(Uncertainty, MoreAndBetterViewsLowerTheUncertainty)
{
	const CameraModel m = trueCamera();
	const PatternSpec p = board9x6();
	auto poses = spreadPoses(m, p);
	const std::vector<RtCamBoard> six(poses.begin(), poses.begin() + 6);
	ASSERT_EQ(poses.size(), 13u);
	const double w6 = projectionUncertainty(calibrationFrom(m, p, six, 0.1)).worstPx;
	const double w13 = projectionUncertainty(calibrationFrom(m, p, poses, 0.1)).worstPx;
	EXPECT_LT(w13, w6);
	// Noise scales the uncertainty linearly.
	const double w13n = projectionUncertainty(calibrationFrom(m, p, poses, 0.2)).worstPx;
	EXPECT_NEAR(w13n / w13, 2.0, 1e-6);
	// A view reaching the worst corner tells more there than a second one in the centre.
	const ProjectionUncertainty u6 = projectionUncertainty(calibrationFrom(m, p, six, 0.1));
	const int sx = u6.worstAt.x < 320 ? -1 : 1, sy = u6.worstAt.y < 240 ? -1 : 1;
	auto withCentre = six, withCorner = six;
	withCentre.push_back(poseAt(m, p, { 320, 240 }, 0.36, 0, 0));
	withCorner.push_back(poseReaching(m, p, sx, sy, 0.36, 0, 0));
	EXPECT_LT(projectionUncertainty(calibrationFrom(m, p, withCorner, 0.1)).worstPx,
		  projectionUncertainty(calibrationFrom(m, p, withCentre, 0.1)).worstPx);
}

TEST(Uncertainty, ViewsDroppedAsOutliersBringNoInformation)
{
	const CameraModel m = trueCamera();
	const PatternSpec p = board9x6();
	const auto poses = spreadPoses(m, p);
	const std::vector<RtCamBoard> six(poses.begin(), poses.begin() + 6);
	Calibration calib = calibrationFrom(m, p, six, 0.1);
	const IntrinsicMask mask = freeIntrinsics(calib);
	std::mt19937 rng(3);
	const std::vector<View> extra = { viewOf(cornersAt(m, p, poses[8], 0.0, &rng), m.imageSize, 100, "extra") };

	IntrinsicMatrix none, with, dropped;
	ASSERT_TRUE(currentInformation(calib, p, {}, mask, &none));
	ASSERT_TRUE(currentInformation(calib, p, extra, mask, &with));
	EXPECT_GT((with - none).norm(), 1e-6 * none.norm()); // a view not solved yet counts
	calib.droppedViews = { "extra" };
	ASSERT_TRUE(currentInformation(calib, p, extra, mask, &dropped));
	EXPECT_EQ(dropped, none); // one the outlier pass dropped does not
}

TEST(Uncertainty, FixedParametersAndBadCovariances)
{
	IntrinsicMatrix info = IntrinsicMatrix::Identity() * 4.0, cov;
	IntrinsicMask mask{};
	mask.fill(true);
	mask[CameraModel::K3] = false;
	ASSERT_TRUE(covarianceFromInformation(info, mask, &cov));
	EXPECT_DOUBLE_EQ(cov(CameraModel::Fx, CameraModel::Fx), 0.25);
	EXPECT_EQ(cov(CameraModel::K3, CameraModel::K3), 0.0);
	info(CameraModel::K1, CameraModel::K1) = -1.0;
	EXPECT_FALSE(covarianceFromInformation(info, mask, &cov));

	Calibration c;
	c.model = trueCamera();
	EXPECT_FALSE(projectionUncertainty(c).valid); // no covariance
	c.covariance.assign(kIntrinsics * kIntrinsics, 0.0);
	c.covariance[0] = std::nan("");
	EXPECT_FALSE(projectionUncertainty(c).valid);
	c.covariance.assign(7, 1.0);
	EXPECT_FALSE(projectionUncertainty(c).valid);
	UncertaintyOptions bad;
	bad.gridCols = 1;
	EXPECT_FALSE(bad.isValid(nullptr));
}

TEST(StopRule, OptionsAreValidated)
{
	StopOptions o;
	std::string why;
	EXPECT_TRUE(o.isValid(&why)) << why;
	o.targetUncertaintyPx = -1;
	EXPECT_FALSE(o.isValid(&why));
	o = {};
	o.targetUncertaintyPx = 0;
	EXPECT_FALSE(o.isValid(&why)); // no criterion left
	o.maxViews = 30;
	EXPECT_TRUE(o.isValid(&why)) << why;
	o.maxViews = 2;
	EXPECT_FALSE(o.isValid(&why));
	o = {};
	o.guidanceTiltDeg = NAN;
	EXPECT_FALSE(o.isValid(&why));
}

std::vector<View> keptViews(const CameraModel &m, const PatternSpec &p, const std::vector<RtCamBoard> &poses)
{
	std::vector<View> kept;
	for (size_t i = 0; i < poses.size(); i++)
		kept.push_back(viewOf(cornersAt(m, p, poses[i]), m.imageSize, i, "v" + std::to_string(i)));
	return kept;
}

TEST(StopRule, DoneOnlyWhenUncertainAndCornersAreMet)
{
	const CameraModel m = trueCamera();
	const PatternSpec p = board9x6();
	const auto poses = spreadPoses(m, p);
	const auto kept = keptViews(m, p, poses);
	StopOptions o;

	// Plenty of precision, and the spread poses reach the four corner cells.
	Calibration good = calibrationFrom(m, p, poses, 0.02);
	Assessment a = assessCalibration(p, good, kept, o);
	ASSERT_TRUE(a.uncertainty.valid);
	EXPECT_LT(a.uncertainty.worstPx, o.targetUncertaintyPx);
	EXPECT_TRUE(a.coverage.imageCornersCovered()) << a.brief();
	EXPECT_TRUE(a.done) << a.brief();
	EXPECT_EQ(a.stopReason, "uncertainty");

	// Same views, noisier corners: not done, and says why and what to do.
	Calibration noisy = calibrationFrom(m, p, poses, 0.2);
	a = assessCalibration(p, noisy, kept, o);
	EXPECT_FALSE(a.done);
	ASSERT_FALSE(a.missing.empty());
	EXPECT_NE(a.missing.front().find("worst uncertainty"), std::string::npos) << a.missing.front();
	EXPECT_TRUE(a.guidance.valid);
	EXPECT_FALSE(a.guidance.text.empty());
	EXPECT_GT(a.guidance.gain, 0.0);

	// A view budget ends it anyway.
	o.maxViews = 13;
	a = assessCalibration(p, noisy, kept, o);
	EXPECT_TRUE(a.done);
	EXPECT_EQ(a.stopReason, "view_budget");

	// Precise but only in the centre: the image corners are missing.
	std::vector<RtCamBoard> central;
	for (int i = 0; i < 10; i++)
		central.push_back(poseAt(m, p, { 320, 240 }, 0.45, (i % 2 ? 30 : -30), (i % 3 - 1) * 30.0));
	o = {};
	a = assessCalibration(p, calibrationFrom(m, p, central, 0.01), keptViews(m, p, central), o);
	EXPECT_FALSE(a.done);
	EXPECT_EQ(a.coverage.missingImageCorners().size(), 4u);
	// The focal-sigma alternative can still end a central collection.
	o.maxRelativeFocalSigma = 0.01;
	a = assessCalibration(p, calibrationFrom(m, p, central, 0.01), keptViews(m, p, central), o);
	EXPECT_TRUE(a.done);
	EXPECT_EQ(a.stopReason, "focal_sigma");
}

TEST(Guidance, PointsAtWhatIsMissing)
{
	const CameraModel m = trueCamera();
	const PatternSpec p = board9x6();
	// Every view on the left half of the image.
	std::vector<RtCamBoard> left;
	const double tilts[][2] = { { 0, 0 }, { 30, 0 }, { -30, 0 }, { 0, 35 }, { 0, -35 }, { 20, 20 }, { -20, -20 } };
	for (int i = 0; i < 7; i++)
		left.push_back(poseAt(m, p, { 170, 100.0 + 45 * i }, 0.3, tilts[i][0], tilts[i][1]));
	const Calibration c = calibrationFrom(m, p, left, 0.2);
	const Guidance g = guideNextView(p, c, keptViews(m, p, left), StopOptions{});
	ASSERT_TRUE(g.valid);
	EXPECT_NE(g.region.find("right"), std::string::npos) << g.text;
	EXPECT_GT(g.target.x, 320.0);
	EXPECT_GT(g.gain, 0.0);
	EXPECT_LT(g.predictedWorstPx, projectionUncertainty(c).worstPx);
	EXPECT_FALSE(g.region.empty());

	// The suggested view, actually added, does better than a view in the centre.
	const RtCamBoard suggested = poseAt(m, p, g.target, g.distance, g.tiltAboutXDeg, g.tiltAboutYDeg);
	auto withSuggested = left, withCentre = left;
	withSuggested.push_back(suggested);
	withCentre.push_back(poseAt(m, p, { 320, 240 }, g.distance, 0, 0));
	const double ws = projectionUncertainty(calibrationFrom(m, p, withSuggested, 0.2)).worstPx;
	const double wc = projectionUncertainty(calibrationFrom(m, p, withCentre, 0.2)).worstPx;
	EXPECT_LT(ws, wc);
	// The prediction fits the rotation the board poses absorb where the kept views'
	// corners and the suggested view's are, as the calibration with the view does
	// (without the view's own corners it was 4.6 % off).
	EXPECT_NEAR(ws, g.predictedWorstPx, 0.02 * ws);
}

// An operator who does what the guidance says, twelve times: without the
// duplicate rule the guidance comes back to views already kept (which the
// gate refuses), with it never.
TEST(Guidance, NeverAsksAgainForAViewTheGateRefusesAsADuplicate)
{
	const CameraModel m = trueCamera();
	const PatternSpec p = board9x6();
	const double duplicatePx = QualityOptions{}.duplicatePx;
	auto askedAgain = [&](double guidanceDuplicatePx) {
		std::vector<RtCamBoard> poses;
		for (int i = 0; i < 4; i++)
			poses.push_back(poseAt(m, p, { 320, 240 }, 0.45, i % 2 ? 30 : 0, i / 2 ? 30 : 0));
		StopOptions o;
		o.requireImageCorners = false;
		o.guidanceDuplicatePx = guidanceDuplicatePx;
		int again = 0;
		for (int i = 0; i < 12; i++) {
			const auto kept = keptViews(m, p, poses);
			const Guidance g = guideNextView(p, calibrationFrom(m, p, poses, 0.1), kept, o);
			if (!g.valid)
				break;
			const HypotheticalView h{ "", g.target, g.tiltAboutXDeg, g.tiltAboutYDeg,
						  poseAt(m, p, g.target, g.distance, g.tiltAboutXDeg, g.tiltAboutYDeg) };
			again += duplicatesKeptView(p, m, h, kept, duplicatePx);
			poses.push_back(h.pose);
		}
		return again;
	};
	EXPECT_GT(askedAgain(0.0), 0);
	EXPECT_EQ(askedAgain(duplicatePx), 0);
}

// The guidance's distance is the depth of the board centres, the distance
// its own views are placed at, so following it keeps the board where it was.
TEST(Guidance, DistanceIsTheDepthOfTheBoardCentres)
{
	const CameraModel m = trueCamera();
	const PatternSpec p = board9x6();
	std::vector<RtCamBoard> poses;
	const cv::Point2d at[] = { { 100, 80 }, { 540, 80 }, { 100, 400 }, { 540, 400 }, { 320, 240 } };
	for (const auto &px : at)
		poses.push_back(poseAt(m, p, px, 0.3, 30, -20));
	const Calibration c = calibrationFrom(m, p, poses, 0.1);
	EXPECT_NEAR(guidanceDistance(p, c, 0.0), 0.3, 1e-9);
	EXPECT_EQ(guidanceDistance(p, c, 0.5), 0.5);
}

TEST(Guidance, AsksForTheImageCornerTheStopRuleNeeds)
{
	const CameraModel m = trueCamera();
	const PatternSpec p = board9x6();
	// Views at the centre, the edges and three image corners; the top-right
	// corner is reached by none, the bottom-left only by a far, flat board.
	std::vector<RtCamBoard> poses;
	const int dirs[][2] = { { 0, 0 }, { -1, -1 }, { 1, 1 }, { 0, -1 }, { 0, 1 }, { -1, 0 }, { 1, 0 }, { 0, 0 } };
	const double tilts[][2] = { { 0, 0 }, { 30, 0 }, { -30, 0 }, { 0, 35 }, { 0, -35 }, { 20, 20 }, { -20, 25 },
				    { 25, -20 } };
	for (int i = 0; i < 8; i++)
		poses.push_back(poseReaching(m, p, dirs[i][0], dirs[i][1], 0.4, tilts[i][0], tilts[i][1]));
	poses.push_back(poseReaching(m, p, -1, 1, 0.9, 0, 0));
	const Calibration c = calibrationFrom(m, p, poses, 0.2);
	const auto kept = keptViews(m, p, poses);

	StopOptions o;
	const Assessment a = assessCalibration(p, c, kept, o);
	ASSERT_EQ(a.coverage.missingImageCorners(), std::vector<std::string>{ "top-right" });
	const Guidance g = guideNextView(p, c, kept, o);
	ASSERT_TRUE(g.valid);
	EXPECT_EQ(g.region, "top-right corner") << g.text;
	EXPECT_GT(g.target.x, 320.0);
	EXPECT_LT(g.target.y, 240.0);

	// Without the corner rule the guidance goes where the gain is largest.
	o.requireImageCorners = false;
	const Guidance free = guideNextView(p, c, kept, o);
	ASSERT_TRUE(free.valid);
	printf("without the corner rule: %s\n", free.text.c_str());
	EXPECT_NE(free.region, g.region);
	EXPECT_GE(free.gain, g.gain);
}

TEST(Information, NewViewsAreWeighedWithTheCovariancesOwnNoise)
{
	// Corners far more precise than the old noise floor of 0.02 px.
	const CameraModel m = trueCamera();
	const PatternSpec p = board9x6();
	const auto poses = spreadPoses(m, p);
	std::mt19937 rng(7);
	std::vector<ViewObservation> obs;
	for (size_t i = 0; i < poses.size(); i++)
		obs.push_back({ "v" + std::to_string(i), cornersAt(m, p, poses[i], 0.005, &rng) });
	CalibrationError err;
	const auto c = Calibrator().calibrate(p, m.imageSize, obs, &err);
	ASSERT_TRUE(c) << err.message;
	ASSERT_TRUE(c->summary.usable);
	// The covariance's scale: about the corner noise, per coordinate.
	EXPECT_NEAR(std::sqrt(c->noiseVariance), 0.005, 0.001);
	EXPECT_DOUBLE_EQ(pixelNoiseVariance(*c), c->noiseVariance);

	// The information of the solved views, each weighed as a new view would
	// be, is the information in the covariance: the two scales agree.
	const IntrinsicMask mask = freeIntrinsics(*c);
	IntrinsicMatrix fromViews = IntrinsicMatrix::Zero(), v, covViews, covCalib;
	for (const auto &pose : c->poses) {
		ASSERT_TRUE(viewInformation(c->model, pose, p.boardPoints(), &v));
		fromViews += v / pixelNoiseVariance(*c);
	}
	ASSERT_TRUE(covarianceFromInformation(fromViews, mask, &covViews));
	ASSERT_TRUE(calibrationCovariance(*c, &covCalib));
	const ProjectionGrid grid(c->model, 16, 12);
	double worstViews, meanViews, worstCalib, meanCalib;
	grid.summary(covViews, &worstViews, &meanViews);
	grid.summary(covCalib, &worstCalib, &meanCalib);
	EXPECT_NEAR(worstViews / worstCalib, 1.0, 0.05);
	EXPECT_NEAR(meanViews / meanCalib, 1.0, 0.05);

	// Without a covariance the RMS stands in, never below the floor.
	Calibration bare = *c;
	bare.covariance.clear();
	bare.noiseVariance = 0.0;
	EXPECT_DOUBLE_EQ(pixelNoiseVariance(bare), 0.02 * 0.02);
}

// A ChArUco board can be seen in part: the guidance slides it in from an
// image corner only until half of it is in view (a chessboard must be whole),
// and weighs it by the corners in view.
TEST(Guidance, ChArUcoBoardsReachFurtherIntoTheImageCorners)
{
	const CameraModel m = trueCamera();
	std::string why;
	const PatternSpec charuco = *PatternSpec::parse("charuco:10x7:0.025:0.018:DICT_4X4_50", &why);
	const PatternSpec chess = board9x6();
	const double distance = 0.3;
	const std::vector<HypotheticalView> hc = hypotheticalViews(charuco, m, distance, 30.0);
	const std::vector<HypotheticalView> hb = hypotheticalViews(chess, m, distance, 30.0);
	ASSERT_EQ(hc.size(), hb.size());
	int partial = 0;
	for (size_t i = 0; i < hc.size(); ++i) {
		ASSERT_STREQ(hc[i].region, hb[i].region);
		if (hc[i].ids.empty()) {
			EXPECT_EQ(hc[i].target, hb[i].target) << hc[i].region; // whole, as the chessboard
			continue;
		}
		++partial;
		EXPECT_TRUE(hb[i].ids.empty());
		EXPECT_GE(2 * hc[i].ids.size(), static_cast<size_t>(charuco.cornerCount()));
		EXPECT_LT(hc[i].ids.size(), static_cast<size_t>(charuco.cornerCount()));
		// Further out than the chessboard, which had to slide in.
		const cv::Point2d c((m.imageSize.width - 1) / 2.0, (m.imageSize.height - 1) / 2.0);
		EXPECT_GT(cv::norm(hc[i].target - c), cv::norm(hb[i].target - c)) << hc[i].region;
		std::vector<cv::Point2d> px;
		ASSERT_TRUE(projectBoard(m, hc[i].pose, charuco.boardPoints(hc[i].ids), &px));
		for (const auto &q : px)
			EXPECT_TRUE(q.x >= 0 && q.y >= 0 && q.x < m.imageSize.width && q.y < m.imageSize.height);
	}
	printf("%d of %zu ChArUco hypotheses partial\n", partial, hc.size());
	EXPECT_GE(partial, 4 * 5); // the four image corners at least, every tilt

	// Weighed by the corners in view.
	std::vector<RtCamBoard> poses;
	for (int i = 0; i < 6; i++)
		poses.push_back(poseAt(m, chess, { 200.0 + 50 * i, 240 }, 0.3, 20.0 * (i % 3 - 1), 15.0 * (i % 2)));
	const Calibration c = calibrationFrom(m, chess, poses, 0.1);
	const IntrinsicMask mask = freeIntrinsics(c);
	IntrinsicMatrix info, cov;
	ASSERT_TRUE(calibrationCovariance(c, &cov) && informationFromCovariance(cov, mask, &info));
	const ProjectionGrid grid(m, 16, 12);
	const auto oc = hypothesisOutcomes(charuco, m, distance, 30.0, info, c.noiseVariance, mask, grid);
	ASSERT_EQ(oc.size(), hc.size());
	for (const auto &o : oc)
		EXPECT_TRUE(std::isfinite(o.worstPx) && o.worstPx > 0.0);
}

// The absorbed rotation is fitted at the pixels given (where the boards were):
// a perturbation that grows towards the image's edges (here p1 alone) leaves
// the middle where the rotation was fitted, where a rotation fitted over the
// whole grid moves it to follow the edges.
TEST(Uncertainty, RotationIsFittedWhereTheBoardsWere)
{
	const CameraModel m = CameraModel::fromOpenCv(cv::Matx33d(520.0, 0.0, 319.5, 0.0, 520.0, 239.5, 0.0, 0.0, 1.0),
						      { -0.2, 0.05, 0.0, 0.0, 0.0 }, { 640, 480 });
	IntrinsicMatrix cov = IntrinsicMatrix::Zero();
	cov(CameraModel::P1, CameraModel::P1) = 1e-6;
	std::vector<cv::Point2d> middle;
	for (int y = 180; y <= 300; y += 20)
		for (int x = 240; x <= 400; x += 20)
			middle.emplace_back(x, y);
	const ProjectionGrid overGrid(m, 16, 12);
	const ProjectionGrid atMiddle(m, 16, 12, true, middle);
	const ProjectionUncertainty g = overGrid.evaluate(cov), a = atMiddle.evaluate(cov);
	ASSERT_TRUE(g.valid && a.valid);
	ASSERT_TRUE(g.rotationAligned && a.rotationAligned);
	// Grid points (7..8, 5..6) are the middle four.
	const double gMid = g.grid[5 * 16 + 7], aMid = a.grid[5 * 16 + 7];
	std::printf("p1 sigma 1e-3: middle %.4f px (rotation over the grid) %.4f px (at the middle); worst %.4f %.4f\n",
		    gMid, aMid, g.worstPx, a.worstPx);
	EXPECT_LT(aMid, 0.5 * gMid);
	// With too few pixels it falls back to the grid.
	const ProjectionGrid fewPixels(m, 16, 12, true, { { 320.0, 240.0 } });
	EXPECT_NEAR(fewPixels.evaluate(cov).meanPx, g.meanPx, 1e-12);
}
