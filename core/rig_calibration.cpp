#include "rig_calibration.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <memory>

#include <ceres/ceres.h>
#include <ceres/rotation.h>
#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>
#include <Eigen/Core>

#include "rig_cost.h"
#include "rig_covariance.h"
#include "uncertainty.h"

namespace calibd {

namespace {

cv::Matx33d rotation(const cv::Vec3d &rvec)
{
	cv::Matx33d R;
	cv::Rodrigues(rvec, R);
	return R;
}

cv::Vec3d rotationVector(const cv::Matx33d &R)
{
	cv::Vec3d r;
	cv::Rodrigues(R, r);
	return r;
}

double median(std::vector<double> v)
{
	std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
	const double hi = v[v.size() / 2];
	if (v.size() % 2)
		return hi;
	return 0.5 * (hi + *std::max_element(v.begin(), v.begin() + v.size() / 2));
}

std::array<double, 6> toBlock(const RtCamBoard &p)
{
	return { p.rvec[0], p.rvec[1], p.rvec[2], p.tvec[0], p.tvec[1], p.tvec[2] };
}

RtCamBoard fromBlock(const std::array<double, 6> &b)
{
	return { cv::Vec3d(b[0], b[1], b[2]), cv::Vec3d(b[3], b[4], b[5]) };
}

// What the start and the solve work on.
struct RigProblem {
	int cameras = 0, instants = 0;
	std::vector<std::vector<std::optional<RtCamBoard>>> rtCamBoard; // [camera][instant], under the start
	std::vector<std::optional<RtCamBoard>> rtCamRef;                // placed cameras
};

bool fail(CalibrationError *error, CalibrationError::Code code, const std::string &message)
{
	if (error)
		*error = { code, message };
	return false;
}

// Each corner's reprojection error of a view at `pose`, px; empty where it does not project.
std::vector<double> residualNorms(const CameraModel &model, const RtCamBoard &pose, const std::vector<cv::Point3d> &board,
				  const std::vector<cv::Point2f> &corners)
{
	std::vector<cv::Point2d> px;
	std::vector<double> d;
	if (corners.empty() || !projectBoard(model, pose, board, &px))
		return d;
	for (size_t i = 0; i < px.size(); ++i)
		d.push_back(std::hypot(px[i].x - corners[i].x, px[i].y - corners[i].y));
	return d;
}

// Their median, px; +inf where the view does not project.
double medianResidual(const CameraModel &model, const RtCamBoard &pose, const std::vector<cv::Point3d> &board,
		      const std::vector<cv::Point2f> &corners)
{
	const std::vector<double> d = residualNorms(model, pose, board, corners);
	const double m = d.empty() ? NAN : median(d);
	return std::isfinite(m) ? m : std::numeric_limits<double>::infinity();
}

// Their largest, px; +inf where the view does not project.
double worstResidual(const CameraModel &model, const RtCamBoard &pose, const std::vector<cv::Point3d> &board,
		     const std::vector<cv::Point2f> &corners)
{
	const std::vector<double> d = residualNorms(model, pose, board, corners);
	const double w = d.empty() ? NAN : *std::max_element(d.begin(), d.end());
	return std::isfinite(w) ? w : std::numeric_limits<double>::infinity();
}

// A plain pose whose every corner reprojects within this, px, was pulled by no
// corner with the wrong id (those sit tens of px off): the robust pose, a
// RANSAC over every view, is not needed.
constexpr double kPlainPoseWorstPx = 3.0;

// A view's board pose under its camera's starting model: the plain PnP, or the
// robust one (estimatePoseRobust) where a few corners with the wrong id pulled
// the plain one off (its median corner reprojects worse) or behind the camera.
std::optional<RtCamBoard> viewPose(const CameraModel &model, const std::vector<cv::Point3d> &board,
				   const std::vector<cv::Point2f> &corners)
{
	const auto plain = estimatePose(model, board, corners);
	if (plain && worstResidual(model, *plain, board, corners) <= kPlainPoseWorstPx)
		return plain;
	const auto robust = estimatePoseRobust(model, board, corners);
	if (!plain || !robust)
		return plain ? plain : robust;
	return medianResidual(model, *robust, board, corners) < medianResidual(model, *plain, board, corners) ? robust
														 : plain;
}

// The warm start's board pose of an instant, none for an instant it did not solve.
std::optional<RtCamBoard> warmBoard(const RigWarmStart *warm, int instant)
{
	if (!warm || instant >= static_cast<int>(warm->rtRefBoard.size()))
		return std::nullopt;
	return warm->rtRefBoard[instant];
}

// Each view's board pose under its camera's starting model: from the warm
// start where it solved the view's instant, else the caller's, else by PnP.
bool viewPoses(const PatternSpec &pattern, const std::vector<CameraModel> &start, const std::vector<RigView> &views,
	       const RigWarmStart *warm, RigProblem *p, CalibrationError *error)
{
	p->cameras = static_cast<int>(start.size());
	for (const RigView &v : views)
		p->instants = std::max(p->instants, v.instant + 1);
	p->rtCamBoard.assign(p->cameras, std::vector<std::optional<RtCamBoard>>(p->instants));
	for (const RigView &v : views) {
		if (v.camera < 0 || v.camera >= p->cameras || v.instant < 0)
			return fail(error, CalibrationError::Code::BadInput, "a view names no camera of the rig");
		if (const auto board = warmBoard(warm, v.instant)) {
			p->rtCamBoard[v.camera][v.instant] = composePoses(warm->rtCamRef[v.camera], *board);
			continue;
		}
		if (v.rtCamBoard && !warm) {
			p->rtCamBoard[v.camera][v.instant] = *v.rtCamBoard;
			continue;
		}
		const auto pose = viewPose(start[v.camera], pattern.boardPoints(v.view.ids), v.view.imagePoints);
		if (pose)
			p->rtCamBoard[v.camera][v.instant] = *pose;
	}
	return true;
}

// Places one more camera relative to a placed one, through the instants both saw.
bool placeOne(RigProblem *p)
{
	for (int c = 0; c < p->cameras; ++c) {
		if (p->rtCamRef[c])
			continue;
		for (int placed = 0; placed < p->cameras; ++placed) {
			if (!p->rtCamRef[placed])
				continue;
			std::vector<RtCamBoard> a, b;
			for (int i = 0; i < p->instants; ++i)
				if (p->rtCamBoard[placed][i] && p->rtCamBoard[c][i]) {
					a.push_back(*p->rtCamBoard[placed][i]);
					b.push_back(*p->rtCamBoard[c][i]);
				}
			if (const auto rel = averageRelativePose(a, b)) {
				p->rtCamRef[c] = composePoses(*rel, *p->rtCamRef[placed]);
				return true;
			}
		}
	}
	return false;
}

// The start: cameras walked out from the reference (or the warm start's), boards
// from the warm start or the cameras that saw them.
bool startPoses(RigProblem *p, const RigWarmStart *warm, std::vector<std::array<double, 6>> *camRef,
		std::vector<std::array<double, 6>> *refBoard, CalibrationError *error)
{
	p->rtCamRef.assign(p->cameras, std::nullopt);
	p->rtCamRef[0] = RtCamBoard{};
	if (warm)
		p->rtCamRef.assign(warm->rtCamRef.begin(), warm->rtCamRef.end());
	while (placeOne(p)) {
	}
	for (int c = 0; c < p->cameras; ++c)
		if (!p->rtCamRef[c])
			return fail(error, CalibrationError::Code::Degenerate,
				    "camera " + std::to_string(c) + " never sees the board at an instant another camera sees it");
	camRef->clear();
	for (int c = 0; c < p->cameras; ++c)
		camRef->push_back(toBlock(*p->rtCamRef[c]));
	refBoard->assign(p->instants, std::array<double, 6>{});
	for (int i = 0; i < p->instants; ++i) {
		if (const auto board = warmBoard(warm, i)) {
			(*refBoard)[i] = toBlock(*board);
			continue;
		}
		for (int c = 0; c < p->cameras; ++c)
			if (p->rtCamBoard[c][i]) {
				(*refBoard)[i] = toBlock(composePoses(invertPose(*p->rtCamRef[c]), *p->rtCamBoard[c][i]));
				break;
			}
	}
	return true;
}

// A view's residuals (measured - predicted, two per corner) at the camera pose
// `camRef` and the board pose `refBoard`, by the solve's own model; empty
// where a corner does not project.
std::vector<double> viewResiduals(const PatternSpec &pattern, const CameraModel &model, const RtCamBoard &camRef,
				  const RtCamBoard &refBoard, const RigView &v)
{
	const RigFunctor f{ pattern.boardPoints(v.view.ids), v.view.imagePoints, model.kind };
	const std::array<double, 6> cr = toBlock(camRef), rb = toBlock(refBoard);
	std::vector<double> r(2 * f.board.size());
	if (f.board.size() != f.pixels.size() || !f(model.params.data(), cr.data(), rb.data(), r.data()))
		r.clear();
	return r;
}

// The residuals' RMS per camera and over all, px.
void residualFigures(const PatternSpec &pattern, const std::vector<RigView> &views, RigCalibration *r)
{
	std::vector<double> sum(r->cameras.size(), 0.0);
	std::vector<int> count(r->cameras.size(), 0);
	double total = 0.0;
	for (const RigView &v : views) {
		const std::vector<double> res =
			viewResiduals(pattern, r->cameras[v.camera], r->rtCamRef[v.camera], r->rtRefBoard[v.instant], v);
		for (double e : res)
			sum[v.camera] += e * e;
		count[v.camera] += static_cast<int>(res.size() / 2);
	}
	int n = 0;
	for (size_t c = 0; c < sum.size(); ++c) {
		r->cameraRms.push_back(count[c] ? std::sqrt(sum[c] / count[c]) : 0.0);
		total += sum[c];
		n += count[c];
	}
	r->cornersUsed = n;
	r->rms = n ? std::sqrt(total / n) : 0.0;
}

// The solve's parameters as the rig's calibration.
RigCalibration collectResult(const ceres::Solver::Summary &summary, const std::vector<CameraModel> &start,
			     const std::vector<std::array<double, CameraModel::kIntrinsicCount>> &intr,
			     const std::vector<std::array<double, 6>> &camRef,
			     const std::vector<std::array<double, 6>> &refBoard, const RigProblem &p)
{
	RigCalibration r;
	r.summary.run = true;
	r.summary.converged = summary.termination_type == ceres::CONVERGENCE;
	r.summary.iterations = static_cast<int>(summary.iterations.size());
	r.summary.initialCost = summary.initial_cost;
	r.summary.finalCost = summary.final_cost;
	r.summary.termination = ceres::TerminationTypeToString(summary.termination_type);
	for (size_t c = 0; c < start.size(); ++c) {
		CameraModel m = start[c];
		m.params = intr[c];
		r.cameras.push_back(m);
		r.rtCamRef.push_back(fromBlock(camRef[c]));
	}
	for (int i = 0; i < p.instants; ++i) {
		r.rtRefBoard.push_back(fromBlock(refBoard[i]));
		bool seen = false;
		for (int c = 0; c < p.cameras; ++c)
			seen = seen || p.rtCamBoard[c][i].has_value();
		r.instantSeen.push_back(seen);
	}
	return r;
}


// The parameters the solve refines: per camera its intrinsics and rt_cam_ref,
// per instant rt_ref_board.
struct RigParameters {
	std::vector<std::array<double, CameraModel::kIntrinsicCount>> intr;
	std::vector<std::array<double, 6>> camRef, refBoard;
};

// One solve and what the covariance needs of it.
struct RigSolve {
	std::unique_ptr<ceres::Problem> problem;
	std::vector<RigCostBlock> blocks; // the problem's residual blocks
	ceres::Solver::Summary summary;
	int residuals = 0;
	int parameters = 0;
};

// One Ceres solve of the rig over `views`, from *x and into it.
RigSolve solveRig(const PatternSpec &pattern, const std::vector<CameraModel> &start, const std::vector<RigView> &views,
		  const RigCalibratorOptions &options, int instants, RigParameters *x)
{
	RigSolve s;
	s.problem = std::make_unique<ceres::Problem>();
	ceres::Problem &problem = *s.problem;
	for (const RigView &v : views) {
		RigFunctor f{ pattern.boardPoints(v.view.ids), v.view.imagePoints, start[v.camera].kind };
		s.residuals += 2 * static_cast<int>(f.board.size());
		auto *cost = new SplitIntrinsicsCost(std::unique_ptr<ceres::CostFunction>(
			rigReprojectionCost(std::move(f.board), std::move(f.pixels), f.kind)));
		s.blocks.push_back({ cost->inner(), v.camera, v.instant });
		double *intr = x->intr[v.camera].data();
		problem.AddResidualBlock(cost, nullptr, { intr, intr + SplitIntrinsicsCost::kSkewAt,
							 intr + SplitIntrinsicsCost::kLensAt, x->camRef[v.camera].data(),
							 x->refBoard[v.instant].data() });
	}
	for (size_t c = 0; c < start.size(); ++c) {
		const int block = CameraModel::parameterCount(start[c].kind);
		double *intr = x->intr[c].data();
		if (!problem.HasParameterBlock(intr))
			continue;
		if (options.fixIntrinsics) {
			for (double *slice : { intr, intr + SplitIntrinsicsCost::kSkewAt, intr + SplitIntrinsicsCost::kLensAt })
				problem.SetParameterBlockConstant(slice);
		} else {
			s.parameters += block - (options.fixSkew ? 1 : 0);
			if (options.fixSkew)
				problem.SetParameterBlockConstant(intr + SplitIntrinsicsCost::kSkewAt);
		}
		if (c == 0)
			problem.SetParameterBlockConstant(x->camRef[0].data());
		else
			s.parameters += 6;
	}
	s.parameters += 6 * instants;
	// The boards' poses are eliminated (Schur), the cameras' blocks kept: given,
	// not searched for (the automatic ordering was a third of a re-solve's time).
	auto ordering = std::make_shared<ceres::ParameterBlockOrdering>();
	for (size_t c = 0; c < start.size(); ++c) {
		double *intr = x->intr[c].data();
		for (double *block : { intr, intr + SplitIntrinsicsCost::kSkewAt, intr + SplitIntrinsicsCost::kLensAt,
				       x->camRef[c].data() })
			if (problem.HasParameterBlock(block))
				ordering->AddElementToGroup(block, 1);
	}
	for (auto &board : x->refBoard)
		if (problem.HasParameterBlock(board.data()))
			ordering->AddElementToGroup(board.data(), 0);
	ceres::Solver::Options so;
	so.linear_solver_type = ceres::DENSE_SCHUR;
	so.linear_solver_ordering = ordering;
	so.logging_type = ceres::SILENT;
	// Cholesky on the reduced system does not need the columns scaled (its
	// error does not depend on a diagonal scaling), and LM's damping is
	// diag(J^T J) either way.
	so.jacobi_scaling = false;
	// Near Gauss-Newton steps from a start next to the minimum, as the single
	// camera's solve (core/calibrator_refine.cpp), stopped where the result is
	// within 0.01 sigma of the minimum: a last decrease of at most
	// tol * cost, cost = N sigma_r^2 / 2 over N residuals, leaves a gap no
	// larger (the steps converge faster than by halves), that is a distance
	// d sigma with sigma_r^2 d^2 / 2 <= tol * cost, d <= sqrt(tol N); so
	// tol = 1e-4 / N, at most 1e-9 and at least the single camera's 1e-11
	// (Ceres' default 1e-6 left a pose 0.2 sigma short).
	so.initial_trust_region_radius = 1e6;
	so.function_tolerance = std::clamp(1e-4 / std::max(s.residuals, 1), 1e-11, 1e-9);
	so.gradient_tolerance = 1e-10;
	so.parameter_tolerance = 1e-8;
	so.max_num_iterations = options.maxIterations;
	so.num_threads = 1;
	ceres::Solve(so, &problem, &s.summary);
	return s;
}

// Each camera's rt_cam_ref covariance by ceres::Covariance (sparse QR of the
// whole Jacobian): the reference rigPoseCovariance() is tested against.
bool ceresPoseCovariance(ceres::Problem &problem, std::vector<std::array<double, 6>> &camRef,
			 std::vector<std::array<double, 36>> *cov)
{
	ceres::Covariance::Options o;
	o.algorithm_type = ceres::SPARSE_QR;
	ceres::Covariance covariance(o);
	std::vector<std::pair<const double *, const double *>> blocks;
	for (size_t c = 1; c < camRef.size(); ++c)
		blocks.emplace_back(camRef[c].data(), camRef[c].data());
	cov->assign(camRef.size(), std::array<double, 36>{});
	if (!blocks.empty() && !covariance.Compute(blocks, &problem))
		return false;
	for (size_t c = 1; c < camRef.size(); ++c)
		if (!covariance.GetCovarianceBlock(camRef[c].data(), camRef[c].data(), (*cov)[c].data()))
			return false;
	return true;
}

// The standard deviations of each camera's rt_cam_ref, the covariance scaled by
// the residuals' variance per coordinate (cost = sum r^2 / 2 over 2n residuals).
void poseSigmas(RigSolve &solve, const std::vector<CameraModel> &start, RigParameters &x,
		const RigCalibratorOptions &options, RigCalibration *r)
{
	const double nan = std::numeric_limits<double>::quiet_NaN();
	r->rtCamRefSigma.assign(x.camRef.size(), std::array<double, 6>{});
	const double variance = solve.residuals > solve.parameters
					? 2.0 * solve.summary.final_cost / (solve.residuals - solve.parameters)
					: nan;
	std::vector<std::array<double, 36>> cov;
	bool ok;
	if (options.ceresCovariance) {
		ok = ceresPoseCovariance(*solve.problem, x.camRef, &cov);
		for (auto &c : cov)
			for (double &e : c)
				e *= variance;
	} else {
		RigCovarianceInput in{ solve.blocks, x.intr, x.camRef, x.refBoard, {}, variance };
		for (const CameraModel &m : start) {
			in.freeIntrinsics.emplace_back();
			for (int k = 0; !options.fixIntrinsics && k < m.parameterCount(); ++k)
				if (k != CameraModel::Skew || !options.fixSkew)
					in.freeIntrinsics.back().push_back(k);
		}
		ok = rigPoseCovariance(in, &cov).empty();
	}
	for (size_t c = 1; c < x.camRef.size(); ++c)
		for (int k = 0; k < 6; ++k)
			r->rtCamRefSigma[c][k] = ok ? std::sqrt(std::max(0.0, cov[c][7 * k])) : nan;
}

constexpr int kMaxOutlierRounds = 3;

// The views with only the corners within the outlier threshold at the rig's
// solution `r`: max(outlierSigma x sigma, outlierMinPx) of the residual norm,
// sigma the corner noise from the median absolute residual, as the single
// camera's outlier pass judges them (a corner of a misread marker lies tens of
// px off). A view left with fewer than 4 corners is dropped.
std::vector<RigView> withoutOutliers(const PatternSpec &pattern, const std::vector<RigView> &views,
				     const RigCalibration &r, const RigCalibratorOptions &options, int *dropped,
				     double *threshold, const RigProblem *ownPoses = nullptr)
{
	std::vector<std::vector<double>> norms(views.size());
	std::vector<double> absolute;
	for (size_t i = 0; i < views.size(); ++i) {
		const RigView &v = views[i];
		const auto &own = ownPoses ? ownPoses->rtCamBoard[v.camera][v.instant] : std::nullopt;
		const std::vector<double> res =
			own ? viewResiduals(pattern, r.cameras[v.camera], RtCamBoard{}, *own, v)
			    : viewResiduals(pattern, r.cameras[v.camera], r.rtCamRef[v.camera], r.rtRefBoard[v.instant], v);
		const bool ok = !res.empty();
		for (size_t k = 0; k < v.view.imagePoints.size(); ++k) {
			const double dx = ok ? res[2 * k] : NAN;
			const double dy = ok ? res[2 * k + 1] : NAN;
			norms[i].push_back(std::hypot(dx, dy));
			if (ok) {
				absolute.push_back(std::abs(dx));
				absolute.push_back(std::abs(dy));
			}
		}
	}
	*threshold = absolute.empty() ? options.outlierMinPx
				      : std::max(options.outlierSigma * 1.4826 * median(absolute), options.outlierMinPx);
	*dropped = 0;
	std::vector<RigView> out;
	for (size_t i = 0; i < views.size(); ++i) {
		RigView v{ views[i].camera, views[i].instant, { views[i].view.name, {}, {} }, views[i].rtCamBoard };
		const bool whole = views[i].view.ids.empty();
		for (size_t k = 0; k < norms[i].size(); ++k) {
			if (!(norms[i][k] <= *threshold))
				continue;
			v.view.imagePoints.push_back(views[i].view.imagePoints[k]);
			v.view.ids.push_back(whole ? static_cast<int>(k) : views[i].view.ids[k]);
		}
		if (v.view.imagePoints.size() == norms[i].size()) {
			out.push_back(views[i]);
			continue;
		}
		const bool keep = v.view.imagePoints.size() >= 4;
		*dropped += static_cast<int>(norms[i].size() - (keep ? v.view.imagePoints.size() : 0));
		if (keep)
			out.push_back(std::move(v));
	}
	return out;
}

bool sameCorners(const std::vector<RigView> &a, const std::vector<RigView> &b)
{
	if (a.size() != b.size())
		return false;
	for (size_t i = 0; i < a.size(); ++i)
		if (a[i].camera != b[i].camera || a[i].instant != b[i].instant || a[i].view.ids != b[i].view.ids ||
		    a[i].view.imagePoints.size() != b[i].view.imagePoints.size())
			return false;
	return true;
}

} // namespace

PoseSigma poseSigmaOf(const RigCalibration &rig, size_t camera)
{
	if (camera >= rig.rtCamRefSigma.size())
		return {};
	const auto &s = rig.rtCamRefSigma[camera];
	return { std::sqrt(s[0] * s[0] + s[1] * s[1] + s[2] * s[2]) * 180.0 / CV_PI,
		 1000.0 * std::sqrt(s[3] * s[3] + s[4] * s[4] + s[5] * s[5]) };
}

RtCamBoard composePoses(const RtCamBoard &a, const RtCamBoard &b)
{
	const cv::Matx33d Ra = rotation(a.rvec);
	return { rotationVector(Ra * rotation(b.rvec)), Ra * b.tvec + a.tvec };
}

RtCamBoard invertPose(const RtCamBoard &p)
{
	const cv::Matx33d Rt = rotation(p.rvec).t();
	return { rotationVector(Rt), -(Rt * p.tvec) };
}

std::optional<RtCamBoard> averageRelativePose(const std::vector<RtCamBoard> &rtABoard,
					      const std::vector<RtCamBoard> &rtBBoard)
{
	const size_t n = std::min(rtABoard.size(), rtBBoard.size());
	if (n == 0)
		return std::nullopt;
	// rt_b_a = rt_b_board ∘ rt_a_board^-1 at each instant.
	cv::Matx33d sum = cv::Matx33d::zeros();
	std::vector<RtCamBoard> rel;
	for (size_t i = 0; i < n; ++i) {
		rel.push_back(composePoses(rtBBoard[i], invertPose(rtABoard[i])));
		sum += rotation(rel.back().rvec);
	}
	// The chordal mean: the rotation nearest the sum of the matrices.
	cv::Mat w, u, vt;
	cv::SVD::compute(cv::Mat(sum), w, u, vt);
	cv::Mat R = u * vt;
	if (cv::determinant(R) < 0) {
		cv::Mat d = cv::Mat::eye(3, 3, CV_64F);
		d.at<double>(2, 2) = -1.0;
		R = u * d * vt;
	}
	RtCamBoard out;
	out.rvec = rotationVector(cv::Matx33d(R));
	for (int k = 0; k < 3; ++k) {
		std::vector<double> t;
		for (const RtCamBoard &p : rel)
			t.push_back(p.tvec[k]);
		out.tvec[k] = median(std::move(t));
	}
	return out;
}

// The warm start when it is one of this rig: a model of each camera's kind
// and size, and a pose for each camera; nullptr otherwise.
const RigWarmStart *usableWarmStart(const RigWarmStart *warm, const std::vector<CameraModel> &start)
{
	if (!warm || warm->cameras.size() != start.size() || warm->rtCamRef.size() != start.size())
		return nullptr;
	for (size_t c = 0; c < start.size(); ++c)
		if (warm->cameras[c].kind != start[c].kind || warm->cameras[c].imageSize != start[c].imageSize)
			return nullptr;
	return warm;
}

std::optional<RigCalibration> calibrateRig(const PatternSpec &pattern, const std::vector<CameraModel> &cold,
					   const std::vector<RigView> &views, const RigCalibratorOptions &options,
					   CalibrationError *error, const RigWarmStart *warmStart)
{
	const auto t0 = std::chrono::steady_clock::now();
	if (error)
		*error = {};
	RigProblem p;
	if (cold.empty() || views.empty()) {
		fail(error, CalibrationError::Code::TooFewViews, "a rig needs cameras and views");
		return std::nullopt;
	}
	const RigWarmStart *warm = usableWarmStart(warmStart, cold);
	const std::vector<CameraModel> &start = warm ? warm->cameras : cold;
	std::vector<std::array<double, 6>> camRef, refBoard;
	if (!viewPoses(pattern, start, views, warm, &p, error) || !startPoses(&p, warm, &camRef, &refBoard, error))
		return std::nullopt;
	// A view that gave no pose takes part through its instant's other views;
	// one whose instant no camera posed is left out.
	std::vector<RigView> used;
	std::vector<std::pair<int, std::string>> unposed;
	for (const RigView &v : views) {
		bool posed = false;
		for (int c = 0; c < p.cameras; ++c)
			posed = posed || p.rtCamBoard[c][v.instant].has_value();
		if (posed)
			used.push_back(v);
		else
			unposed.emplace_back(v.camera, v.view.name);
	}

	RigParameters x;
	x.camRef = std::move(camRef);
	x.refBoard = std::move(refBoard);
	for (const CameraModel &m : start)
		x.intr.push_back(m.params);
	// The outlier pass: every corner judged at the start, under its view's own
	// pose (its camera's own calibration puts a misread marker's corners tens
	// of px off, before they pull the instant's board; the instant's board
	// posed by another camera and carried through the rig's start would put
	// whole good views there where one view's pose is uncertain: a narrow lens,
	// a small board, a print off its nominal size), then again at each
	// solution, until the selection holds.
	std::vector<RigView> kept = used;
	int dropped = 0;
	double threshold = 0.0;
	if (options.outlierSigma > 0.0)
		kept = withoutOutliers(pattern, used, collectResult({}, start, x.intr, x.camRef, x.refBoard, p), options,
				       &dropped, &threshold, &p);
	RigSolve solve = solveRig(pattern, start, kept, options, p.instants, &x);
	RigCalibration r = collectResult(solve.summary, start, x.intr, x.camRef, x.refBoard, p);
	for (int round = 0; options.outlierSigma > 0.0 && round < kMaxOutlierRounds; ++round) {
		std::vector<RigView> next = withoutOutliers(pattern, used, r, options, &dropped, &threshold);
		if (sameCorners(next, kept))
			break;
		kept = std::move(next);
		solve = solveRig(pattern, start, kept, options, p.instants, &x);
		r = collectResult(solve.summary, start, x.intr, x.camRef, x.refBoard, p);
	}
	residualFigures(pattern, kept, &r);
	r.outliersDropped = dropped;
	r.outlierThresholdPx = threshold;
	r.unposedViews = std::move(unposed);
	r.summary.usable = r.summary.converged && std::isfinite(r.rms);
	if (options.computeCovariance)
		poseSigmas(solve, start, x, options, &r);
	r.summary.timeMs = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
	if (!r.summary.usable) {
		fail(error, CalibrationError::Code::SolveFailed, "the rig's solve did not converge: " + r.summary.termination);
		return std::nullopt;
	}
	return r;
}

} // namespace calibd
