#include "calibrator.h"

#include <algorithm>
#include <chrono>
#include <iterator>
#include <limits>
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

// A view needs this many corners to keep its own pose well determined (and a
// boards of 4-5 corners are whole views: they keep all of theirs).
constexpr size_t kMinCornersPerView = 6;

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

// The parameters held constant: those the options fix and those the lens kind
// does not use (the tangential terms and k3 exist in the OpenCV kinds only).
std::vector<int> fixedIndices(const CalibratorOptions &o)
{
	std::vector<int> idx;
	if (o.fixSkew)
		idx.push_back(CameraModel::Skew);
	const bool brown = o.lens != LensKind::Fisheye;
	if (brown && o.fixTangential) {
		idx.push_back(CameraModel::P1);
		idx.push_back(CameraModel::P2);
	}
	if (brown && o.fixK3)
		idx.push_back(CameraModel::K3);
	for (int i = CameraModel::kDistortion + lensDistortionCount(o.lens); i < CameraModel::kIntrinsicCount; ++i)
		idx.push_back(i);
	return idx;
}

// The number of intrinsics a solve with these options estimates.
int freeCount(const CalibratorOptions &o)
{
	return CameraModel::kIntrinsicCount - static_cast<int>(fixedIndices(o).size());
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
std::optional<Pose> poseWithModel(const CameraModel &model, const ViewData &v, double validRadius = -1.0)
{
	if (validRadius < 0.0)
		validRadius = model.validRadius();
	std::vector<cv::Point2d> board, norm;
	for (const Corner &c : v.corners) {
		cv::Point2d xy;
		if (!model.undistort({ c.u, c.v }, &xy, validRadius))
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

// A pose the fit may start from or end with: a fisheye sees boards that reach
// behind the camera plane, the OpenCV kinds only boards in front of it.
bool poseUsable(LensKind kind, const Pose &pose, const std::vector<Corner> &corners)
{
	return kind == LensKind::Fisheye ? finite(pose.data(), pose.size()) : inFront(pose, corners);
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
		   std::vector<Pose> *poses, const std::atomic<bool> *cancel, const std::vector<int> &fixed, bool warm)
{
	ceres::Problem::Options po;
	po.cost_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
	po.manifold_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
	ceres::Problem problem(po);

	// The block is the kind's parameters only (the cost's block size).
	const int block = CameraModel::parameterCount(opt.lens);
	std::vector<int> fixedInBlock;
	std::copy_if(fixed.begin(), fixed.end(), std::back_inserter(fixedInBlock), [&](int i) { return i < block; });
	problem.AddParameterBlock(intr->data(), block);
	std::unique_ptr<ceres::SubsetManifold> manifold;
	if (static_cast<int>(fixedInBlock.size()) == block) {
		problem.SetParameterBlockConstant(intr->data());
	} else if (!fixedInBlock.empty()) {
		manifold = std::make_unique<ceres::SubsetManifold>(block, fixedInBlock);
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
	// The rational model is the exception: k1 k2 k3 and k4 k5 k6 nearly trade
	// off, and near Gauss-Newton steps make the reduced system fail Cholesky
	// (369 failed steps on the GoPro set at 1e6, 3 at Ceres' default 1e4;
	// warm starts fail as much as cold ones). From a warm start, though, the
	// damping of 1e-4 holds the rational model in the valley where k1..k3 and
	// k4..k6 trade off, and LM creeps along it, its region growing 3x per step
	// (16 steps for a re-solve of 40 rendered views); it starts at 1e9 there.
	so.initial_trust_region_radius = opt.lens != LensKind::OpenCv8 ? 1e6 : warm ? 1e9 : 1e4;
	// Tight enough that the result matches a fully converged solver to far
	// below its uncertainty, loose enough to stop once steps are in the noise.
	// Ceres stops when a candidate step would change the cost by less than
	// function_tolerance and does not take that step; with near Gauss-Newton
	// steps the discarded one is the largest part of what is left, so the
	// tolerance is 1e-11 rather than 1e-10. (Over noise levels of 0.1 to 1.5 px
	// and 4 to 40 views this stays within 2e-4 standard deviations of a fully
	// converged solve.)
	// A warm start of the rational model (the previous calibration, one view
	// more) stops once the cost has settled to 1e-8 of itself: the steps left
	// go along the valley and move the result by less than 0.01 standard
	// deviations (rendered: 5 instead of 16 iterations, 0.0005 sigma from the
	// full solve; real GoPro set: 41-121 instead of 65-171, <= 0.0062 sigma).
	// The next re-solve starts from there, and every fullSolveEvery-th solve is
	// a full one. The other kinds' warm starts end in 2-4 near Gauss-Newton
	// steps either way.
	so.function_tolerance = warm && opt.lens == LensKind::OpenCv8 ? 1e-8 : 1e-11;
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

using Code = CalibrationError::Code;
// A step's outcome: nothing, or why the calibration cannot be made.
using Failure = std::optional<CalibrationError>;

CalibrationError failure(Code code, std::string message)
{
	return { code, std::move(message) };
}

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

int minViewCount(const CalibratorOptions &o)
{
	return std::max(o.minViews, o.fixSkew ? 2 : 3);
}

// What one calibrate() call works on: the views in the fit, their parameters
// and cost functions (one per view), and what the refinements did so far.
struct Fit {
	LensKind kind = LensKind::OpenCv5;
	std::vector<ViewData> views;
	Intrinsics intr{};
	std::vector<Pose> poses;
	std::vector<std::unique_ptr<ceres::CostFunction>> costs;
	bool warm = false;
	int refinements = 0;
	int iterations = 0;
	double initialCost = 0.0;          // of the first refinement
	ceres::Solver::Summary last;       // of the last refinement
};

// What the outlier pass left out, by position in the caller's views.
struct Dropped {
	explicit Dropped(size_t views)
		: corners(views), whole(views, false)
	{
	}
	std::vector<std::vector<int>> corners; // ids k of single corners dropped
	std::vector<bool> whole;               // the view left the fit
	double thresholdPx = 0.0;
};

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

// Starts from a previous result of this camera and pattern: its intrinsics,
// its poses of the views it had, the others' poses from their homographies
// under its model. False (a cold start is needed) when that is not possible.
bool startFromPrevious(const Calibration &prev, const CalibratorOptions &o, const PatternSpec &pattern,
		       cv::Size imageSize, Fit *fit)
{
	CameraModel m = prev.model;
	if (m.kind != o.lens || !finite(m.params.data(), m.params.size()) || !(m.fx() > 0.0) || !(m.fy() > 0.0) ||
	    prev.pattern.cols != pattern.cols || prev.pattern.rows != pattern.rows ||
	    prev.pattern.squareSize != pattern.squareSize || m.imageSize != imageSize)
		return false;
	for (int f : fixedIndices(o))
		m.params[f] = 0.0;
	fit->intr = m.params;
	std::unordered_map<std::string, size_t> previous;
	for (size_t i = 0; i < prev.viewNames.size() && i < prev.poses.size(); ++i)
		previous.emplace(prev.viewNames[i], i);
	fit->poses.assign(fit->views.size(), {});
	for (size_t i = 0; i < fit->views.size(); ++i) {
		const ViewData &v = fit->views[i];
		auto it = v.name.empty() ? previous.end() : previous.find(v.name);
		if (it != previous.end()) {
			const Pose p = toPose(prev.poses[it->second]);
			if (poseUsable(o.lens, p, v.corners)) {
				fit->poses[i] = p;
				continue;
			}
		}
		auto p = poseWithModel(m, v);
		if (!p)
			return false;
		fit->poses[i] = *p;
	}
	return true;
}

// Sum of squared residuals of the fit's views at (intr, poses); +inf when a
// view cannot be evaluated.
double sumOfSquares(LensKind kind, const std::vector<ViewData> &views, const Intrinsics &intr,
		    const std::vector<Pose> &poses)
{
	double sum = 0.0;
	for (size_t i = 0; i < views.size(); ++i) {
		bool ok = false;
		const ReprojectionCost cost(views[i].corners, kind);
		for (double r : viewResiduals(cost, intr, poses[i], &ok))
			sum += r * r;
		if (!ok)
			return std::numeric_limits<double>::infinity();
	}
	return sum;
}

// Each view's pose from its homography under `m` (poseWithModel); false when one has none.
bool posesUnder(const CameraModel &m, const std::vector<ViewData> &views, std::vector<Pose> *poses)
{
	const double validRadius = m.validRadius();
	poses->assign(views.size(), {});
	for (size_t i = 0; i < views.size(); ++i) {
		const auto p = poseWithModel(m, views[i], validRadius);
		if (!p)
			return false;
		(*poses)[i] = *p;
	}
	return true;
}

// Zhang's closed form is a pinhole method: on a fisheye's views its K is that
// of boards seen through r = f tan(theta), and on strongly bent boards it may
// have no solution at all. The fisheye starts instead from the equidistant
// lens r = f theta (LensModel::fromPinhole) whose poses, re-estimated under
// it from the corners within 90 degrees of the axis, reproject best: Zhang's
// K when it has one, or a focal length from a geometric sweep with the
// principal point at the image centre. So 180-degree lenses converge. The
// OpenCV kinds start the same way (a pinhole of each candidate K) when
// Zhang has no solution: few, noisy homographies (partial views of a small
// board) can leave B not positive definite.
Failure startFromCandidates(const CalibratorOptions &o, cv::Size imageSize, const std::optional<cv::Matx33d> &zhang,
			    Fit *fit)
{
	auto startModel = [&](const cv::Matx33d &K) {
		return o.lens == LensKind::Fisheye ? CameraModel::fromLens(LensModel::fromPinhole(o.lens, K, imageSize))
						   : CameraModel::fromOpenCv(o.lens, K, {}, imageSize);
	};
	std::vector<cv::Matx33d> candidates;
	if (zhang)
		candidates.push_back(*zhang);
	const double diag = std::hypot(imageSize.width, imageSize.height);
	constexpr int kSteps = 24;
	for (int i = 0; i < kSteps; ++i) {
		const double f = diag * 0.05 * std::pow(30.0, i / (kSteps - 1.0)); // 0.05 to 1.5 diagonals
		candidates.push_back({ f, 0.0, (imageSize.width - 1) / 2.0, 0.0, f, (imageSize.height - 1) / 2.0, 0, 0, 1 });
	}
	// Candidates are scored on at most 8 views spread over the set (the sweep
	// is most of a fisheye solve's time otherwise); the chosen one poses all.
	std::vector<ViewData> sample;
	const size_t step = (fit->views.size() + 7) / 8;
	for (size_t i = 0; i < fit->views.size(); i += step)
		sample.push_back(fit->views[i]);
	double best = std::numeric_limits<double>::infinity();
	std::optional<CameraModel> chosen;
	std::vector<Pose> poses;
	for (const cv::Matx33d &K : candidates) {
		const CameraModel m = startModel(K);
		if (!posesUnder(m, sample, &poses))
			continue;
		const double cost = sumOfSquares(o.lens, sample, m.params, poses);
		if (cost < best) {
			best = cost;
			chosen = m;
		}
	}
	if (chosen && posesUnder(*chosen, fit->views, &fit->poses))
		fit->intr = chosen->params;
	else
		best = std::numeric_limits<double>::infinity();
	if (!std::isfinite(best))
		return failure(Code::Degenerate, std::string("degenerate: no ") +
							 (o.lens == LensKind::Fisheye ? "equidistant" : "pinhole") +
							 " start puts every board in front of the camera");
	for (int f : fixedIndices(o))
		fit->intr[f] = 0.0;
	return std::nullopt;
}

// Zhang's closed form from the views' homographies, each pose from its own.
Failure startFromClosedForm(const CalibratorOptions &o, cv::Size imageSize, Fit *fit)
{
	std::vector<cv::Matx33d> Hs;
	for (const ViewData &v : fit->views) {
		// Each view's own corners: a partial view gives its homography from its subset.
		std::vector<cv::Point2d> board, img;
		for (const Corner &c : v.corners) {
			board.emplace_back(c.X, c.Y);
			img.emplace_back(c.u, c.v);
		}
		auto H = estimateHomography(board, img);
		if (!H)
			return failure(Code::Degenerate, "degenerate: view " + std::to_string(v.index) + " (" + v.name +
								 "): no homography (corners collinear or coincident)");
		Hs.push_back(*H);
	}
	std::string zhangError;
	auto K = zhangIntrinsics(Hs, o.fixSkew, &zhangError);
	if (o.lens == LensKind::Fisheye)
		return startFromCandidates(o, imageSize, K, fit);
	if (!K) {
		if (startFromCandidates(o, imageSize, std::nullopt, fit))
			return failure(Code::Degenerate, zhangError);
		return std::nullopt;
	}
	fit->intr = CameraModel::fromOpenCv(o.lens, *K, {}, imageSize).params;
	for (int f : fixedIndices(o))
		fit->intr[f] = 0.0;
	fit->poses.assign(fit->views.size(), {});
	for (size_t i = 0; i < fit->views.size(); ++i) {
		fit->poses[i] = toPose(poseFromHomography(*K, Hs[i]));
		if (!inFront(fit->poses[i], fit->views[i].corners))
			return failure(Code::Degenerate, "degenerate: view " + std::to_string(i) + " (" +
								 fit->views[i].name +
								 "): closed-form pose puts the board behind the camera");
	}
	return std::nullopt;
}

// One refinement of the views now in the fit (their cost functions built
// anew), with the parameters `alsoFixed` held besides the options' own.
Failure refineFit(const CalibratorOptions &o, const std::atomic<bool> *cancel, Fit *fit,
		  const std::vector<int> &alsoFixed = {})
{
	fit->costs.clear();
	for (const ViewData &v : fit->views)
		fit->costs.push_back(ReprojectionCost::create(v.corners, o.lens));
	std::vector<int> fixed = fixedIndices(o);
	for (int i : alsoFixed)
		if (std::find(fixed.begin(), fixed.end(), i) == fixed.end())
			fixed.push_back(i);
	std::sort(fixed.begin(), fixed.end());
	const SolveResult sr = refine(o, fit->views, fit->costs, &fit->intr, &fit->poses, cancel, fixed, fit->warm);
	if (sr.cancelled)
		return failure(Code::Cancelled, "cancelled");
	if (fit->refinements++ == 0)
		fit->initialCost = sr.summary.initial_cost;
	fit->iterations += sr.summary.num_successful_steps + sr.summary.num_unsuccessful_steps;
	fit->last = sr.summary;
	if (sr.summary.termination_type == ceres::FAILURE || !finite(fit->intr.data(), fit->intr.size()))
		return failure(Code::SolveFailed, "solver failed: " + sr.summary.message);
	return std::nullopt;
}

// A cold start's first refinement for the kinds that need one. The fisheye's
// equidistant start: K and the poses alone. The rational model at k = 0: its
// denominator's k4 k5 k6 have exactly the negated columns of k1 k2 k3 there
// (dR/dk4 = -R s, R = 1), so the Gauss-Newton system is singular; fit the
// numerator's terms first, then everything from where k4 k5 k6 are separable.
Failure refineStart(const CalibratorOptions &o, const std::atomic<bool> *cancel, Fit *fit)
{
	std::vector<int> held;
	if (o.lens == LensKind::Fisheye)
		for (int i = 0; i < lensDistortionCount(o.lens); ++i)
			held.push_back(CameraModel::kDistortion + i);
	else if (o.lens == LensKind::OpenCv8)
		held = { CameraModel::K4, CameraModel::K5, CameraModel::K6 };
	if (held.empty())
		return std::nullopt;
	return refineFit(o, cancel, fit, held);
}

double median(std::vector<double> v)
{
	if (v.empty())
		return 0.0;
	const auto mid = v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2);
	std::nth_element(v.begin(), mid, v.end());
	return *mid;
}

// The residual norm of each corner of `views`, per view, and the corner noise
// estimated from the median absolute residual: sigma = 1.4826 MAD of the x
// and y residuals (their median is 0 at the optimum), which a few gross errors
// barely move.
struct Residuals {
	std::vector<std::vector<double>> norms;
	double sigma = 0.0;
};

Failure residualsOf(const std::vector<std::unique_ptr<ceres::CostFunction>> &costs, const Intrinsics &intr,
		    const std::vector<Pose> &poses, Residuals *out)
{
	std::vector<double> absolute;
	out->norms.assign(costs.size(), {});
	for (size_t i = 0; i < costs.size(); ++i) {
		bool ok = false;
		const std::vector<double> r = viewResiduals(*costs[i], intr, poses[i], &ok);
		if (!ok)
			return failure(Code::SolveFailed, "non-finite residuals after the solve");
		for (size_t k = 0; 2 * k + 1 < r.size(); ++k) {
			out->norms[i].push_back(std::sqrt(r[2 * k] * r[2 * k] + r[2 * k + 1] * r[2 * k + 1]));
			absolute.push_back(std::abs(r[2 * k]));
			absolute.push_back(std::abs(r[2 * k + 1]));
		}
	}
	out->sigma = 1.4826 * median(std::move(absolute));
	return std::nullopt;
}

// What to leave out of the fit: the corners of `all` beyond `threshold`, and
// whole views whose median corner is beyond it or that keep too few corners.
Dropped selectOutliers(const std::vector<ViewData> &all, const Residuals &res, double threshold)
{
	Dropped d(all.size());
	d.thresholdPx = threshold;
	for (size_t i = 0; i < all.size(); ++i) {
		const std::vector<double> &norm = res.norms[i];
		for (size_t c = 0; c < norm.size(); ++c)
			if (!(norm[c] <= threshold))
				d.corners[i].push_back(all[i].cornerIds[c]);
		const size_t minKept = std::min(kMinCornersPerView, norm.size()); // boards of 4-5 corners
		d.whole[i] = median(norm) > threshold || norm.size() - d.corners[i].size() < minKept;
		if (d.whole[i])
			d.corners[i].clear();
	}
	return d;
}

bool sameSelection(const Dropped &a, const Dropped &b)
{
	return a.corners == b.corners && a.whole == b.whole;
}

// Puts into the fit the views and corners of `all` that `d` keeps, with their poses.
void applySelection(const std::vector<ViewData> &all, const std::vector<Pose> &allPoses, const Dropped &d, Fit *fit)
{
	fit->views.clear();
	fit->poses.clear();
	for (size_t i = 0; i < all.size(); ++i) {
		if (d.whole[i])
			continue;
		ViewData v{ all[i].name, all[i].index, {}, {} };
		size_t next = 0; // d.corners[i] is ascending, like cornerIds
		for (size_t c = 0; c < all[i].corners.size(); ++c) {
			if (next < d.corners[i].size() && d.corners[i][next] == all[i].cornerIds[c]) {
				++next;
				continue;
			}
			v.corners.push_back(all[i].corners[c]);
			v.cornerIds.push_back(all[i].cornerIds[c]);
		}
		fit->views.push_back(std::move(v));
		fit->poses.push_back(allPoses[i]);
	}
}

// The outlier pass, on a fit of every corner of every view. Each round judges
// every corner (those left out before included) at the current solution, so a
// good corner that a gross error next to it had pulled off comes back once the
// error is out; the round's selection is solved again, until it no longer
// changes (at most four rounds). *dropped gets the last selection.
Failure outlierPass(const CalibratorOptions &o, const std::atomic<bool> *cancel, Fit *fit, Dropped *dropped)
{
	// Every corner of every view, with its cost functions: the fit's own until
	// something is dropped (clean data costs one residual evaluation).
	std::vector<ViewData> all;
	std::vector<std::unique_ptr<ceres::CostFunction>> allCosts;
	std::vector<Pose> allPoses = fit->poses;
	constexpr int kMaxRounds = 4;
	for (int round = 0; round < kMaxRounds; ++round) {
		const bool whole = all.empty(); // the fit still holds every corner
		Residuals res;
		if (auto f = residualsOf(whole ? fit->costs : allCosts, fit->intr, allPoses, &res))
			return f;
		Dropped next = selectOutliers(whole ? fit->views : all, res,
					      std::max(o.outlierSigma * res.sigma, o.outlierMinPx));
		const bool unchanged = sameSelection(next, *dropped);
		*dropped = std::move(next);
		if (unchanged)
			return std::nullopt;
		if (whole) {
			all = std::move(fit->views);
			allCosts = std::move(fit->costs);
		}
		applySelection(all, allPoses, *dropped, fit);
		if (static_cast<int>(fit->views.size()) < minViewCount(o))
			return failure(Code::Degenerate, "degenerate: the outlier pass left " +
								 std::to_string(fit->views.size()) + " views");
		if (auto f = refineFit(o, cancel, fit))
			return f;
		for (size_t j = 0; j < fit->views.size(); ++j)
			allPoses[fit->views[j].index] = fit->poses[j];
	}
	return std::nullopt;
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

// What the outlier pass left out, in the result's terms.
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
	if (!std::isfinite(outlierMinPx) || outlierMinPx < 0.0 || outlierMinPx > 1000.0)
		return fail("outlierMinPx must be between 0 and 1000");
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
	const auto t0 = std::chrono::steady_clock::now();
	if (error)
		*error = {};

	Fit fit;
	fit.kind = options_.lens;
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
		if (auto f = startFromClosedForm(options_, imageSize, &fit))
			return failWith(error, *f);
		if (auto f = refineStart(options_, cancel, &fit))
			return failWith(error, *f);
	}
	if (auto f = refineFit(options_, cancel, &fit))
		return failWith(error, *f);
	Dropped dropped(views.size());
	if (options_.outlierSigma > 0.0)
		if (auto f = outlierPass(options_, cancel, &fit, &dropped))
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
