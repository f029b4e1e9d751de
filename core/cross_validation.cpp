#include "cross_validation.h"

#include <cmath>

#include <ceres/ceres.h>

#include <ceres/jet.h>
#include <ceres/rotation.h>
#include <Eigen/Dense>
#include <opencv2/calib3d.hpp>

#include "reprojection_cost.h"
#include "uncertainty.h"

namespace calibd {

namespace {

// Least-squares pose of one view under fixed intrinsics, from `pose`, on the
// model's own residuals (the intrinsics block held constant, so only the
// pose's Jacobian is evaluated).
bool refinePose(const CameraModel &model, const std::vector<cv::Point3d> &board,
		const std::vector<cv::Point2f> &corners, RtCamBoard *pose)
{
	std::vector<ReprojectionCorner> c;
	for (size_t i = 0; i < board.size(); i++)
		c.push_back({ board[i].x, board[i].y, corners[i].x, corners[i].y });
	std::array<double, CameraModel::kIntrinsicCount> intr = model.params;
	double p[6] = { pose->rvec[0], pose->rvec[1], pose->rvec[2], pose->tvec[0], pose->tvec[1], pose->tvec[2] };
	ceres::Problem problem;
	problem.AddResidualBlock(ReprojectionCost::create(std::move(c), model.kind).release(), nullptr, intr.data(), p);
	problem.SetParameterBlockConstant(intr.data());
	ceres::Solver::Options so;
	so.linear_solver_type = ceres::DENSE_QR;
	so.logging_type = ceres::SILENT;
	so.max_num_iterations = 50;
	ceres::Solver::Summary summary;
	ceres::Solve(so, &problem, &summary);
	if (summary.termination_type == ceres::FAILURE)
		return false;
	*pose = { { p[0], p[1], p[2] }, { p[3], p[4], p[5] } };
	return std::isfinite(p[0] + p[1] + p[2] + p[3] + p[4] + p[5]) && p[5] > 0.0;
}

// The pose `poses` kept for the view at `place`, if it is still that view.
std::optional<RtCamBoard> keptPose(const HeldOutPoses *poses, size_t place, const ViewObservation &v)
{
	if (!poses || place >= poses->byPlace.size() || !poses->byPlace[place] || v.imagePoints.empty())
		return std::nullopt;
	const HeldOutPoses::Entry &e = *poses->byPlace[place];
	if (e.corners != v.imagePoints.size() || e.first != v.imagePoints.front())
		return std::nullopt;
	return e.pose;
}

} // namespace

double heldOutRms(const CameraModel &model, const PatternSpec &pattern, const std::vector<ViewObservation> &views,
		  HeldOutPoses *poses)
{
	double sum = 0.0;
	long n = 0;
	std::vector<cv::Point2d> px;
	HeldOutPoses next;
	next.byPlace.resize(views.size());
	for (size_t place = 0; place < views.size(); ++place) {
		const ViewObservation &v = views[place];
		if (!pattern.validCornerIds(v.ids, v.imagePoints.size()))
			continue;
		const std::vector<cv::Point3d> board = pattern.boardPoints(v.ids);
		std::optional<RtCamBoard> pose = keptPose(poses, place, v);
		RtCamBoard refined;
		// A kept pose that no longer converges is started again from PnP.
		if (!pose || !refinePose(model, board, v.imagePoints, &(refined = *pose))) {
			pose = estimatePose(model, board, v.imagePoints);
			if (!pose || !refinePose(model, board, v.imagePoints, &(refined = *pose)))
				continue;
		}
		if (!projectBoard(model, refined, board, &px))
			continue;
		next.byPlace[place] = HeldOutPoses::Entry{ v.imagePoints.front(), v.imagePoints.size(), refined };
		for (size_t i = 0; i < px.size(); i++) {
			const double dx = px[i].x - v.imagePoints[i].x, dy = px[i].y - v.imagePoints[i].y;
			sum += dx * dx + dy * dy;
			n++;
		}
	}
	if (poses)
		*poses = std::move(next);
	return n > 0 ? std::sqrt(sum / n) : -1.0;
}

namespace {

// The pixels of `at` whose rays `a` defines, and those rays.
void raysOf(const CameraModel &a, const std::vector<cv::Point2d> &at, std::vector<cv::Point2d> *px,
	    std::vector<cv::Vec3d> *rays)
{
	const double validRadius = a.validRadius();
	for (const cv::Point2d &u : at) {
		cv::Point2d xy;
		cv::Vec3d ray;
		if (lensSeesBehind(a.kind) ? a.unprojectRay(u, &ray, validRadius) : a.undistort(u, &xy, validRadius)) {
			px->push_back(u);
			rays->push_back(lensSeesBehind(a.kind) ? ray : cv::Vec3d(xy.x, xy.y, 1.0));
		}
	}
}

// project_b(rot(omega) ray_i) - px_i; with JtJ and Jtr of omega when asked.
void rotatedDifferences(const CameraModel &b, const double omega[3], const std::vector<cv::Point2d> &px,
			const std::vector<cv::Vec3d> &rays, std::vector<cv::Point2d> *diffs, Eigen::Matrix3d *JtJ = nullptr,
			Eigen::Vector3d *Jtr = nullptr)
{
	using Jet3 = ceres::Jet<double, 3>;
	Jet3 intr[CameraModel::kIntrinsicCount];
	for (int i = 0; i < CameraModel::kIntrinsicCount; i++)
		intr[i] = Jet3(b.params[i]);
	if (JtJ) {
		JtJ->setZero();
		Jtr->setZero();
	}
	diffs->assign(px.size(), { 0.0, 0.0 });
	const Jet3 w[3] = { Jet3(omega[0], 0), Jet3(omega[1], 1), Jet3(omega[2], 2) };
	for (size_t i = 0; i < px.size(); i++) {
		const Jet3 p[3] = { Jet3(rays[i][0]), Jet3(rays[i][1]), Jet3(rays[i][2]) };
		Jet3 q[3];
		ceres::AngleAxisRotatePoint(w, p, q);
		Jet3 u(std::nan("")), v(std::nan(""));
		CameraModel::projectCamera(b.kind, intr, q, &u, &v);
		(*diffs)[i] = { u.a - px[i].x, v.a - px[i].y };
		if (!JtJ || !std::isfinite(u.a) || !std::isfinite(v.a))
			continue;
		Eigen::Matrix<double, 2, 3> J;
		J.row(0) = u.v.transpose();
		J.row(1) = v.v.transpose();
		*JtJ += J.transpose() * J;
		*Jtr += J.transpose() * Eigen::Vector2d((*diffs)[i].x, (*diffs)[i].y);
	}
}

} // namespace

bool projectionDifferences(const CameraModel &a, const CameraModel &b, int cols, int rows, bool alignRotation,
			   std::vector<cv::Point2d> *pixels, std::vector<cv::Point2d> *diffs,
			   const std::vector<cv::Point2d> &alignAt)
{
	cols = std::max(cols, 2);
	rows = std::max(rows, 2);
	std::vector<cv::Point2d> grid, px, fitPx;
	for (int r = 0; r < rows; r++)
		for (int c = 0; c < cols; c++)
			grid.push_back(gridPixel(a.imageSize, cols, rows, c, r));
	std::vector<cv::Vec3d> rays, fitRays;
	raysOf(a, grid, &px, &rays);
	if (px.empty())
		return false;
	if (!alignAt.empty())
		raysOf(a, alignAt, &fitPx, &fitRays);
	const bool onGrid = fitPx.size() < 3;

	// Gauss-Newton on the rotation (angle-axis) of the rays.
	double omega[3] = { 0.0, 0.0, 0.0 };
	Eigen::Matrix3d JtJ;
	Eigen::Vector3d Jtr;
	std::vector<cv::Point2d> fitDiffs;
	for (int it = 0; alignRotation && it < 8; it++) {
		rotatedDifferences(b, omega, onGrid ? px : fitPx, onGrid ? rays : fitRays, &fitDiffs, &JtJ, &Jtr);
		Eigen::LDLT<Eigen::Matrix3d> ldlt(JtJ);
		if (ldlt.info() != Eigen::Success || !(ldlt.vectorD().minCoeff() > 0.0))
			break;
		const Eigen::Vector3d step = ldlt.solve(Jtr);
		if (!step.allFinite())
			break;
		for (int k = 0; k < 3; k++)
			omega[k] -= step[k];
		if (step.norm() < 1e-12)
			break;
	}
	rotatedDifferences(b, omega, px, rays, diffs);
	*pixels = std::move(px);
	for (const auto &d : *diffs)
		if (!std::isfinite(d.x) || !std::isfinite(d.y))
			return false;
	return true;
}

void summarizeDifferences(const std::vector<cv::Point2d> &pixels, const std::vector<cv::Point2d> &diffs, double *mean,
			  double *worst, cv::Point2d *worstAt)
{
	double sum = 0.0;
	*worst = 0.0;
	for (size_t i = 0; i < diffs.size(); i++) {
		const double n = std::hypot(diffs[i].x, diffs[i].y);
		sum += n;
		if (n >= *worst) {
			*worst = n;
			*worstAt = pixels[i];
		}
	}
	*mean = diffs.empty() ? 0.0 : sum / diffs.size();
}

bool modelDifference(const CameraModel &a, const CameraModel &b, int cols, int rows, bool alignRotation,
		     double *mean, double *worst, cv::Point2d *worstAt, const std::vector<cv::Point2d> &alignAt)
{
	std::vector<cv::Point2d> px, d;
	if (!projectionDifferences(a, b, cols, rows, alignRotation, &px, &d, alignAt))
		return false;
	summarizeDifferences(px, d, mean, worst, worstAt);
	return true;
}

std::vector<cv::Point2d> seenPixels(const std::vector<ViewObservation> &views)
{
	std::vector<cv::Point2d> seen;
	size_t corners = 0;
	for (const ViewObservation &v : views)
		corners += v.imagePoints.size();
	const size_t step = std::max<size_t>(1, corners / 400);
	size_t k = 0;
	for (const ViewObservation &v : views)
		for (const cv::Point2f &p : v.imagePoints)
			if (k++ % step == 0)
				seen.emplace_back(p.x, p.y);
	return seen;
}

namespace {

// The difference's 1-sigma from the halves' covariances (CrossValidation::predicted).
void predictDifference(const Calibration &a, const Calibration &b, const CameraModel &ma,
		       const std::vector<cv::Point2d> &seen, const CrossValidationOptions &options, CrossValidation *out)
{
	IntrinsicMatrix ca, cb;
	if (!calibrationCovariance(a, &ca) || !calibrationCovariance(b, &cb) || !(ca.trace() > 0.0) ||
	    !(cb.trace() > 0.0))
		return;
	const ProjectionGrid grid(ma, options.gridCols, options.gridRows, options.alignRotation, seen);
	const ProjectionUncertainty u = grid.evaluate(ca + cb);
	out->predicted = u.valid;
	out->predictedMeanDiffPx = u.meanPx;
	out->predictedWorstDiffPx = u.worstPx;
}

} // namespace

CrossValidation crossValidate(const Calibrator &calibrator, const PatternSpec &pattern, cv::Size imageSize,
			      const std::vector<ViewObservation> &views, const CrossValidationOptions &options,
			      const std::atomic<bool> *cancel)
{
	CrossValidation out;
	std::vector<ViewObservation> even, odd;
	for (size_t i = 0; i < views.size(); i++)
		(i % 2 ? odd : even).push_back(views[i]);
	out.evenViews = static_cast<int>(even.size());
	out.oddViews = static_cast<int>(odd.size());
	const int need = std::max({ options.minViewsPerHalf, calibrator.options().minViews, 3 });
	if (out.evenViews < need || out.oddViews < need) {
		out.error = "needs at least " + std::to_string(2 * need) + " views, have " + std::to_string(views.size());
		return out;
	}

	CalibrationError err;
	const auto a = calibrator.calibrate(pattern, imageSize, even, &err, nullptr, cancel);
	if (!a) {
		out.error = "even half: " + err.message;
		return out;
	}
	const auto b = calibrator.calibrate(pattern, imageSize, odd, &err, nullptr, cancel);
	if (!b) {
		out.error = "odd half: " + err.message;
		return out;
	}
	out.rmsEven = a->rms;
	out.rmsOdd = b->rms;
	CameraModel ma = a->model, mb = b->model;
	ma.imageSize = mb.imageSize = imageSize;
	const std::vector<cv::Point2d> seen = seenPixels(views);
	predictDifference(*a, *b, ma, seen, options, &out);
	if (!modelDifference(ma, mb, options.gridCols, options.gridRows, options.alignRotation, &out.meanDiffPx,
			     &out.worstDiffPx, &out.worstAt, seen)) {
		out.error = "the two models do not map the image grid";
		return out;
	}
	out.rmsEvenUnderOdd = heldOutRms(mb, pattern, even);
	out.rmsOddUnderEven = heldOutRms(ma, pattern, odd);
	if (out.rmsEvenUnderOdd < 0.0 || out.rmsOddUnderEven < 0.0) {
		out.error = "no pose for the held-out views";
		return out;
	}
	out.valid = true;
	return out;
}

} // namespace calibd
