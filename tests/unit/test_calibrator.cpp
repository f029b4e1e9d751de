#include <cmath>
#include <fstream>
#include <random>
#include <sstream>
#include <thread>

#include <ceres/autodiff_cost_function.h>
#include <gtest/gtest.h>
#include <opencv2/calib3d.hpp>

#include "calibrator.h"
#include "calibrator_test_scene.h"
#include "intrinsics_covariance.h"

using namespace calibd;
using calibd::testing::board96;
using calibd::testing::makeScene;
using calibd::testing::Scene;
using calibd::testing::trueCamera;

namespace {

// The parameters of the opencv5 model (fx fy cx cy s k1 k2 p1 p2 k3) in CameraModel::params.
constexpr int kOpenCv5Count = 10;

struct OpenCvResult {
	double rms;
	std::array<double, CameraModel::kIntrinsicCount> params;
};

OpenCvResult openCvCalibrate(const Scene &s)
{
	std::vector<std::vector<cv::Point3f>> obj;
	std::vector<std::vector<cv::Point2f>> img;
	std::vector<cv::Point3f> board;
	for (const auto &p : s.pattern.boardPoints())
		board.emplace_back(p.x, p.y, p.z);
	for (const auto &v : s.views) {
		obj.push_back(board);
		img.push_back(v.imagePoints);
	}
	cv::Mat K, dist;
	std::vector<cv::Mat> rvecs, tvecs;
	const double rms = cv::calibrateCamera(obj, img, s.camera.imageSize, K, dist, rvecs, tvecs, 0,
					       cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 500,
								1e-16));
	std::array<double, 5> d{};
	for (int i = 0; i < 5; ++i)
		d[i] = dist.at<double>(i);
	return { rms, CameraModel::fromOpenCv(cv::Matx33d(K), d, s.camera.imageSize).params };
}

// Tolerance scale per parameter: relative to the value, with a floor for the
// small distortion terms.
double scaleOf(int i, double value)
{
	const double floor = (i == CameraModel::P1 || i == CameraModel::P2) ? 1e-3 : 1e-2;
	return std::max(std::abs(value), floor);
}

} // namespace

TEST(Calibrator, MatchesOpenCvOnTheSameCorners)
{
	const Scene s = makeScene(15, 0.3, 11);
	ASSERT_EQ(s.views.size(), 15u);
	CalibrationError err;
	auto calib = Calibrator().calibrate(s.pattern, s.camera.imageSize, s.views, &err);
	ASSERT_TRUE(calib) << err.message;
	EXPECT_TRUE(calib->summary.usable) << calib->summary.brief();
	EXPECT_TRUE(calib->summary.converged) << calib->summary.brief();

	const OpenCvResult cv = openCvCalibrate(s);
	EXPECT_LE(calib->rms, cv.rms * (1.0 + 1e-6)) << "ours " << calib->rms << " OpenCV " << cv.rms;
	for (int i = 0; i < kOpenCv5Count; ++i) {
		if (i == CameraModel::Skew)
			continue;
		EXPECT_NEAR(calib->model.params[i], cv.params[i], 1e-4 * scaleOf(i, cv.params[i])) << "param " << i;
	}
	EXPECT_EQ(calib->cornersUsed, 15 * 54);
	ASSERT_EQ(calib->perViewRms.size(), 15u);
	ASSERT_EQ(calib->poses.size(), 15u);
	EXPECT_EQ(calib->viewNames[3], "view3");
	// Residual RMS close to the injected noise (2D noise of 0.3 px per axis).
	EXPECT_NEAR(calib->rms, 0.3 * std::sqrt(2.0), 0.1);
	for (int i = 0; i < kOpenCv5Count; ++i) {
		if (i == CameraModel::Skew)
			EXPECT_EQ(calib->stddev[i], 0.0);
		else
			EXPECT_GT(calib->stddev[i], 0.0) << "param " << i;
	}
}

TEST(Calibrator, NoiselessCornersRecoverTheTruth)
{
	const Scene s = makeScene(15, 0.0, 12);
	CalibrationError err;
	auto calib = Calibrator().calibrate(s.pattern, s.camera.imageSize, s.views, &err);
	ASSERT_TRUE(calib) << err.message;
	EXPECT_TRUE(calib->summary.usable) << calib->summary.brief();
	// Corners are floats (rounding up to 3e-5 px at 1280 px): K to 1e-6
	// relative, distortion to the 1e-5 that this rounding allows.
	for (int i = 0; i < kOpenCv5Count; ++i) {
		const bool isK = i <= CameraModel::Skew;
		EXPECT_NEAR(calib->model.params[i], s.camera.params[i],
			    isK ? 1e-6 * std::max(1.0, std::abs(s.camera.params[i])) : 1e-5)
			<< "param " << i;
	}
	EXPECT_LT(calib->rms, 1e-4);
	// The estimated model projects like the true one to far below a pixel.
	double worst = 0.0;
	for (double y = -0.4; y <= 0.4; y += 0.05)
		for (double x = -0.7; x <= 0.7; x += 0.05)
			worst = std::max(worst, cv::norm(calib->model.projectNormalized({ x, y }) -
							 s.camera.projectNormalized({ x, y })));
	EXPECT_LT(worst, 1e-3);
	for (size_t i = 0; i < s.poses.size(); ++i) {
		EXPECT_LT(cv::norm(calib->poses[i].rvec - s.poses[i].rvec), 1e-6);
		EXPECT_LT(cv::norm(calib->poses[i].tvec - s.poses[i].tvec), 1e-6);
	}
}

TEST(Calibrator, WarmStartGivesTheColdAnswer)
{
	const Scene s = makeScene(16, 0.3, 13);
	std::vector<ViewObservation> first(s.views.begin(), s.views.end() - 1);
	Calibrator calibrator;
	CalibrationError err;
	auto prev = calibrator.calibrate(s.pattern, s.camera.imageSize, first, &err);
	ASSERT_TRUE(prev) << err.message;

	auto cold = calibrator.calibrate(s.pattern, s.camera.imageSize, s.views, &err);
	ASSERT_TRUE(cold) << err.message;
	auto warm = calibrator.calibrate(s.pattern, s.camera.imageSize, s.views, &err, &*prev);
	ASSERT_TRUE(warm) << err.message;
	EXPECT_TRUE(warm->summary.warmStarted);
	EXPECT_FALSE(cold->summary.warmStarted);
	EXPECT_TRUE(warm->summary.usable) << warm->summary.brief();
	EXPECT_LE(warm->summary.iterations, cold->summary.iterations);
	// The same optimum: differences far below the parameters' own uncertainty
	// (and below 1e-6 relative where the parameter is well above its noise).
	for (int i = 0; i < kOpenCv5Count; ++i) {
		if (i == CameraModel::Skew)
			continue;
		EXPECT_NEAR(warm->model.params[i], cold->model.params[i], 0.01 * cold->stddev[i]) << "param " << i;
	}
	for (int i : { CameraModel::Fx, CameraModel::Fy, CameraModel::Cx, CameraModel::Cy, CameraModel::K1 })
		EXPECT_NEAR(warm->model.params[i], cold->model.params[i], 1e-6 * std::abs(cold->model.params[i]))
			<< "param " << i;
	EXPECT_NEAR(warm->rms, cold->rms, 1e-8 * cold->rms);

	// A warm start from another pattern is ignored (cold start, same answer).
	Calibration other = *prev;
	other.pattern.squareSize = 0.03;
	auto ignored = calibrator.calibrate(s.pattern, s.camera.imageSize, s.views, &err, &other);
	ASSERT_TRUE(ignored);
	EXPECT_FALSE(ignored->summary.warmStarted);
}

TEST(Calibrator, CancelledBeforeStart)
{
	const Scene s = makeScene(10, 0.3, 14);
	std::atomic<bool> cancel{ true };
	CalibrationError err;
	auto calib = Calibrator().calibrate(s.pattern, s.camera.imageSize, s.views, &err, nullptr, &cancel);
	EXPECT_FALSE(calib);
	EXPECT_EQ(err.code, CalibrationError::Code::Cancelled);
}

TEST(Calibrator, CancelledDuringTheSolve)
{
	// A big problem started from a poor warm start takes far longer than the delay.
	const Scene s = makeScene(400, 1.0, 15);
	CalibratorOptions o;
	o.maxIterations = 10000;
	Calibration poor;
	poor.model = CameraModel::fromOpenCv(cv::Matx33d(600, 0, 500, 0, 1300, 300, 0, 0, 1), { 0.3, 0, 0, 0, 0 },
					     s.camera.imageSize);
	poor.pattern = s.pattern;
	std::atomic<bool> cancel{ false };
	std::thread stopper([&] {
		std::this_thread::sleep_for(std::chrono::milliseconds(5));
		cancel = true;
	});
	CalibrationError err;
	const auto t0 = std::chrono::steady_clock::now();
	auto calib = Calibrator(o).calibrate(s.pattern, s.camera.imageSize, s.views, &err, &poor, &cancel);
	const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
	stopper.join();
	EXPECT_FALSE(calib) << "finished in " << ms << " ms before the cancel";
	EXPECT_EQ(err.code, CalibrationError::Code::Cancelled);
}

TEST(Calibrator, StddevMatchesTheSpreadOverNoise)
{
	const CameraModel cam = trueCamera();
	const PatternSpec pattern = board96();
	const auto poses = generatePoses(cam, pattern, 15, 16);
	constexpr int kRuns = 40;
	std::vector<std::array<double, CameraModel::kIntrinsicCount>> est;
	std::array<double, CameraModel::kIntrinsicCount> meanStd{};
	Calibrator calibrator;
	for (int run = 0; run < kRuns; ++run) {
		const auto views = syntheticObservations(cam, pattern, poses, 0.3, 1000 + run);
		CalibrationError err;
		auto c = calibrator.calibrate(pattern, cam.imageSize, views, &err);
		ASSERT_TRUE(c) << err.message;
		est.push_back(c->model.params);
		for (int i = 0; i < kOpenCv5Count; ++i)
			meanStd[i] += c->stddev[i] / kRuns;
	}
	for (int i = 0; i < kOpenCv5Count; ++i) {
		if (i == CameraModel::Skew)
			continue;
		double mean = 0.0, var = 0.0;
		for (const auto &e : est)
			mean += e[i] / kRuns;
		for (const auto &e : est)
			var += (e[i] - mean) * (e[i] - mean) / (kRuns - 1);
		const double spread = std::sqrt(var);
		EXPECT_GT(meanStd[i], 0.5 * spread) << "param " << i << " stddev " << meanStd[i] << " spread " << spread;
		EXPECT_LT(meanStd[i], 2.0 * spread) << "param " << i << " stddev " << meanStd[i] << " spread " << spread;
	}
}

// A clean scene plus gross errors: five single corners moved by 5-15 px and
// one view whose every corner is off by ~3 px of noise.
struct Corrupted {
	Scene scene;
	std::vector<std::pair<int, int>> movedCorners; // (view, k)
	int noisyView = 7;
};

Corrupted corruptedScene()
{
	Corrupted c{ makeScene(15, 0.2, 17), { { 0, 3 }, { 2, 17 }, { 5, 40 }, { 9, 0 }, { 12, 53 } } };
	const float shift[][2] = { { 15.0f, 0.0f }, { -5.0f, 6.0f }, { 0.0f, 9.0f }, { 7.0f, -7.0f }, { -12.0f, 4.0f } };
	for (size_t i = 0; i < c.movedCorners.size(); ++i) {
		cv::Point2f &p = c.scene.views[c.movedCorners[i].first].imagePoints[c.movedCorners[i].second];
		p += cv::Point2f(shift[i][0], shift[i][1]);
	}
	std::mt19937 rng(5);
	std::normal_distribution<float> noise(0.0f, 3.0f);
	for (cv::Point2f &p : c.scene.views[c.noisyView].imagePoints)
		p += cv::Point2f(noise(rng), noise(rng));
	return c;
}

TEST(Calibrator, RobustSolveDropsGrossErrorsByDefault)
{
	const Corrupted c = corruptedScene();
	const Scene &s = c.scene;
	CalibrationError err;
	auto calib = Calibrator().calibrate(s.pattern, s.camera.imageSize, s.views, &err);
	ASSERT_TRUE(calib) << err.message;

	// The noisy view left the fit as a whole, by name; the others are all in.
	ASSERT_EQ(calib->droppedViews, std::vector<std::string>{ s.views[c.noisyView].name });
	ASSERT_EQ(calib->viewNames.size(), s.views.size() - 1);
	ASSERT_EQ(calib->perViewDroppedCorners.size(), calib->viewNames.size());
	// Each moved corner is reported in its own view, and nothing else is.
	for (size_t i = 0; i < calib->viewNames.size(); ++i) {
		std::vector<int> expected;
		for (const auto &[view, k] : c.movedCorners)
			if (s.views[view].name == calib->viewNames[i])
				expected.push_back(k);
		EXPECT_EQ(calib->perViewDroppedCorners[i], expected) << calib->viewNames[i];
	}
	const int total = s.pattern.cornerCount() * static_cast<int>(s.views.size());
	EXPECT_EQ(calib->outliersDropped, 5 + s.pattern.cornerCount());
	EXPECT_EQ(calib->cornersUsed, total - calib->outliersDropped);
	EXPECT_GE(calib->outlierThresholdPx, CalibratorOptions().outlierMinPx);
	EXPECT_LT(calib->outlierThresholdPx, 5.0);
	// The RMS is over the corners kept: the clean corners' noise (0.2 px an axis).
	EXPECT_LT(calib->rms, 0.2 * std::sqrt(2.0) * 1.2);
	EXPECT_TRUE(calib->summary.usable) << calib->summary.termination;
	EXPECT_NEAR(calib->model.fx(), s.camera.fx(), 0.001 * s.camera.fx());
	EXPECT_NEAR(calib->model.fy(), s.camera.fy(), 0.001 * s.camera.fy());

	// With the pass off the errors stay in: a worse fit, further from the truth.
	CalibratorOptions off;
	off.outlierSigma = 0.0;
	auto plain = Calibrator(off).calibrate(s.pattern, s.camera.imageSize, s.views, &err);
	ASSERT_TRUE(plain) << err.message;
	EXPECT_EQ(plain->outliersDropped, 0);
	EXPECT_TRUE(plain->droppedViews.empty());
	EXPECT_EQ(plain->outlierThresholdPx, 0.0);
	EXPECT_GT(plain->rms, calib->rms * 2.0);
	std::printf("robust: rms %.3f px, fx off by %.4f %%; plain: rms %.3f px, fx off by %.4f %%\n", calib->rms,
		    100.0 * std::abs(calib->model.fx() / s.camera.fx() - 1.0), plain->rms,
		    100.0 * std::abs(plain->model.fx() / s.camera.fx() - 1.0));
	EXPECT_GT(std::abs(plain->model.fx() - s.camera.fx()), std::abs(calib->model.fx() - s.camera.fx()));
}

TEST(Calibrator, RobustSolveLeavesCleanDataAlone)
{
	const Scene s = makeScene(15, 0.3, 19);
	CalibrationError err;
	auto robust = Calibrator().calibrate(s.pattern, s.camera.imageSize, s.views, &err);
	ASSERT_TRUE(robust) << err.message;
	CalibratorOptions off;
	off.outlierSigma = 0.0;
	auto plain = Calibrator(off).calibrate(s.pattern, s.camera.imageSize, s.views, &err);
	ASSERT_TRUE(plain) << err.message;

	EXPECT_EQ(robust->outliersDropped, 0);
	EXPECT_TRUE(robust->droppedViews.empty());
	ASSERT_EQ(robust->perViewDroppedCorners.size(), s.views.size());
	for (const auto &ids : robust->perViewDroppedCorners)
		EXPECT_TRUE(ids.empty());
	EXPECT_EQ(robust->cornersUsed, plain->cornersUsed);
	// Nothing dropped: the very same least-squares solution.
	EXPECT_EQ(robust->model.params, plain->model.params);
	EXPECT_EQ(robust->rms, plain->rms);
	EXPECT_EQ(robust->summary.iterations, plain->summary.iterations);
}

TEST(Calibrator, OutlierOptionsAreChecked)
{
	std::string why;
	CalibratorOptions o;
	EXPECT_TRUE(o.isValid(&why)) << why;
	EXPECT_GT(o.outlierSigma, 0.0); // on by default
	o.outlierSigma = 0.5;
	EXPECT_FALSE(o.isValid(&why));
	o.outlierSigma = 3.0;
	o.outlierMinPx = -1.0;
	EXPECT_FALSE(o.isValid(&why));
	o.outlierMinPx = std::nan("");
	EXPECT_FALSE(o.isValid(&why));
}

TEST(Calibrator, FixedParametersStayAtZero)
{
	const Scene s = makeScene(12, 0.3, 18);
	CalibratorOptions o;
	o.fixK3 = true;
	o.fixTangential = true;
	CalibrationError err;
	auto calib = Calibrator(o).calibrate(s.pattern, s.camera.imageSize, s.views, &err);
	ASSERT_TRUE(calib) << err.message;
	for (int i : { CameraModel::Skew, CameraModel::P1, CameraModel::P2, CameraModel::K3 }) {
		EXPECT_EQ(calib->model.params[i], 0.0);
		EXPECT_EQ(calib->stddev[i], 0.0);
	}
	EXPECT_GT(calib->stddev[CameraModel::K1], 0.0);
}

TEST(Calibrator, RejectsBadInput)
{
	const Scene s = makeScene(10, 0.3, 19);
	Calibrator calibrator;
	CalibrationError err;
	using Code = CalibrationError::Code;

	auto views = s.views;
	views[4].imagePoints.pop_back();
	EXPECT_FALSE(calibrator.calibrate(s.pattern, s.camera.imageSize, views, &err));
	EXPECT_EQ(err.code, Code::BadInput);

	views = s.views;
	views[2].imagePoints[7].y = NAN;
	EXPECT_FALSE(calibrator.calibrate(s.pattern, s.camera.imageSize, views, &err));
	EXPECT_EQ(err.code, Code::BadInput);

	views = s.views;
	views[1].imagePoints[0].x = INFINITY;
	EXPECT_FALSE(calibrator.calibrate(s.pattern, s.camera.imageSize, views, &err));
	EXPECT_EQ(err.code, Code::BadInput);

	views = s.views;
	views[1].imagePoints[0].x = 1e12f;
	EXPECT_FALSE(calibrator.calibrate(s.pattern, s.camera.imageSize, views, &err));
	EXPECT_EQ(err.code, Code::BadInput);

	EXPECT_FALSE(calibrator.calibrate(s.pattern, { 0, 720 }, s.views, &err));
	EXPECT_EQ(err.code, Code::BadInput);

	EXPECT_FALSE(calibrator.calibrate(s.pattern, s.camera.imageSize, { s.views.begin(), s.views.begin() + 2 }, &err));
	EXPECT_EQ(err.code, Code::TooFewViews);

	PatternSpec broken = s.pattern;
	broken.squareSize = NAN;
	EXPECT_FALSE(calibrator.calibrate(broken, s.camera.imageSize, s.views, &err));
	EXPECT_EQ(err.code, Code::BadInput);

	CalibratorOptions o;
	o.maxIterations = 0;
	EXPECT_FALSE(Calibrator(o).calibrate(s.pattern, s.camera.imageSize, s.views, &err));
	EXPECT_EQ(err.code, Code::BadInput);
	std::string why;
	EXPECT_FALSE(o.isValid(&why));
	EXPECT_FALSE(why.empty());
	EXPECT_TRUE(CalibratorOptions().isValid(&why));
}

TEST(Calibrator, RefusesDegenerateViews)
{
	const Scene s = makeScene(1, 0.0, 20);
	Calibrator calibrator;
	CalibrationError err;
	// The same view five times.
	const std::vector<ViewObservation> same(5, s.views[0]);
	EXPECT_FALSE(calibrator.calibrate(s.pattern, s.camera.imageSize, same, &err));
	EXPECT_EQ(err.code, CalibrationError::Code::Degenerate);
	EXPECT_NE(err.message.find("degenerate"), std::string::npos) << err.message;

	// Boards parallel to the image plane.
	std::vector<RtCamBoard> flat;
	for (int i = 0; i < 6; ++i)
		flat.push_back({ { 0.0, 0.0, 0.2 * i }, { -0.12 + 0.02 * i, -0.06 + 0.01 * i, 0.5 + 0.03 * i } });
	const auto flatViews = syntheticObservations(s.camera, s.pattern, flat, 0.0, 1);
	EXPECT_FALSE(calibrator.calibrate(s.pattern, s.camera.imageSize, flatViews, &err));
	EXPECT_EQ(err.code, CalibrationError::Code::Degenerate);

	// All corners of a view on one line.
	auto views = makeScene(6, 0.3, 21).views;
	for (size_t k = 0; k < views[3].imagePoints.size(); ++k)
		views[3].imagePoints[k] = cv::Point2f(100.0f + k, 200.0f + 2.0f * k);
	EXPECT_FALSE(calibrator.calibrate(s.pattern, s.camera.imageSize, views, &err));
	EXPECT_EQ(err.code, CalibrationError::Code::Degenerate);
	EXPECT_STREQ(calibrationErrorCodeName(err.code), "degenerate");
}

namespace {

// Linear residuals with random coefficients that ignore k3 entirely: the
// intrinsics block is rank-deficient in k3 and well determined otherwise.
struct NoK3Cost {
	explicit NoK3Cost(uint32_t seed)
	{
		std::mt19937 rng(seed);
		std::normal_distribution<double> n(0.0, 1.0);
		for (auto &row : a)
			for (auto &x : row)
				x = n(rng);
		for (auto &row : a)
			row[CameraModel::K3] = 0.0;
	}
	template<typename T>
	bool operator()(const T *intr, const T *pose, T *r) const
	{
		for (int i = 0; i < 20; ++i) {
			T acc = pose[i % 6] * T(1.0 + i);
			for (int j = 0; j < CameraModel::kIntrinsicCount; ++j)
				acc += intr[j] * T(a[i][j]);
			r[i] = acc;
		}
		return true;
	}
	double a[20][CameraModel::kIntrinsicCount];
};

} // namespace

TEST(IntrinsicsCovariance, RankDeficiencyIsReportedNotFatal)
{
	using Cost = ceres::AutoDiffCostFunction<NoK3Cost, 20, CameraModel::kIntrinsicCount, 6>;
	std::vector<std::unique_ptr<ceres::CostFunction>> owned;
	std::vector<const ceres::CostFunction *> costs;
	for (int v = 0; v < 5; ++v) {
		owned.push_back(std::make_unique<Cost>(std::make_unique<NoK3Cost>(v + 1).release()));
		costs.push_back(owned.back().get());
	}
	std::array<double, CameraModel::kIntrinsicCount> intr{};
	intr.fill(0.5);
	const std::vector<std::array<double, 6>> poses(5, { 0.1, 0.2, 0.3, 0.4, 0.5, 0.6 });
	std::vector<bool> isFree(CameraModel::kIntrinsicCount, true);
	isFree[CameraModel::Skew] = false;

	const CovarianceResult all = intrinsicsCovariance(costs, intr, poses, isFree, 1.0);
	EXPECT_FALSE(all.ok);
	EXPECT_NE(all.message.find("rank"), std::string::npos) << all.message;
	EXPECT_TRUE(std::isnan(all.stddev[CameraModel::Fx]));
	EXPECT_EQ(all.stddev[CameraModel::Skew], 0.0);

	// With k3 fixed the rest is determined.
	isFree[CameraModel::K3] = false;
	const CovarianceResult rest = intrinsicsCovariance(costs, intr, poses, isFree, 1.0);
	EXPECT_TRUE(rest.ok) << rest.message;
	EXPECT_GT(rest.stddev[CameraModel::Fx], 0.0);
	EXPECT_EQ(rest.stddev[CameraModel::K3], 0.0);
}

namespace {

// Residuals whose k2 lies in a curved valley: k1 + c k2^2 (c = curvature) and
// eps k2, besides each other intrinsic and the pose at zero. At zero the
// quadratic gives k2 a standard deviation of 1 / (eps sqrt(views)) whatever c;
// the cost itself rises by c^2 k2^4 per view beyond that.
struct ValleyCost {
	static constexpr int kResiduals = 6 + CameraModel::kIntrinsicCount;
	ValleyCost(double curvature, double eps)
		: c(curvature), e(eps)
	{
	}
	template<typename T>
	bool operator()(const T *intr, const T *pose, T *r) const
	{
		for (int i = 0; i < 6; ++i)
			r[i] = pose[i];
		for (int j = 0; j < CameraModel::kIntrinsicCount; ++j)
			r[6 + j] = intr[j];
		r[6 + CameraModel::K1] = intr[CameraModel::K1] + T(c) * intr[CameraModel::K2] * intr[CameraModel::K2];
		r[6 + CameraModel::K2] = T(e) * intr[CameraModel::K2];
		return true;
	}
	double c, e;
};

CovarianceResult valleyCovariance(double curvature, double eps, int views)
{
	using Cost = ceres::AutoDiffCostFunction<ValleyCost, ValleyCost::kResiduals, CameraModel::kIntrinsicCount, 6>;
	std::vector<std::unique_ptr<ceres::CostFunction>> owned;
	std::vector<const ceres::CostFunction *> costs;
	for (int v = 0; v < views; ++v) {
		owned.push_back(std::make_unique<Cost>(new ValleyCost(curvature, eps)));
		costs.push_back(owned.back().get());
	}
	const std::array<double, CameraModel::kIntrinsicCount> intr{};
	const std::vector<std::array<double, 6>> poses(views, std::array<double, 6>{});
	std::vector<bool> isFree(CameraModel::kIntrinsicCount, true);
	isFree[CameraModel::Skew] = false;
	// sigma^2 = 1: the sum of squares equal to the degrees of freedom.
	const double dof = views * (ValleyCost::kResiduals - 6) - (CameraModel::kIntrinsicCount - 1);
	return intrinsicsCovariance(costs, intr, poses, isFree, dof);
}

} // namespace

// Along a direction where the cost rises far faster than the quadratic the
// covariance inverts (a curved valley, as the rational model's common root of
// numerator and denominator), the standard deviation is the step that raises
// the cost by sigma^2; the quadratic directions keep theirs.
TEST(IntrinsicsCovariance, ACurvedValleyIsLimitedToWhereTheCostRises)
{
	const int views = 5;
	const double eps = 0.01, c = 1e-3;
	const CovarianceResult straight = valleyCovariance(0.0, eps, views);
	ASSERT_TRUE(straight.ok) << straight.message;
	EXPECT_EQ(straight.limitedDirections, 0);
	const double quadratic = 1.0 / (eps * std::sqrt(views));
	EXPECT_NEAR(straight.stddev[CameraModel::K2], quadratic, 1e-9 * quadratic);

	const CovarianceResult curved = valleyCovariance(c, eps, views);
	ASSERT_TRUE(curved.ok) << curved.message;
	EXPECT_EQ(curved.limitedDirections, 1);
	// The rise at k2 = t sigma, in sigma^2: t^2 + views c^2 (t sigma)^4, = 1.
	const double q = views * c * c * std::pow(quadratic, 4.0);
	const double t = std::sqrt((std::sqrt(1.0 + 4.0 * q) - 1.0) / (2.0 * q));
	EXPECT_NEAR(curved.stddev[CameraModel::K2], t * quadratic, 0.01 * t * quadratic);
	for (int i = 0; i < CameraModel::kIntrinsicCount; ++i) {
		if (i == CameraModel::K2)
			continue;
		EXPECT_NEAR(curved.stddev[i], straight.stddev[i], 1e-9) << i;
	}
}

// The rational model's numerator and denominator can share a root the views
// hardly see; where the fit puts it inside the image the model folds there
// and the image's corners have no ray. The calibrator divides it out: every
// fit of these noisy corners reaches the corners, and at least one of them
// needed that (its cubic terms held at zero).
TEST(Calibrator, RationalFitKeepsItsFoldOutsideTheImage)
{
	const CameraModel truth =
		CameraModel::fromOpenCv(LensKind::OpenCv8, cv::Matx33d(610, 0, 401, 0, 612, 298, 0, 0, 1),
					{ 2.1, 0.55, 0.0006, -0.0003, 0.012, 2.45, 1.1, 0.09 }, { 800, 600 });
	PatternSpec pattern = board96();
	pattern.squareSize = 0.03;
	const auto poses = generatePoses(truth.lens(), pattern, 18, 12);
	CalibratorOptions o;
	o.lens = LensKind::OpenCv8;
	int divided = 0;
	for (uint32_t seed = 100; seed < 104; ++seed) {
		SCOPED_TRACE(seed);
		CalibrationError err;
		const auto calib =
			Calibrator(o).calibrate(pattern, truth.imageSize, syntheticObservations(truth, pattern, poses, 0.012, seed), &err);
		ASSERT_TRUE(calib) << err.message;
		EXPECT_TRUE(calib->summary.usable) << calib->summary.brief();
		const double w = truth.imageSize.width - 1.0, h = truth.imageSize.height - 1.0;
		for (const cv::Point2d corner : { cv::Point2d(0, 0), cv::Point2d(w, 0), cv::Point2d(0, h), cv::Point2d(w, h) }) {
			cv::Point2d xy;
			EXPECT_TRUE(calib->model.undistort(corner, &xy, calib->model.validRadius())) << corner.x << ", " << corner.y;
		}
		const bool held = calib->model.params[CameraModel::K3] == 0.0 && calib->model.params[CameraModel::K6] == 0.0;
		EXPECT_EQ(held, calib->stddev[CameraModel::K3] == 0.0);
		divided += held;
	}
	EXPECT_GE(divided, 1);
}

// Each lens kind fits noiseless corners rendered through a lens of its own
// kind; a warm start needs a previous result of the same kind.
TEST(Calibrator, EachLensKindRecoversItsTruth)
{
	struct Case {
		LensKind kind;
		std::vector<double> dist;
	};
	const std::vector<Case> cases = {
		{ LensKind::OpenCv8, { 0.3, -0.1, 0.0008, -0.0004, 0.01, 0.55, -0.05, 0.02 } },
		{ LensKind::Fisheye, { 0.05, -0.01, 0.002, -0.0005 } },
	};
	for (const Case &c : cases) {
		SCOPED_TRACE(lensKindName(c.kind));
		const CameraModel truth = CameraModel::fromOpenCv(
			c.kind, cv::Matx33d(700.0, 0.0, 641.5, 0.0, 702.0, 359.0, 0.0, 0.0, 1.0), c.dist, { 1280, 720 });
		const PatternSpec pattern = board96();
		const auto poses = generatePoses(truth.lens(), pattern, 14, 21);
		ASSERT_GE(poses.size(), 10u);
		const auto views = syntheticObservations(truth, pattern, poses, 0.0, 1);
		CalibratorOptions o;
		o.lens = c.kind;
		CalibrationError err;
		const auto calib = Calibrator(o).calibrate(pattern, truth.imageSize, views, &err);
		ASSERT_TRUE(calib) << err.message;
		EXPECT_TRUE(calib->summary.usable) << calib->summary.brief();
		EXPECT_EQ(calib->model.kind, c.kind);
		EXPECT_LT(calib->rms, 1e-4); // float corners
		// The rational model's k1..k3 and k4..k6 nearly trade off: even the
		// float corners' rounding (2e-5 px) leaves them determined only to a
		// few 1e-3, so each coefficient is held to its own standard deviation
		// (which must be that small) as well as to 1e-4.
		for (int i = 0; i < truth.parameterCount(); ++i) {
			const double sigma = calib->stddev[i];
			EXPECT_LT(sigma, 0.005) << truth.parameterNames()[i];
			EXPECT_NEAR(calib->model.params[i], truth.params[i],
				    std::max(1e-4 * std::max(1.0, std::abs(truth.params[i])), 3.0 * sigma))
				<< truth.parameterNames()[i];
		}
		// Warm from itself: warm. Warm from an opencv5 result: a cold start, the same answer.
		const auto warm = Calibrator(o).calibrate(pattern, truth.imageSize, views, &err, &*calib);
		ASSERT_TRUE(warm) << err.message;
		EXPECT_TRUE(warm->summary.warmStarted);
		Calibration other = *calib;
		other.model.kind = LensKind::OpenCv5;
		const auto cold = Calibrator(o).calibrate(pattern, truth.imageSize, views, &err, &other);
		ASSERT_TRUE(cold) << err.message;
		EXPECT_FALSE(cold->summary.warmStarted);
		EXPECT_NEAR(cold->model.fx(), calib->model.fx(), 1e-6 * truth.fx());
	}
}

// The rational model's re-solve after one more view stops once its cost has
// settled instead of creeping along the valley where k1..k3 and k4..k6 trade
// off, and stays far within the uncertainty of the full solve.
TEST(Calibrator, RationalWarmStartStopsOnceTheCostSettles)
{
	const CameraModel truth = CameraModel::fromOpenCv(
		LensKind::OpenCv8, cv::Matx33d(700.0, 0.0, 641.5, 0.0, 702.0, 359.0, 0.0, 0.0, 1.0),
		{ 0.3, -0.1, 0.0008, -0.0004, 0.01, 0.55, -0.05, 0.02 }, { 1280, 720 });
	const PatternSpec pattern = board96();
	const auto poses = generatePoses(truth.lens(), pattern, 41, 77);
	ASSERT_EQ(poses.size(), 41u);
	const auto all = syntheticObservations(truth, pattern, poses, 0.3, 99);
	const std::vector<ViewObservation> first(all.begin(), all.end() - 1);
	CalibratorOptions o;
	o.lens = LensKind::OpenCv8;
	const Calibrator calibrator(o);
	CalibrationError err;
	const auto prev = calibrator.calibrate(pattern, truth.imageSize, first, &err);
	ASSERT_TRUE(prev) << err.message;
	const auto cold = calibrator.calibrate(pattern, truth.imageSize, all, &err);
	ASSERT_TRUE(cold) << err.message;
	const auto warm = calibrator.calibrate(pattern, truth.imageSize, all, &err, &*prev);
	ASSERT_TRUE(warm) << err.message;
	EXPECT_TRUE(warm->summary.warmStarted);
	EXPECT_TRUE(warm->summary.usable) << warm->summary.brief();
	EXPECT_LE(warm->summary.iterations, 5) << warm->summary.brief();
	for (int i = 0; i < truth.parameterCount(); ++i) {
		if (i == CameraModel::Skew)
			continue;
		EXPECT_NEAR(warm->model.params[i], cold->model.params[i], 0.05 * cold->stddev[i])
			<< truth.parameterNames()[i];
	}
}

namespace {

// Views from a file of frozen corners (tests/data/.../right_corners.txt).
std::vector<ViewObservation> frozenViews(const std::string &path, cv::Size *size)
{
	std::ifstream in(path);
	std::vector<ViewObservation> views;
	std::string line;
	while (std::getline(in, line)) {
		if (line.empty() || line[0] == '#')
			continue;
		std::istringstream fields(line);
		ViewObservation v;
		size_t n = 0;
		fields >> v.name >> size->width >> size->height >> n;
		for (size_t i = 0; i < n; ++i) {
			int id = 0;
			float x = 0.0f, y = 0.0f;
			fields >> id >> x >> y;
			v.ids.push_back(id);
			v.imagePoints.emplace_back(x, y);
		}
		if (fields)
			views.push_back(std::move(v));
	}
	return views;
}

} // namespace

// The real wide-angle pair's right camera (stereo-wagh-charuco-800p, its
// corners as the detector found them, frozen): the rational model started on
// its own from the closed form settled in a bad minimum there (3.40 px RMS,
// fx 548, cy 364, a board pose not determined by its corners). It starts from
// the 5-coefficient model's fit of the same views, which it contains, and ends
// below that fit and near OpenCV's (fx 571.12, cx 645.15, cy 383.23, 0.335 px
// on the 24 views its solve keeps, SOURCE.md).
TEST(Calibrator, RationalModelStartsFromTheFiveCoefficientFit)
{
	cv::Size size;
	const std::vector<ViewObservation> views =
		frozenViews(std::string(CALIBD_TEST_DATA) + "/stereo-wagh-charuco-800p/right_corners.txt", &size);
	ASSERT_EQ(views.size(), 23u);
	std::string why;
	const auto pattern = PatternSpec::parse("charuco:31x16:0.04933:0.03846:DICT_4X4_250", &why);
	ASSERT_TRUE(pattern) << why;
	CalibratorOptions o;
	CalibrationError err;
	const auto five = Calibrator(o).calibrate(*pattern, size, views, &err);
	ASSERT_TRUE(five) << err.message;
	o.lens = LensKind::OpenCv8;
	const auto rational = Calibrator(o).calibrate(*pattern, size, views, &err);
	ASSERT_TRUE(rational) << err.message;
	std::printf("opencv5 %.4f px, opencv8 %.4f px (fx %.2f cx %.2f cy %.2f), %s\n", five->rms, rational->rms,
		    rational->model.fx(), rational->model.cx(), rational->model.cy(), rational->summary.brief().c_str());
	EXPECT_TRUE(rational->summary.usable) << rational->summary.brief();
	EXPECT_FALSE(rational->summary.warmStarted);
	EXPECT_TRUE(rational->unposedViews.empty());
	EXPECT_TRUE(rational->droppedViews.empty());
	EXPECT_LT(rational->rms, five->rms);
	EXPECT_LT(rational->rms, 0.335);
	EXPECT_NEAR(rational->model.fx(), 571.12, 0.005 * 571.12);
	EXPECT_NEAR(rational->model.cx(), 645.15, 3.0);
	EXPECT_NEAR(rational->model.cy(), 383.23, 3.0);
}

// A board of 4 corners brings 2 residuals per view beyond its pose: the
// rational model's 12 intrinsics need 7 such views, and fewer are refused
// with the reason, before Ceres sees them.
TEST(Calibrator, TooFewViewsForTheLensParametersIsRefused)
{
	PatternSpec small;
	small.cols = 2;
	small.rows = 2;
	small.squareSize = 0.05;
	std::vector<ViewObservation> views(5, { "v", { { 100, 100 }, { 200, 100 }, { 100, 200 }, { 200, 200 } } });
	CalibratorOptions o;
	o.lens = LensKind::OpenCv8;
	CalibrationError err;
	EXPECT_FALSE(Calibrator(o).calibrate(small, { 640, 480 }, views, &err));
	EXPECT_EQ(err.code, CalibrationError::Code::TooFewViews);
	EXPECT_NE(err.message.find("opencv8 has 12 free intrinsics"), std::string::npos) << err.message;
	EXPECT_NE(err.message.find("at least 7 views"), std::string::npos) << err.message;
}
