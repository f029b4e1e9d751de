// The reported projection uncertainty against the error it predicts: on
// rendered sets through each lens model, the model error against the truth
// (over the uncertainty's own image grid, after the rotation of the rays
// fitted where the boards were, as the uncertainty's) divided by the reported
// 1-sigma, summed over a few pose sets: one set is one draw of a random error.

#include <cmath>
#include <cstdio>
#include <string>

#include <Eigen/Dense>
#include <gtest/gtest.h>

#include "calibrator.h"
#include "cross_validation.h"
#include "detector.h"
#include "renderer.h"
#include "uncertainty.h"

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

CameraModel lens(LensKind kind, const cv::Matx33d &K, const std::vector<double> &d, cv::Size size)
{
	return CameraModel::fromOpenCv(kind, K, d, size);
}

struct Case {
	const char *name;
	CameraModel truth;
	PatternSpec pattern;
	int views;
	uint32_t poseSeed;
};

std::vector<Case> cases()
{
	const cv::Matx33d K640(520.0, 0.0, 321.4, 0.0, 519.0, 238.7, 0.0, 0.0, 1.0);
	return {
		{ "mild", lens(LensKind::OpenCv5, K640, { -0.05, 0.01, 0.0006, -0.0004, 0.0 }, { 640, 480 }),
		  board(9, 6, 0.025), 14, 5 },
		{ "strong", lens(LensKind::OpenCv5, K640, { -0.35, 0.15, 0.0006, -0.0004, -0.03 }, { 640, 480 }),
		  board(9, 6, 0.025), 14, 5 },
		{ "rational",
		  lens(LensKind::OpenCv8, { 610, 0, 401, 0, 612, 298, 0, 0, 1 },
		       { 2.1, 0.55, 0.0006, -0.0003, 0.012, 2.45, 1.1, 0.09 }, { 800, 600 }),
		  board(9, 6, 0.03), 18, 11 },
		{ "fisheye",
		  lens(LensKind::Fisheye, { 280.0, 0.0, 399.5, 0.0, 280.5, 299.5, 0.0, 0.0, 1.0 },
		       { 0.012, -0.002, 0.0002, -0.00001 }, { 800, 600 }),
		  board(7, 5, 0.03), 20, 12 },
	};
}

// The views the detector finds in renders of the poses, noise from `seed`,
// each corner with its measured covariance (the solver weighs by it, as the
// pipeline's views have it weigh).
std::vector<ViewObservation> renderedViews(const Case &c, const std::vector<RtCamBoard> &poses, uint64_t seed)
{
	RenderOptions ro;
	ro.supersample = 4;
	ro.blurSigma = 0.6;
	ro.noiseSigma = 2.0;
	const Renderer renderer(c.truth.lens(), ro);
	DetectorOptions dopt;
	dopt.timeBudgetMs = 5000.0;
	dopt.exhaustive = true;
	const Detector detector(c.pattern, dopt);
	std::vector<ViewObservation> views;
	for (size_t i = 0; i < poses.size(); ++i) {
		const Detection d = detector.detect(renderer.render(c.pattern, poses[i], seed * 1000 + i).image);
		if (d.found)
			views.push_back({ "render" + std::to_string(i), d.corners, {}, d.cornerCovariance });
	}
	return views;
}

// Mean squared model difference over the 16x12 grid, px^2.
double meanSquaredDiff(const CameraModel &a, const CameraModel &b, const std::vector<cv::Point2d> &at,
		       double *meanNorm = nullptr)
{
	std::vector<cv::Point2d> px, d;
	if (!projectionDifferences(a, b, 16, 12, true, &px, &d, at))
		return NAN;
	double s2 = 0.0, s = 0.0;
	for (const auto &e : d) {
		s2 += e.dot(e);
		s += std::hypot(e.x, e.y);
	}
	if (meanNorm)
		*meanNorm = s / d.size();
	return s2 / d.size();
}

// Per grid point: the linear prediction of E|e|^2 (numerical Jacobian of the
// aligned difference w.r.t. the intrinsics), px^2.
std::vector<double> linearPrediction(const Calibration &calib)
{
	IntrinsicMatrix cov;
	std::vector<double> out;
	if (!calibrationCovariance(calib, &cov))
		return out;
	std::vector<cv::Point2d> px, d0;
	const std::vector<cv::Point2d> at = alignmentPixels(calib);
	projectionDifferences(calib.model, calib.model, 16, 12, true, &px, &d0, at);
	std::vector<Eigen::Matrix<double, 2, kIntrinsics>> J(px.size(), Eigen::Matrix<double, 2, kIntrinsics>::Zero());
	for (int k = 0; k < kIntrinsics; ++k) {
		if (!(cov(k, k) > 0.0))
			continue;
		const double h = 1e-3 * std::sqrt(cov(k, k));
		CameraModel p = calib.model, m = calib.model;
		p.params[k] += h;
		m.params[k] -= h;
		std::vector<cv::Point2d> pp, dp, pm, dm;
		projectionDifferences(calib.model, p, 16, 12, true, &pp, &dp, at);
		projectionDifferences(calib.model, m, 16, 12, true, &pm, &dm, at);
		if (dp.size() != px.size() || dm.size() != px.size())
			return out;
		for (size_t i = 0; i < px.size(); ++i) {
			J[i](0, k) = (dp[i].x - dm[i].x) / (2 * h);
			J[i](1, k) = (dp[i].y - dm[i].y) / (2 * h);
		}
	}
	for (size_t i = 0; i < px.size(); ++i)
		out.push_back((J[i] * cov * J[i].transpose()).trace());
	return out;
}

// What one lens model's pose sets gave: sums over the sets.
struct Ratios {
	double realizedMean = 0.0, reportedMean = 0.0; // px: mean |error| over the grid, mean reported 1-sigma
	double realized2 = 0.0, predicted2 = 0.0;      // px^2: mean |error|^2, mean trace of the aligned covariance
	// The same over the grid points within 30 px of a corner seen (no extrapolation).
	double coveredRealizedMean = 0.0, coveredReportedMean = 0.0;
	int sets = 0, usable = 0;
};

// Mean |error| and mean reported sigma over the grid points near a corner seen.
void coveredMeans(const CameraModel &truth, const Calibration &calib, const ProjectionUncertainty &u,
		  const std::vector<ViewObservation> &views, const std::vector<cv::Point2d> &at, double *realized,
		  double *reported)
{
	std::vector<cv::Point2d> px, d;
	*realized = *reported = 0.0;
	if (!projectionDifferences(truth, calib.model, u.gridCols, u.gridRows, true, &px, &d, at))
		return;
	int n = 0;
	for (size_t i = 0; i < px.size(); ++i) {
		bool near = false;
		for (const auto &v : views)
			for (const auto &p : v.imagePoints)
				near = near || std::hypot(p.x - px[i].x, p.y - px[i].y) < 30.0;
		const int col = static_cast<int>(std::lround((px[i].x + 0.5) * u.gridCols / truth.imageSize.width - 0.5));
		const int row = static_cast<int>(std::lround((px[i].y + 0.5) * u.gridRows / truth.imageSize.height - 0.5));
		const double sigma = u.grid[row * u.gridCols + col];
		if (!near || !std::isfinite(sigma))
			continue;
		*realized += std::hypot(d[i].x, d[i].y);
		*reported += sigma;
		++n;
	}
	if (n) {
		*realized /= n;
		*reported /= n;
	}
}

Ratios measure(const Case &c, int sets)
{
	Ratios r;
	for (int s = 1; s <= sets; ++s) {
		// A rendered set's corner errors are mostly the rendering's own
		// (the same every noise seed): each pose set is one draw.
		const std::vector<RtCamBoard> poses =
			generatePoses(c.truth.lens(), c.pattern, c.views, c.poseSeed + static_cast<uint32_t>(s));
		const std::vector<ViewObservation> views = renderedViews(c, poses, s);
		CalibratorOptions o;
		o.lens = c.truth.kind;
		CalibrationError err;
		const auto calib = Calibrator(o).calibrate(c.pattern, c.truth.imageSize, views, &err);
		EXPECT_TRUE(calib) << c.name << " set " << s << ": " << err.message;
		if (!calib)
			continue;
		++r.sets;
		r.usable += calib->summary.usable;
		// The model reaches the image's corners: a fold inside the image (the
		// rational model's numerator and denominator sharing a root there)
		// leaves the corners without a ray and their uncertainty unreported.
		const double w = c.truth.imageSize.width - 1.0, h = c.truth.imageSize.height - 1.0;
		for (const cv::Point2d corner : { cv::Point2d(0, 0), cv::Point2d(w, 0), cv::Point2d(0, h), cv::Point2d(w, h) }) {
			cv::Vec3d ray;
			EXPECT_TRUE(calib->model.unprojectRay(corner, &ray, calib->model.validRadius()))
				<< c.name << " set " << s << ": no ray at " << corner.x << ", " << corner.y;
		}
		const ProjectionUncertainty u = projectionUncertainty(*calib);
		const std::vector<cv::Point2d> at = alignmentPixels(*calib);
		double realizedMean = 0.0;
		const double realized2 = meanSquaredDiff(c.truth, calib->model, at, &realizedMean);
		const std::vector<double> lin = linearPrediction(*calib);
		double predicted2 = 0.0;
		for (double l : lin)
			predicted2 += l / lin.size();
		std::printf("%-8s set %d: %zu views, rms %.4f px; reported mean %.4f worst %.4f px; model error mean %.4f "
			    "rms %.4f px (predicted rms %.4f)\n",
			    c.name, s, views.size(), calib->rms, u.meanPx, u.worstPx, realizedMean, std::sqrt(realized2),
			    std::sqrt(predicted2));
		double coveredRealized, coveredReported;
		coveredMeans(c.truth, *calib, u, views, at, &coveredRealized, &coveredReported);
		std::printf("%-8s set %d: where the boards were, model error mean %.4f px, reported mean %.4f px\n", c.name,
			    s, coveredRealized, coveredReported);
		r.coveredRealizedMean += coveredRealized;
		r.coveredReportedMean += coveredReported;
		r.realizedMean += realizedMean;
		r.reportedMean += u.meanPx;
		r.realized2 += realized2;
		r.predicted2 += predicted2;
	}
	return r;
}

} // namespace

// The model error against the truth, over the uncertainty's 16x12 grid after
// the rotation fitted where the boards were, against the reported 1-sigma:
// mean over mean, and the expected squared error (the trace of the aligned
// covariance at each point), over six pose sets of each lens.
TEST(UncertaintyCalibration, ReportedUncertaintyPredictsTheModelError)
{
	for (const Case &c : cases()) {
		SCOPED_TRACE(c.name);
		const Ratios r = measure(c, 6);
		ASSERT_EQ(r.sets, 6);
		EXPECT_EQ(r.usable, 6);
		const double meanRatio = r.realizedMean / r.reportedMean;
		const double rmsRatio = std::sqrt(r.realized2 / r.predicted2);
		std::printf("%-8s: model error / reported uncertainty, mean %.2f, rms %.2f; where the boards were, mean %.2f\n",
			    c.name, meanRatio, rmsRatio, r.coveredRealizedMean / r.coveredReportedMean);
		EXPECT_GE(meanRatio, 0.5);
		EXPECT_LE(meanRatio, 2.0);
		EXPECT_GE(rmsRatio, 0.5);
		EXPECT_LE(rmsRatio, 2.0);
	}
}
