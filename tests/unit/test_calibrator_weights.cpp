// The calibrator's weighing of corners by the covariances the detector gives
// them (ViewObservation::cornerCovariance).
#include <cmath>
#include <cstdio>
#include <random>

#include <gtest/gtest.h>

#include "calibrator.h"
#include "calibrator_test_scene.h"

using namespace calibd;
using calibd::testing::makeScene;
using calibd::testing::Scene;

namespace {

// A scene whose first row of corners is placed `worse` times worse than the
// rest (noise `noise` px elsewhere), each corner with the covariance that says so.
std::vector<ViewObservation> unevenCorners(const Scene &s, double noise, double worse, uint32_t seed)
{
	std::vector<ViewObservation> views = syntheticObservations(s.camera, s.pattern, s.poses, 0.0, 1);
	std::mt19937 rng(seed);
	std::normal_distribution<float> n(0.0f, 1.0f);
	for (ViewObservation &v : views) {
		v.cornerCovariance.clear();
		for (size_t k = 0; k < v.imagePoints.size(); ++k) {
			const double sd = int(k) < s.pattern.cols ? worse * noise : noise;
			v.imagePoints[k] += cv::Point2f(float(sd) * n(rng), float(sd) * n(rng));
			v.cornerCovariance.push_back(cv::Vec3f(float(sd * sd), 0.0f, float(sd * sd)));
		}
	}
	return views;
}

double focalError(const Calibration &c, const CameraModel &truth)
{
	return std::hypot(c.model.fx() - truth.fx(), c.model.fy() - truth.fy());
}

} // namespace

// Corners whose covariances say the first row is placed ten times worse:
// weighed, the focal lengths come out closer to the truth than unweighed over
// a dozen noise draws, and their standard deviation (from the weighted
// solve) is smaller and still follows the spread of the estimates.
TEST(Calibrator, WeighsCornersByTheirCovariances)
{
	const Scene s = makeScene(12, 0.0, 21);
	constexpr int kRuns = 12;
	double weighted2 = 0.0, plain2 = 0.0, weightedSd = 0.0, plainSd = 0.0;
	for (int run = 0; run < kRuns; ++run) {
		const std::vector<ViewObservation> views = unevenCorners(s, 0.05, 10.0, 300 + run);
		std::vector<ViewObservation> bare = views;
		for (ViewObservation &v : bare)
			v.cornerCovariance.clear();
		CalibrationError err;
		const auto w = Calibrator().calibrate(s.pattern, s.camera.imageSize, views, &err);
		ASSERT_TRUE(w) << err.message;
		const auto p = Calibrator().calibrate(s.pattern, s.camera.imageSize, bare, &err);
		ASSERT_TRUE(p) << err.message;
		EXPECT_EQ(w->provenance.count("corner_weights"), 1u);
		EXPECT_EQ(p->provenance.count("corner_weights"), 0u);
		weighted2 += std::pow(focalError(*w, s.camera), 2) / kRuns;
		plain2 += std::pow(focalError(*p, s.camera), 2) / kRuns;
		weightedSd += std::hypot(w->stddev[CameraModel::Fx], w->stddev[CameraModel::Fy]) / kRuns;
		plainSd += std::hypot(p->stddev[CameraModel::Fx], p->stddev[CameraModel::Fy]) / kRuns;
	}
	std::printf("focal error RMS weighted %.4f px (stddev %.4f), unweighted %.4f px (stddev %.4f)\n",
		    std::sqrt(weighted2), weightedSd, std::sqrt(plain2), plainSd);
	EXPECT_LT(std::sqrt(weighted2), 0.8 * std::sqrt(plain2));
	EXPECT_LT(weightedSd, plainSd);
	EXPECT_GT(weightedSd, 0.5 * std::sqrt(weighted2));
	EXPECT_LT(weightedSd, 2.0 * std::sqrt(weighted2));
}

// Every corner with the same covariance, a quarter of the residuals'
// variance (what the saddle fits of a sharp image measure where the
// residuals hold more than the image noise): no corner is placed worse than
// the residuals show, and the solve is the unweighted one.
TEST(Calibrator, CovariancesAlikeLeaveTheSolveAlone)
{
	const Scene s = makeScene(10, 0.1, 22);
	std::vector<ViewObservation> views = s.views;
	for (ViewObservation &v : views)
		v.cornerCovariance.assign(v.imagePoints.size(), cv::Vec3f(0.0025f, 0.0f, 0.0025f));
	CalibrationError err;
	const auto w = Calibrator().calibrate(s.pattern, s.camera.imageSize, views, &err);
	ASSERT_TRUE(w) << err.message;
	const auto p = Calibrator().calibrate(s.pattern, s.camera.imageSize, s.views, &err);
	ASSERT_TRUE(p) << err.message;
	EXPECT_EQ(w->provenance.count("corner_weights"), 0u);
	for (int i = 0; i < CameraModel::kIntrinsicCount; ++i)
		EXPECT_EQ(w->model.params[i], p->model.params[i]) << "parameter " << i;
	EXPECT_EQ(w->rms, p->rms);
}
