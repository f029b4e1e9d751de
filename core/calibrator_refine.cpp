// The calibrator's refinements: one Ceres solve of eq. 10 over the fit's
// views, and the small helpers every part of the fit uses.
#include <algorithm>
#include <cmath>
#include <iterator>
#include <memory>

#include <ceres/rotation.h>

#include "calibrator_fit.h"

namespace calibd::calibrator_fit {

namespace {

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
	// the first iteration; a step that fails still shrinks the region as usual.
	// The rational model is the exception: k1 k2 k3 and k4 k5 k6 nearly trade
	// off, and near Gauss-Newton steps make the reduced system fail Cholesky,
	// from warm starts as from cold ones, so its cold starts keep Ceres'
	// default. From a warm start, though, the damping of 1e-4 holds the
	// rational model in the valley where k1..k3 and k4..k6 trade off, and LM
	// creeps along it, its region growing 3x per step; it starts at 1e9 there.
	// (DESIGN.md, "Lens models", has the figures behind these choices.)
	so.initial_trust_region_radius = opt.lens != LensKind::OpenCv8 ? 1e6 : warm ? 1e9 : 1e4;
	// Tight enough that the result matches a fully converged solver to far
	// below its uncertainty, loose enough to stop once steps are in the noise.
	// Ceres stops when a candidate step would change the cost by less than
	// function_tolerance and does not take that step; with near Gauss-Newton
	// steps the discarded one is the largest part of what is left, so the
	// tolerance is 1e-11 rather than 1e-10.
	// A warm start of the rational model (the previous calibration, one view
	// more) stops once the cost has settled to 1e-8 of itself: the steps left
	// go along the valley and move the result by a small fraction of a
	// standard deviation. The next re-solve starts from there, and every
	// fullSolveEvery-th solve is a full one. The other kinds' warm starts end
	// in a few near Gauss-Newton steps either way.
	so.function_tolerance = opt.functionTolerance > 0.0                  ? opt.functionTolerance
				: warm && opt.lens == LensKind::OpenCv8 ? 1e-8
									: 1e-11;
	so.gradient_tolerance = 1e-10;
	so.parameter_tolerance = 1e-8;
	so.callbacks.push_back(&callback);

	SolveResult r;
	ceres::Solve(so, &problem, &r.summary);
	r.cancelled = r.summary.termination_type == ceres::USER_FAILURE || (cancel && cancel->load());
	return r;
}

} // namespace

CalibrationError failure(Code code, std::string message)
{
	return { code, std::move(message) };
}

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
	const bool brown = !lensSeesBehind(o.lens);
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

int minViewCount(const CalibratorOptions &o)
{
	return std::max(o.minViews, o.fixSkew ? 2 : 3);
}

Pose toPose(const RtCamBoard &p)
{
	return { p.rvec[0], p.rvec[1], p.rvec[2], p.tvec[0], p.tvec[1], p.tvec[2] };
}

RtCamBoard toBoardPose(const Pose &p)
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

// A pose the fit may start from or end with: a fisheye, ds or eucm sees boards
// that reach behind the camera plane, the OpenCV kinds only boards in front of it.
bool poseUsable(LensKind kind, const Pose &pose, const std::vector<Corner> &corners)
{
	return lensSeesBehind(kind) ? finite(pose.data(), pose.size()) : inFront(pose, corners);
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

// One refinement of the views now in the fit (their cost functions built
// anew), with the parameters `alsoFixed` held besides the options' own.
Failure refineFit(const CalibratorOptions &o, const std::atomic<bool> *cancel, Fit *fit,
		  const std::vector<int> &alsoFixed)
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
// equidistant start (and that of ds and eucm): K and the poses alone. The rational model at k = 0: its
// denominator's k4 k5 k6 have exactly the negated columns of k1 k2 k3 there
// (dR/dk4 = -R s, R = 1), so the Gauss-Newton system is singular; fit the
// numerator's terms first, then everything from where k4 k5 k6 are separable.
Failure refineStart(const CalibratorOptions &o, const std::atomic<bool> *cancel, Fit *fit)
{
	std::vector<int> held;
	if (lensSeesBehind(o.lens))
		for (int i = 0; i < lensDistortionCount(o.lens); ++i)
			held.push_back(CameraModel::kDistortion + i);
	else if (o.lens == LensKind::OpenCv8)
		held = { CameraModel::K4, CameraModel::K5, CameraModel::K6 };
	if (held.empty())
		return std::nullopt;
	return refineFit(o, cancel, fit, held);
}

namespace {

// False when one of the image's corners has no ray under the fit's model
// (beyond the model's fold).
bool coversImage(const Fit &fit)
{
	CameraModel model;
	model.kind = fit.kind;
	model.imageSize = fit.imageSize;
	model.params = fit.intr;
	const double validRadius = model.validRadius();
	const double w = fit.imageSize.width - 1.0, h = fit.imageSize.height - 1.0;
	cv::Point2d xy;
	for (const cv::Point2d corner : { cv::Point2d(0.0, 0.0), cv::Point2d(w, 0.0), cv::Point2d(0.0, h), cv::Point2d(w, h) })
		if (!model.undistort(corner, &xy, validRadius))
			return false;
	return true;
}

// The smallest positive root below sMax of 1 + p[0] s + p[1] s^2 + p[2] s^3, or 0.
double firstPositiveRoot(const double p[3], double sMax)
{
	auto poly = [&](double s) { return 1.0 + s * (p[0] + s * (p[1] + s * p[2])); };
	constexpr int kSteps = 4000;
	double lo = 0.0;
	for (int i = 1; i <= kSteps; ++i) {
		double hi = sMax * i / kSteps;
		if (poly(hi) > 0.0) {
			lo = hi;
			continue;
		}
		for (int it = 0; it < 60; ++it) {
			const double mid = 0.5 * (lo + hi);
			(poly(mid) > 0.0 ? lo : hi) = mid;
		}
		return 0.5 * (lo + hi);
	}
	return 0.0;
}

// Divides (1 - s / s0) out of 1 + p[0] s + p[1] s^2 + p[2] s^3 (its terms up
// to s^2 kept, so the middle of the image keeps its projection): the quotient
// 1 + q1 s + q2 s^2 goes to p, p[2] = 0.
void divideRoot(double s0, double *p)
{
	const double c = -1.0 / s0;
	const double q1 = p[0] - c;
	const double q2 = p[1] - c * q1;
	p[0] = q1;
	p[1] = q2;
	p[2] = 0.0;
}

// True when `held`'s sum of squares is at most kHeldRise sigma^2 above the
// fit's (sigma^2 from the fit's residuals): the two cubic terms it holds cost
// 2 sigma^2 on average where the views do not need them.
constexpr double kHeldRise = 16.0;

bool fitsAlike(const CalibratorOptions &o, const Fit &fit, const Fit &held)
{
	long residuals = 0;
	for (const ViewData &v : fit.views)
		residuals += 2 * static_cast<long>(v.corners.size());
	const long dof = residuals - freeCount(o) - 6 * static_cast<long>(fit.views.size());
	if (dof <= 0)
		return false;
	// Ceres' cost is half the sum of squares.
	const double sigma2 = 2.0 * fit.last.final_cost / dof;
	return 2.0 * (held.last.final_cost - fit.last.final_cost) <= kHeldRise * sigma2;
}

} // namespace

Failure keepFoldOutsideImage(const CalibratorOptions &o, const std::atomic<bool> *cancel, Fit *fit)
{
	if (fit->kind != LensKind::OpenCv8 || coversImage(*fit))
		return std::nullopt;
	// The common root: the first one of the numerator or the denominator,
	// searched out to 4x the squared radius of the image's farthest corner
	// under K alone.
	using C = CameraModel;
	double num[3] = { fit->intr[C::K1], fit->intr[C::K2], fit->intr[C::K3] };
	double den[3] = { fit->intr[C::K4], fit->intr[C::K5], fit->intr[C::K6] };
	const double rx = std::max(fit->intr[C::Cx], fit->imageSize.width - fit->intr[C::Cx]) / fit->intr[C::Fx];
	const double ry = std::max(fit->intr[C::Cy], fit->imageSize.height - fit->intr[C::Cy]) / fit->intr[C::Fy];
	const double sMax = 4.0 * (rx * rx + ry * ry);
	const double a = firstPositiveRoot(num, sMax), b = firstPositiveRoot(den, sMax);
	const double s0 = a > 0.0 && (b <= 0.0 || a < b) ? a : b;
	if (!(s0 > 0.0))
		return std::nullopt;
	Fit trial;
	trial.kind = fit->kind;
	trial.views = fit->views;
	trial.imageSize = fit->imageSize;
	trial.intr = fit->intr;
	trial.poses = fit->poses;
	trial.warm = fit->warm;
	trial.cornerFloor = fit->cornerFloor;
	divideRoot(s0, num);
	divideRoot(s0, den);
	const int numerator[3] = { C::K1, C::K2, C::K3 }, denominator[3] = { C::K4, C::K5, C::K6 };
	for (int i = 0; i < 3; ++i) {
		trial.intr[numerator[i]] = num[i];
		trial.intr[denominator[i]] = den[i];
	}
	trial.held = { C::K3, C::K6 };
	if (auto f = refineFit(o, cancel, &trial, trial.held))
		return f->code == Code::Cancelled ? f : std::nullopt;
	if (!coversImage(trial) || !fitsAlike(o, *fit, trial))
		return std::nullopt;
	trial.refinements += fit->refinements;
	trial.iterations += fit->iterations;
	trial.initialCost = fit->initialCost;
	trial.aside = std::move(fit->aside);
	*fit = std::move(trial);
	return std::nullopt;
}

} // namespace calibd::calibrator_fit
