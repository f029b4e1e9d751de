#include "calibrator.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <memory>
#include <numbers>
#include <unordered_map>

#include <ceres/ceres.h>
#include <ceres/rotation.h>
#include <opencv2/calib3d.hpp>

#include "homography.h"
#include "intrinsics_covariance.h"
#include "reprojection_cost.h"
#include "zhang.h"

namespace calibd {

namespace {

using Pose = std::array<double, 6>; // angle-axis (3), t (3)
using Intrinsics = std::array<double, CameraModel::kIntrinsicCount>;
using Corner = ReprojectionCost::Corner;

// The corners of one view that take part in the fit.
struct ViewData {
	std::string name;
	int index = 0;               // position in the caller's views
	std::vector<Corner> corners; // inliers
	std::vector<int> cornerIds;  // k of each inlier
};

// Stops the solve when another thread sets the flag.
class CancelCallback : public ceres::IterationCallback {
public:
	explicit CancelCallback(const std::atomic<bool> *cancel)
		: cancel_(cancel)
	{
	}
	ceres::CallbackReturnType operator()(const ceres::IterationSummary &) override
	{
		if (cancel_ && cancel_->load(std::memory_order_relaxed))
			return ceres::SOLVER_ABORT;
		return ceres::SOLVER_CONTINUE;
	}

private:
	const std::atomic<bool> *cancel_;
};

bool finite(const double *p, size_t n)
{
	for (size_t i = 0; i < n; ++i)
		if (!std::isfinite(p[i]))
			return false;
	return true;
}

std::vector<int> fixedIndices(const CalibratorOptions &o)
{
	std::vector<int> idx;
	if (o.fixSkew)
		idx.push_back(CameraModel::Skew);
	if (o.fixTangential) {
		idx.push_back(CameraModel::P1);
		idx.push_back(CameraModel::P2);
	}
	if (o.fixK3)
		idx.push_back(CameraModel::K3);
	return idx;
}

Pose toPose(const BoardPose &p)
{
	return { p.rvec[0], p.rvec[1], p.rvec[2], p.tvec[0], p.tvec[1], p.tvec[2] };
}

BoardPose toBoardPose(const Pose &p)
{
	return { { p[0], p[1], p[2] }, { p[3], p[4], p[5] } };
}

// True when every corner of the board lies in front of the camera: the test
// of ReprojectionCost, with its arithmetic (one rotation matrix per view).
bool inFront(const Pose &pose, const std::vector<Corner> &corners)
{
	if (!finite(pose.data(), pose.size()))
		return false;
	double R[9];
	ceres::AngleAxisToRotationMatrix(pose.data(), R);
	for (const Corner &c : corners)
		if (!(R[2] * c.X + R[5] * c.Y + pose[5] > 1e-9))
			return false;
	return true;
}

// Pose of a view from its homography to normalized coordinates, undistorting
// the corners with a known model (warm start).
std::optional<Pose> poseWithModel(const CameraModel &model, const ViewData &v)
{
	std::vector<cv::Point2d> board, norm;
	for (const Corner &c : v.corners) {
		cv::Point2d xy;
		if (!model.undistort({ c.u, c.v }, &xy))
			continue;
		board.emplace_back(c.X, c.Y);
		norm.push_back(xy);
	}
	auto H = estimateHomography(board, norm);
	if (!H)
		return std::nullopt;
	const Pose pose = toPose(poseFromHomography(cv::Matx33d::eye(), *H));
	if (!inFront(pose, v.corners))
		return std::nullopt;
	return pose;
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

struct SolveResult {
	ceres::Solver::Summary summary;
	bool cancelled = false;
};

// One Ceres refinement of eq. 10 over all views; intr and poses are updated in place.
SolveResult refine(const CalibratorOptions &opt, const std::vector<ViewData> &views,
		   const std::vector<std::unique_ptr<ceres::CostFunction>> &costs, Intrinsics *intr,
		   std::vector<Pose> *poses, const std::atomic<bool> *cancel)
{
	ceres::Problem::Options po;
	po.cost_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
	po.manifold_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
	ceres::Problem problem(po);

	problem.AddParameterBlock(intr->data(), CameraModel::kIntrinsicCount);
	const std::vector<int> fixed = fixedIndices(opt);
	std::unique_ptr<ceres::SubsetManifold> manifold;
	if (!fixed.empty()) {
		manifold = std::make_unique<ceres::SubsetManifold>(CameraModel::kIntrinsicCount, fixed);
		problem.SetManifold(intr->data(), manifold.get());
	}

	auto ordering = std::make_shared<ceres::ParameterBlockOrdering>();
	for (size_t i = 0; i < views.size(); ++i) {
		problem.AddResidualBlock(costs[i].get(), nullptr, intr->data(), (*poses)[i].data());
		ordering->AddElementToGroup((*poses)[i].data(), 0); // eliminated (Schur)
	}
	ordering->AddElementToGroup(intr->data(), 1);

	CancelCallback callback(cancel);
	ceres::Solver::Options so;
	so.linear_solver_type = ceres::DENSE_SCHUR;
	so.linear_solver_ordering = ordering;
	so.num_threads = opt.numThreads;
	so.max_num_iterations = opt.maxIterations;
	so.minimizer_progress_to_stdout = false;
	so.logging_type = ceres::SILENT;
	// Levenberg-Marquardt's first damping is 1 / radius of the Jacobi-scaled
	// normal equations. Ceres' default radius (1e4) is made for starts far
	// from the optimum; from a warm start or the closed form it holds back the
	// weakly determined directions (k2, k3), which then converge linearly over
	// several extra iterations. 1e-6 damping takes near Gauss-Newton steps from
	// the first iteration (3 instead of 6 iterations for a re-solve after one
	// new view); a step that fails still shrinks the region as usual.
	so.initial_trust_region_radius = 1e6;
	// Tight enough that the result matches a fully converged solver to far
	// below its uncertainty, loose enough to stop once steps are in the noise.
	// Ceres stops when a candidate step would change the cost by less than
	// function_tolerance and does not take that step; with near Gauss-Newton
	// steps the discarded one is the largest part of what is left, so the
	// tolerance is 1e-11 rather than 1e-10. (Over noise levels of 0.1 to 1.5 px
	// and 4 to 40 views this stays within 2e-4 standard deviations of a fully
	// converged solve.)
	so.function_tolerance = 1e-11;
	so.gradient_tolerance = 1e-10;
	so.parameter_tolerance = 1e-8;
	so.callbacks.push_back(&callback);

	SolveResult r;
	ceres::Solve(so, &problem, &r.summary);
	r.cancelled = r.summary.termination_type == ceres::USER_FAILURE || (cancel && cancel->load());
	return r;
}

// Residuals of one view at the current parameters (2 per corner).
std::vector<double> viewResiduals(const ceres::CostFunction &cost, const Intrinsics &intr, const Pose &pose,
				  bool *ok)
{
	std::vector<double> r(cost.num_residuals());
	const double *params[2] = { intr.data(), pose.data() };
	*ok = cost.Evaluate(params, r.data(), nullptr) && finite(r.data(), r.size());
	return r;
}

std::optional<Calibration> failWith(CalibrationError *error, CalibrationError::Code code, const std::string &msg)
{
	if (error) {
		error->code = code;
		error->message = msg;
	}
	return std::nullopt;
}

bool validPattern(const PatternSpec &p)
{
	return p.cols >= 2 && p.rows >= 2 && p.cornerCount() >= 4 && std::isfinite(p.squareSize) &&
	       p.squareSize > 0.0;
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
	auto fail = [&](const std::string &why) {
		if (error)
			*error = why;
		return false;
	};
	if (maxIterations < 1 || maxIterations > 10000)
		return fail("maxIterations must be between 1 and 10000");
	if (numThreads < 1 || numThreads > 256)
		return fail("numThreads must be between 1 and 256");
	if (!std::isfinite(outlierSigma) || outlierSigma < 0.0 || (outlierSigma > 0.0 && outlierSigma < 1.0))
		return fail("outlierSigma must be 0 (off) or >= 1");
	if (minViews < 2 || minViews > 100000)
		return fail("minViews must be between 2 and 100000");
	if (!fixSkew && minViews < 3)
		return fail("with a free skew the closed form needs minViews >= 3");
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
	using Code = CalibrationError::Code;
	const auto t0 = std::chrono::steady_clock::now();
	if (error)
		*error = {};

	std::string why;
	if (!options_.isValid(&why))
		return failWith(error, Code::BadInput, "calibrator options: " + why);
	if (!validPattern(pattern))
		return failWith(error, Code::BadInput, "pattern '" + pattern.toString() + "' is not a valid board");
	if (imageSize.width <= 0 || imageSize.height <= 0)
		return failWith(error, Code::BadInput, "image size must be positive");
	const int minViews = std::max(options_.minViews, options_.fixSkew ? 2 : 3);
	if (static_cast<int>(views.size()) < minViews)
		return failWith(error, Code::TooFewViews,
				"need at least " + std::to_string(minViews) + " views, got " +
					std::to_string(views.size()));

	// Validate every corner before anything reaches the solver.
	const std::vector<cv::Point3d> boardPts = pattern.boardPoints();
	const double w = imageSize.width, h = imageSize.height;
	std::vector<ViewData> data(views.size());
	for (size_t i = 0; i < views.size(); ++i) {
		const ViewObservation &v = views[i];
		const std::string label = "view " + std::to_string(i) + (v.name.empty() ? "" : " (" + v.name + ")");
		if (static_cast<int>(v.imagePoints.size()) != pattern.cornerCount())
			return failWith(error, Code::BadInput,
					label + " has " + std::to_string(v.imagePoints.size()) + " corners, the pattern " +
						std::to_string(pattern.cornerCount()));
		data[i].name = v.name;
		data[i].index = static_cast<int>(i);
		for (int k = 0; k < pattern.cornerCount(); ++k) {
			const cv::Point2f &p = v.imagePoints[k];
			if (!std::isfinite(p.x) || !std::isfinite(p.y))
				return failWith(error, Code::BadInput, label + " has a non-finite corner");
			if (p.x < -w || p.x > 2.0 * w || p.y < -h || p.y > 2.0 * h)
				return failWith(error, Code::BadInput, label + " has a corner far outside the image");
			data[i].corners.push_back({ boardPts[k].x, boardPts[k].y, p.x, p.y });
			data[i].cornerIds.push_back(k);
		}
	}
	if (cancel && cancel->load())
		return failWith(error, Code::Cancelled, "cancelled before the solve");

	// Starting point: the previous result of this camera, or the closed form.
	Intrinsics intr{};
	std::vector<Pose> poses(data.size());
	const std::vector<int> fixed = fixedIndices(options_);
	bool warm = false;
	if (warmStart) {
		const CameraModel &m = warmStart->model;
		warm = finite(m.params.data(), m.params.size()) && m.fx() > 0.0 && m.fy() > 0.0 &&
		       warmStart->pattern.cols == pattern.cols && warmStart->pattern.rows == pattern.rows &&
		       warmStart->pattern.squareSize == pattern.squareSize && m.imageSize == imageSize;
	}
	if (warm) {
		CameraModel m = warmStart->model;
		for (int f : fixed)
			m.params[f] = 0.0;
		intr = m.params;
		std::unordered_map<std::string, size_t> previous;
		for (size_t i = 0; i < warmStart->viewNames.size() && i < warmStart->poses.size(); ++i)
			previous.emplace(warmStart->viewNames[i], i);
		for (size_t i = 0; i < data.size() && warm; ++i) {
			auto it = data[i].name.empty() ? previous.end() : previous.find(data[i].name);
			if (it != previous.end()) {
				const Pose p = toPose(warmStart->poses[it->second]);
				if (inFront(p, data[i].corners)) {
					poses[i] = p;
					continue;
				}
			}
			auto p = poseWithModel(m, data[i]);
			if (!p)
				warm = false; // fall back to a cold start
			else
				poses[i] = *p;
		}
	}
	if (!warm) {
		intr = {};
		std::vector<cv::Matx33d> Hs;
		std::vector<cv::Point2d> board;
		for (const auto &p : boardPts)
			board.emplace_back(p.x, p.y);
		for (const ViewData &v : data) {
			std::vector<cv::Point2d> img;
			for (const Corner &c : v.corners)
				img.emplace_back(c.u, c.v);
			auto H = estimateHomography(board, img);
			if (!H)
				return failWith(error, Code::Degenerate,
						"degenerate: view " + std::to_string(v.index) + " (" + v.name +
							"): no homography (corners collinear or coincident)");
			Hs.push_back(*H);
		}
		std::string zerr;
		auto K = zhangIntrinsics(Hs, options_.fixSkew, &zerr);
		if (!K)
			return failWith(error, Code::Degenerate, zerr);
		const CameraModel m = CameraModel::fromOpenCv(*K, { 0, 0, 0, 0, 0 }, imageSize);
		intr = m.params;
		for (int f : fixed)
			intr[f] = 0.0;
		for (size_t i = 0; i < data.size(); ++i) {
			poses[i] = toPose(poseFromHomography(*K, Hs[i]));
			if (!inFront(poses[i], data[i].corners))
				return failWith(error, Code::Degenerate,
						"degenerate: view " + std::to_string(i) + " (" + data[i].name +
							"): closed-form pose puts the board behind the camera");
		}
	}

	// Refinement, then the optional outlier pass.
	auto buildCosts = [&]() {
		std::vector<std::unique_ptr<ceres::CostFunction>> costs;
		for (const ViewData &v : data)
			costs.push_back(ReprojectionCost::create(v.corners));
		return costs;
	};
	std::vector<std::unique_ptr<ceres::CostFunction>> costs = buildCosts();
	SolveResult sr = refine(options_, data, costs, &intr, &poses, cancel);
	if (sr.cancelled)
		return failWith(error, Code::Cancelled, "cancelled");
	const double initialCost = sr.summary.initial_cost;
	int iterations = sr.summary.num_successful_steps + sr.summary.num_unsuccessful_steps;
	if (sr.summary.termination_type == ceres::FAILURE || !finite(intr.data(), intr.size()))
		return failWith(error, Code::SolveFailed, "solver failed: " + sr.summary.message);

	int outliersDropped = 0;
	if (options_.outlierSigma > 0.0) {
		double sum = 0.0;
		int n = 0;
		std::vector<std::vector<double>> res(data.size());
		for (size_t i = 0; i < data.size(); ++i) {
			bool ok = false;
			res[i] = viewResiduals(*costs[i], intr, poses[i], &ok);
			if (!ok)
				return failWith(error, Code::SolveFailed, "non-finite residuals after the solve");
			for (double r : res[i])
				sum += r * r;
			n += static_cast<int>(data[i].corners.size());
		}
		const double threshold = options_.outlierSigma * std::sqrt(sum / n);
		std::vector<ViewData> kept;
		std::vector<Pose> keptPoses;
		for (size_t i = 0; i < data.size(); ++i) {
			ViewData v;
			v.name = data[i].name;
			v.index = data[i].index;
			for (size_t k = 0; k < data[i].corners.size(); ++k) {
				if (std::hypot(res[i][2 * k], res[i][2 * k + 1]) <= threshold) {
					v.corners.push_back(data[i].corners[k]);
					v.cornerIds.push_back(data[i].cornerIds[k]);
				}
			}
			outliersDropped += static_cast<int>(data[i].corners.size() - v.corners.size());
			// A view needs enough corners to keep its own pose well determined.
			if (v.corners.size() >= 6) {
				kept.push_back(std::move(v));
				keptPoses.push_back(poses[i]);
			} else {
				outliersDropped += static_cast<int>(v.corners.size());
			}
		}
		if (outliersDropped > 0) {
			if (static_cast<int>(kept.size()) < minViews)
				return failWith(error, Code::Degenerate,
						"degenerate: the outlier pass left " + std::to_string(kept.size()) + " views");
			data = std::move(kept);
			poses = std::move(keptPoses);
			costs = buildCosts();
			sr = refine(options_, data, costs, &intr, &poses, cancel);
			if (sr.cancelled)
				return failWith(error, Code::Cancelled, "cancelled");
			iterations += sr.summary.num_successful_steps + sr.summary.num_unsuccessful_steps;
			if (sr.summary.termination_type == ceres::FAILURE || !finite(intr.data(), intr.size()))
				return failWith(error, Code::SolveFailed, "solver failed: " + sr.summary.message);
		}
	}

	// Boards parallel to each other (in particular all parallel to the image
	// plane) leave the focal length and principal point undetermined, even
	// when distortion makes the closed form look solvable.
	if (maxNormalAngleDeg(poses) < kMinNormalSpreadDeg)
		return failWith(error, Code::Degenerate,
				"degenerate: all boards are (nearly) parallel to each other (normals within " +
					std::to_string(kMinNormalSpreadDeg) + " degrees); tilt the board between views");

	// Result and statistics.
	Calibration calib;
	calib.model.params = intr;
	calib.model.imageSize = imageSize;
	calib.pattern = pattern;
	calib.outliersDropped = outliersDropped;
	double sumSq = 0.0;
	int corners = 0;
	bool posesOk = true;
	for (size_t i = 0; i < data.size(); ++i) {
		bool ok = false;
		const std::vector<double> r = viewResiduals(*costs[i], intr, poses[i], &ok);
		if (!ok)
			return failWith(error, Code::SolveFailed, "non-finite residuals after the solve");
		double s = 0.0;
		for (double x : r)
			s += x * x;
		sumSq += s;
		corners += static_cast<int>(data[i].corners.size());
		calib.perViewRms.push_back(std::sqrt(s / data[i].corners.size()));
		calib.viewNames.push_back(data[i].name);
		calib.poses.push_back(toBoardPose(poses[i]));
		posesOk = posesOk && inFront(poses[i], data[i].corners);
	}
	calib.cornersUsed = corners;
	calib.rms = std::sqrt(sumSq / corners);

	calib.stddev.fill(0.0);
	calib.covariance.assign(CameraModel::kIntrinsicCount * CameraModel::kIntrinsicCount, 0.0);
	bool covarianceOk = true;
	if (options_.computeCovariance) {
		std::vector<bool> isFree(CameraModel::kIntrinsicCount, true);
		for (int f : fixed)
			isFree[f] = false;
		std::vector<const ceres::CostFunction *> cf;
		for (const auto &c : costs)
			cf.push_back(c.get());
		const CovarianceResult cov = intrinsicsCovariance(cf, intr, poses, isFree, sumSq);
		covarianceOk = cov.ok;
		calib.covariance = cov.covariance;
		calib.stddev = cov.stddev;
		if (!cov.ok)
			why = cov.message;
	}

	SolverSummary &sum = calib.summary;
	sum.run = true;
	sum.converged = sr.summary.termination_type == ceres::CONVERGENCE;
	sum.iterations = iterations;
	sum.initialCost = initialCost;
	sum.finalCost = sr.summary.final_cost;
	sum.warmStarted = warm;
	sum.termination = ceres::TerminationTypeToString(sr.summary.termination_type);

	std::string unusable;
	const CameraModel &m = calib.model;
	if (!finite(intr.data(), intr.size()))
		unusable = "non-finite parameters";
	else if (!(m.fx() > 0.0) || !(m.fy() > 0.0))
		unusable = "non-positive focal length";
	else if (m.cx() < 0.0 || m.cx() > w - 1.0 || m.cy() < 0.0 || m.cy() > h - 1.0)
		unusable = "principal point outside the image";
	else if (!std::isfinite(calib.rms))
		unusable = "non-finite RMS";
	else if (!posesOk)
		unusable = "a board pose lies behind the camera";
	else if (!covarianceOk)
		unusable = "covariance: " + why;
	sum.usable = sum.converged && unusable.empty();
	if (!unusable.empty())
		sum.termination += "; unusable: " + unusable;
	else if (!sum.converged)
		sum.termination += "; unusable: " + sr.summary.message;

	calib.provenance["solver"] = std::string("ceres ") + ceres::LinearSolverTypeToString(ceres::DENSE_SCHUR) +
				     (warm ? ", warm start" : ", closed-form start");
	sum.timeMs = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
	return calib;
}

} // namespace calibd
