// The calibrator: checks what it is given, runs a fit (calibrator_fit.h:
// start, refinements, outlier pass) and fills the calibration from it.
#include "calibrator.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <numbers>

#include <ceres/ceres.h>
#include <opencv2/calib3d.hpp>

#include "calibrator_fit.h"
#include "intrinsics_covariance.h"
#include "option_error.h"

namespace calibd {

using namespace calibrator_fit;

namespace {

std::optional<Calibration> failWith(CalibrationError *error, const CalibrationError &why)
{
	if (error)
		*error = why;
	return std::nullopt;
}

bool validPattern(const PatternSpec &p)
{
	return p.cols >= 2 && p.rows >= 2 && p.cornerCount() >= 4 && std::isfinite(p.squareSize) &&
	       p.squareSize > 0.0;
}

// The options, the pattern, the image size and the number of views.
Failure checkSetup(const CalibratorOptions &o, const PatternSpec &pattern, cv::Size imageSize, size_t viewCount)
{
	std::string optionsError;
	if (!o.isValid(&optionsError))
		return failure(Code::BadInput, "calibrator options: " + optionsError);
	if (!validPattern(pattern))
		return failure(Code::BadInput, "pattern '" + pattern.toString() + "' is not a valid board");
	if (imageSize.width <= 0 || imageSize.height <= 0)
		return failure(Code::BadInput, "image size must be positive");
	const int minViews = minViewCount(o);
	if (static_cast<int>(viewCount) < minViews)
		return failure(Code::TooFewViews, "need at least " + std::to_string(minViews) + " views, got " +
							  std::to_string(viewCount));
	// Each view brings 2 residuals per corner and costs its 6 pose parameters;
	// the views together must bring more than the lens' intrinsics.
	const int perView = 2 * pattern.cornerCount() - 6;
	const int lensViews = freeCount(o) / perView + 1;
	if (static_cast<int>(viewCount) < lensViews)
		return failure(Code::TooFewViews, std::string(lensKindName(o.lens)) + " has " +
							  std::to_string(freeCount(o)) + " free intrinsics: " +
							  pattern.toString() + " boards need at least " +
							  std::to_string(lensViews) + " views for them, got " +
							  std::to_string(viewCount));
	return std::nullopt;
}

// Every corner, checked before anything reaches the solver.
Failure collectCorners(const PatternSpec &pattern, cv::Size imageSize, const std::vector<ViewObservation> &views,
		       std::vector<ViewData> *out)
{
	const std::vector<cv::Point3d> boardPts = pattern.boardPoints();
	const double w = imageSize.width, h = imageSize.height;
	out->assign(views.size(), {});
	for (size_t i = 0; i < views.size(); ++i) {
		const ViewObservation &v = views[i];
		const std::string label = "view " + std::to_string(i) + (v.name.empty() ? "" : " (" + v.name + ")");
		std::string idsError;
		if (!pattern.validCornerIds(v.ids, v.imagePoints.size(), &idsError))
			return failure(Code::BadInput, label + ": " + idsError);
		const size_t minCorners = std::min<size_t>(kMinCornersPerView, pattern.cornerCount());
		if (v.imagePoints.size() < minCorners)
			return failure(Code::BadInput, label + " has " + std::to_string(v.imagePoints.size()) +
							       " corners, a view needs at least " + std::to_string(minCorners));
		ViewData &d = (*out)[i];
		d.name = v.name;
		d.index = static_cast<int>(i);
		for (size_t c = 0; c < v.imagePoints.size(); ++c) {
			const int k = v.ids.empty() ? static_cast<int>(c) : v.ids[c];
			const cv::Point2f &p = v.imagePoints[c];
			if (!std::isfinite(p.x) || !std::isfinite(p.y))
				return failure(Code::BadInput, label + " has a non-finite corner");
			if (p.x < -w || p.x > 2.0 * w || p.y < -h || p.y > 2.0 * h)
				return failure(Code::BadInput, label + " has a corner far outside the image");
			d.corners.push_back({ boardPts[k].x, boardPts[k].y, p.x, p.y });
			d.cornerIds.push_back(k);
		}
		if (v.cornerCovariance.size() == v.imagePoints.size())
			d.covariance = v.cornerCovariance;
	}
	return std::nullopt;
}

// Partial views: the corners of all views together (2 residuals each, 6 pose
// parameters per view) must be more than the lens' intrinsics.
Failure checkResidualCount(const CalibratorOptions &o, const std::vector<ViewData> &views)
{
	long residuals = 0;
	for (const ViewData &v : views)
		residuals += 2 * static_cast<long>(v.corners.size()) - 6;
	if (residuals > freeCount(o))
		return std::nullopt;
	return failure(Code::TooFewViews, "the views' " + std::to_string(residuals) +
						  " residuals beyond their poses do not determine the " +
						  std::to_string(freeCount(o)) + " free intrinsics; more views are needed");
}

constexpr double kMinNormalSpreadDeg = 2.0;

// Largest angle between the board normals of any two views, degrees.
double maxNormalAngleDeg(const std::vector<Pose> &poses)
{
	std::vector<cv::Vec3d> normals;
	for (const Pose &p : poses) {
		cv::Matx33d R;
		cv::Rodrigues(cv::Vec3d(p[0], p[1], p[2]), R);
		normals.emplace_back(R(0, 2), R(1, 2), R(2, 2));
	}
	double minCos = 1.0;
	for (size_t i = 0; i < normals.size(); ++i)
		for (size_t j = i + 1; j < normals.size(); ++j)
			minCos = std::min(minCos, normals[i].dot(normals[j]));
	return std::acos(std::clamp(minCos, -1.0, 1.0)) * 180.0 / std::numbers::pi;
}

// Boards parallel to each other (in particular all parallel to the image
// plane) leave the focal length and principal point undetermined, even when
// distortion makes the closed form look solvable.
Failure checkPoseSpread(const Fit &fit)
{
	if (maxNormalAngleDeg(fit.poses) >= kMinNormalSpreadDeg)
		return std::nullopt;
	return failure(Code::Degenerate, "degenerate: all boards are (nearly) parallel to each other (normals within " +
						 std::to_string(kMinNormalSpreadDeg) +
						 " degrees); tilt the board between views");
}

// The model, the per-view RMS and poses, and the RMS over the corners kept.
// *sumSq gets the sum of squared residuals, *posesOk whether every board is
// in front of the camera.
Failure fillStatistics(const Fit &fit, Calibration *calib, double *sumSq, bool *posesOk)
{
	*sumSq = 0.0;
	*posesOk = true;
	int corners = 0;
	calib->model.kind = fit.kind;
	calib->model.params = fit.intr;
	for (size_t i = 0; i < fit.views.size(); ++i) {
		bool ok = false;
		const std::vector<double> r = viewResiduals(*fit.costs[i], fit.intr, fit.poses[i], &ok);
		if (!ok)
			return failure(Code::SolveFailed, "non-finite residuals after the solve");
		double s = 0.0;
		for (double x : r)
			s += x * x;
		*sumSq += s;
		corners += static_cast<int>(fit.views[i].corners.size());
		calib->perViewRms.push_back(std::sqrt(s / fit.views[i].corners.size()));
		calib->viewNames.push_back(fit.views[i].name);
		calib->poses.push_back(toBoardPose(fit.poses[i]));
		*posesOk = *posesOk && poseUsable(fit.kind, fit.poses[i], fit.views[i].corners);
	}
	calib->cornersUsed = corners;
	calib->rms = std::sqrt(*sumSq / corners);
	return std::nullopt;
}

// What the outlier pass left out and the start could not pose, in the result's terms.
void reportOutliers(const Fit &fit, const Dropped &dropped, const std::vector<ViewObservation> &views,
		    Calibration *calib)
{
	calib->outlierThresholdPx = dropped.thresholdPx;
	calib->outliersDropped = 0;
	for (size_t i = 0; i < views.size(); ++i) {
		if (dropped.whole[i]) {
			calib->droppedViews.push_back(views[i].name);
			calib->outliersDropped += static_cast<int>(views[i].imagePoints.size());
		} else {
			calib->outliersDropped += static_cast<int>(dropped.corners[i].size());
		}
	}
	for (const ViewData &v : fit.views)
		calib->perViewDroppedCorners.push_back(dropped.corners[v.index]);
	for (const ViewData &v : fit.aside)
		calib->unposedViews.push_back(v.name);
}

// Standard deviations and covariance of the intrinsics (zeros when not asked
// for). Returns why the covariance could not be computed, empty when it was.
std::string fillCovariance(const CalibratorOptions &o, const Fit &fit, double sumSq, Calibration *calib)
{
	calib->stddev.fill(0.0);
	calib->noiseVariance = 0.0;
	calib->covariance.assign(CameraModel::kIntrinsicCount * CameraModel::kIntrinsicCount, 0.0);
	if (!o.computeCovariance)
		return {};
	std::vector<bool> isFree(CameraModel::kIntrinsicCount, true);
	for (int f : fixedIndices(o))
		isFree[f] = false;
	for (int f : fit.held)
		isFree[f] = false;
	std::vector<const ceres::CostFunction *> cf;
	for (const auto &c : fit.costs)
		cf.push_back(c.get());
	const CovarianceResult cov = intrinsicsCovariance(cf, fit.intr, fit.poses, isFree, sumSq);
	calib->covariance = cov.covariance;
	calib->stddev = cov.stddev;
	calib->noiseVariance = cov.ok ? cov.noiseVariance : 0.0;
	return cov.ok ? std::string() : cov.message;
}

// Why the result must not be used, empty when it may.
std::string unusableReason(const Calibration &calib, bool posesOk, const std::string &covarianceError)
{
	const CameraModel &m = calib.model;
	const double w = m.imageSize.width, h = m.imageSize.height;
	if (!finite(m.params.data(), m.params.size()))
		return "non-finite parameters";
	if (!(m.fx() > 0.0) || !(m.fy() > 0.0))
		return "non-positive focal length";
	if (m.cx() < 0.0 || m.cx() > w - 1.0 || m.cy() < 0.0 || m.cy() > h - 1.0)
		return "principal point outside the image";
	if (!std::isfinite(calib.rms))
		return "non-finite RMS";
	if (!posesOk)
		return "a board pose lies behind the camera";
	if (!covarianceError.empty())
		return "covariance: " + covarianceError;
	return {};
}

// The solver summary and the verdict: converged is not the same as usable.
void fillSummary(const Fit &fit, const std::string &unusable, Calibration *calib)
{
	SolverSummary &sum = calib->summary;
	sum.run = true;
	sum.converged = fit.last.termination_type == ceres::CONVERGENCE;
	sum.iterations = fit.iterations;
	sum.initialCost = fit.initialCost;
	sum.finalCost = fit.last.final_cost;
	sum.warmStarted = fit.warm;
	sum.termination = ceres::TerminationTypeToString(fit.last.termination_type);
	sum.usable = sum.converged && unusable.empty();
	if (!unusable.empty())
		sum.termination += "; unusable: " + unusable;
	else if (!sum.converged)
		sum.termination += "; unusable: " + fit.last.message;
	calib->provenance["solver"] = std::string("ceres ") + ceres::LinearSolverTypeToString(ceres::DENSE_SCHUR) +
				      (fit.warm ? ", warm start" : ", closed-form start");
	if (fit.cornerFloor > 0.0)
		calib->provenance["corner_weights"] = "corners placed worse than " +
						      std::to_string(std::sqrt(fit.cornerFloor)).substr(0, 6) +
						      " px per axis weighed by their measured covariances";
}

} // namespace

const char *calibrationErrorCodeName(CalibrationError::Code c)
{
	switch (c) {
	case CalibrationError::Code::None: return "none";
	case CalibrationError::Code::BadInput: return "bad-input";
	case CalibrationError::Code::TooFewViews: return "too-few-views";
	case CalibrationError::Code::Degenerate: return "degenerate";
	case CalibrationError::Code::SolveFailed: return "solve-failed";
	case CalibrationError::Code::Cancelled: return "cancelled";
	}
	return "unknown";
}

bool CalibratorOptions::isValid(std::string *error) const
{
	if (maxIterations < 1 || maxIterations > 10000)
		return optionError(error, "solver.max_iterations", "must be between 1 and 10000");
	if (numThreads < 1 || numThreads > 256)
		return optionError(error, "solver.threads", "must be between 1 and 256");
	if (!std::isfinite(outlierSigma) || outlierSigma < 0.0 || (outlierSigma > 0.0 && outlierSigma < 1.0))
		return optionError(error, "solver.outlier_sigma", "must be 0 (off) or >= 1");
	if (!std::isfinite(outlierMinPx) || outlierMinPx < 0.0 || outlierMinPx > 1000.0)
		return optionError(error, "solver.outlier_min_px", "must be between 0 and 1000");
	if (minViews < 2 || minViews > 100000)
		return optionError(error, "solver.min_views", "must be between 2 and 100000");
	if (!std::isfinite(functionTolerance) || functionTolerance < 0.0 || functionTolerance >= 1e-2)
		return optionError(error, "solver.function_tolerance", "must be 0 (the solver's own) or in (0, 0.01)");
	if (!fixSkew && minViews < 3)
		return optionError(error, "solver.min_views", "must be at least 3 with a free skew (solver.fix_skew: false)");
	return true;
}

Calibrator::Calibrator(CalibratorOptions options)
	: options_(std::move(options))
{
}

std::optional<Calibration> Calibrator::calibrate(const PatternSpec &pattern, cv::Size imageSize,
						 const std::vector<ViewObservation> &views,
						 CalibrationError *error, const Calibration *warmStart,
						 const std::atomic<bool> *cancel) const
{
	const auto t0 = std::chrono::steady_clock::now();
	if (error)
		*error = {};

	Fit fit;
	fit.kind = options_.lens;
	fit.imageSize = imageSize;
	if (auto f = checkSetup(options_, pattern, imageSize, views.size()))
		return failWith(error, *f);
	if (auto f = collectCorners(pattern, imageSize, views, &fit.views))
		return failWith(error, *f);
	if (auto f = checkResidualCount(options_, fit.views))
		return failWith(error, *f);
	if (cancel && cancel->load())
		return failWith(error, failure(Code::Cancelled, "cancelled before the solve"));

	fit.warm = warmStart && startFromPrevious(*warmStart, options_, pattern, imageSize, &fit);
	if (!fit.warm) {
		if (auto f = coldStart(options_, imageSize, cancel, &fit))
			return failWith(error, *f);
	}
	if (auto f = refineFit(options_, cancel, &fit))
		return failWith(error, *f);
	if (auto f = weighCorners(options_, cancel, &fit))
		return failWith(error, *f);
	Dropped dropped(views.size());
	if (options_.outlierSigma > 0.0)
		if (auto f = outlierPass(options_, cancel, &fit, &dropped))
			return failWith(error, *f);
	if (auto f = keepFoldOutsideImage(options_, cancel, &fit))
		return failWith(error, *f);
	if (auto f = checkPoseSpread(fit))
		return failWith(error, *f);

	Calibration calib;
	calib.model.imageSize = imageSize;
	calib.pattern = pattern;
	double sumSq = 0.0;
	bool posesOk = true;
	if (auto f = fillStatistics(fit, &calib, &sumSq, &posesOk))
		return failWith(error, *f);
	reportOutliers(fit, dropped, views, &calib);
	const std::string covarianceError = fillCovariance(options_, fit, sumSq, &calib);
	fillSummary(fit, unusableReason(calib, posesOk, covarianceError), &calib);
	calib.summary.timeMs =
		std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
	return calib;
}

} // namespace calibd
