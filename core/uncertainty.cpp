#include "uncertainty.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include <ceres/jet.h>
#include <ceres/rotation.h>
#include <Eigen/Dense>
#include <opencv2/calib3d.hpp>

#include "reprojection_cost.h"
#include "option_error.h"

namespace calibd {

namespace {

constexpr int kPose = 6;

bool finite(double v)
{
	return std::isfinite(v);
}

// Inverts the free block of a symmetric positive definite matrix. The fixed
// parameters get an identity block that is dropped afterwards, so that every
// step works on a fixed-size matrix.
bool invertFree(const IntrinsicMatrix &m, const IntrinsicMask &mask, IntrinsicMatrix *out)
{
	out->setZero();
	if (std::none_of(mask.begin(), mask.end(), [](bool b) { return b; }) || !m.allFinite())
		return false;
	// Scale to unit diagonal first: fx (~1e3 px) and k3 (~1) differ by many
	// orders of magnitude and an unscaled Cholesky loses the small ones.
	Eigen::Matrix<double, kIntrinsics, 1> d;
	for (int i = 0; i < kIntrinsics; i++) {
		if (mask[i] && !(m(i, i) > 0.0))
			return false;
		d(i) = mask[i] ? 1.0 / std::sqrt(m(i, i)) : 0.0;
	}
	IntrinsicMatrix scaled = d.asDiagonal() * (0.5 * (m + m.transpose())) * d.asDiagonal();
	for (int i = 0; i < kIntrinsics; i++)
		if (!mask[i])
			scaled(i, i) = 1.0;
	const Eigen::LLT<IntrinsicMatrix> llt(scaled);
	if (llt.info() != Eigen::Success)
		return false;
	*out = d.asDiagonal() * llt.solve(IntrinsicMatrix::Identity()) * d.asDiagonal();
	return out->allFinite();
}

} // namespace

IntrinsicMask freeIntrinsics(const Calibration &calib)
{
	IntrinsicMask mask{};
	bool any = false;
	if (calib.covariance.size() == static_cast<size_t>(kIntrinsics * kIntrinsics)) {
		for (int i = 0; i < kIntrinsics; i++) {
			const double d = calib.covariance[i * kIntrinsics + i];
			mask[i] = finite(d) && d > 0.0;
			any = any || mask[i];
		}
		if (any)
			return mask;
	}
	for (int i = 0; i < kIntrinsics; i++) {
		mask[i] = finite(calib.stddev[i]) && calib.stddev[i] > 0.0;
		any = any || mask[i];
	}
	if (any)
		return mask;
	return defaultFreeIntrinsics(calib.model);
}

IntrinsicMask defaultFreeIntrinsics(const CameraModel &model)
{
	IntrinsicMask mask{};
	for (int i = 0; i < kIntrinsics; i++)
		mask[i] = model.usesParameter(i) && i != CameraModel::Skew;
	return mask;
}

double pixelNoiseVariance(const Calibration &calib)
{
	constexpr double kFloor = 0.02 * 0.02;
	if (finite(calib.noiseVariance) && calib.noiseVariance > 0.0 && !calib.covariance.empty())
		return calib.noiseVariance;
	if (!finite(calib.rms) || calib.rms <= 0.0)
		return kFloor;
	return std::max(kFloor, calib.rms * calib.rms / 2.0);
}

namespace {

// IPPE under the model: OpenCV's own distortion for opencv5 and opencv8, the
// corners undistorted by the model for the fisheye, ds and eucm (those within 90 degrees
// of the axis: the others have no normalized coordinates).
bool solvePlanarPose(const CameraModel &model, const std::vector<cv::Point3f> &obj,
		     const std::vector<cv::Point2f> &corners, cv::Mat *rvec, cv::Mat *tvec)
{
	try {
		if (!lensSeesBehind(model.kind))
			return cv::solvePnP(obj, corners, model.cameraMatrix(), model.distortion(), *rvec, *tvec, false,
					    cv::SOLVEPNP_IPPE);
		std::vector<cv::Point3f> o;
		std::vector<cv::Point2d> xy;
		const double validRadius = model.validRadius();
		for (size_t i = 0; i < corners.size(); i++) {
			cv::Point2d n;
			if (model.undistort(corners[i], &n, validRadius)) {
				o.push_back(obj[i]);
				xy.push_back(n);
			}
		}
		return o.size() >= 4 &&
		       cv::solvePnP(o, xy, cv::Matx33d::eye(), cv::noArray(), *rvec, *tvec, false, cv::SOLVEPNP_IPPE);
	} catch (const cv::Exception &) {
		return false;
	}
}

} // namespace

std::optional<RtCamBoard> estimatePose(const CameraModel &model, const std::vector<cv::Point3d> &board,
				      const std::vector<cv::Point2f> &corners)
{
	if (board.size() != corners.size() || board.size() < 4)
		return std::nullopt;
	for (const auto &c : corners)
		if (!finite(c.x) || !finite(c.y))
			return std::nullopt;
	for (double p : model.params)
		if (!finite(p))
			return std::nullopt;
	if (!(model.fx() > 0.0) || !(model.fy() > 0.0))
		return std::nullopt;

	std::vector<cv::Point3f> obj(board.size());
	for (size_t i = 0; i < board.size(); i++)
		obj[i] = cv::Point3f(static_cast<float>(board[i].x), static_cast<float>(board[i].y),
				     static_cast<float>(board[i].z));
	cv::Mat rvec, tvec;
	if (!solvePlanarPose(model, obj, corners, &rvec, &tvec))
		return std::nullopt;
	RtCamBoard pose;
	for (int i = 0; i < 3; i++) {
		pose.rvec[i] = rvec.at<double>(i);
		pose.tvec[i] = tvec.at<double>(i);
	}
	if (!(pose.tvec[2] > 0.0))
		return std::nullopt;
	for (int i = 0; i < 3; i++)
		if (!finite(pose.rvec[i]) || !finite(pose.tvec[i]))
			return std::nullopt;
	return pose;
}

std::optional<RtCamBoard> estimatePoseRobust(const CameraModel &model, const std::vector<cv::Point3d> &board,
					    const std::vector<cv::Point2f> &corners, double inlierPx)
{
	const double f = std::sqrt(model.fx() * model.fy());
	if (board.size() != corners.size() || !(f > 0.0) || !finite(f))
		return std::nullopt;
	const double validRadius = model.validRadius();
	std::vector<cv::Point2d> plane, xy;
	for (size_t i = 0; i < corners.size(); i++) {
		cv::Point2d n;
		if (model.undistort(corners[i], &n, validRadius)) {
			plane.emplace_back(board[i].x, board[i].y);
			xy.push_back(n);
		}
	}
	if (plane.size() < 4)
		return std::nullopt;
	cv::Mat rvec, tvec;
	try {
		std::vector<uchar> inlier;
		if (cv::findHomography(plane, xy, cv::RANSAC, inlierPx / f, inlier, 2000, 0.999).empty())
			return std::nullopt;
		std::vector<cv::Point3d> obj;
		std::vector<cv::Point2d> img;
		for (size_t i = 0; i < inlier.size(); i++)
			if (inlier[i]) {
				obj.emplace_back(plane[i].x, plane[i].y, 0.0);
				img.push_back(xy[i]);
			}
		if (obj.size() < 4 ||
		    !cv::solvePnP(obj, img, cv::Matx33d::eye(), cv::noArray(), rvec, tvec, false, cv::SOLVEPNP_IPPE))
			return std::nullopt;
	} catch (const cv::Exception &) {
		return std::nullopt;
	}
	RtCamBoard pose;
	for (int i = 0; i < 3; i++) {
		pose.rvec[i] = rvec.at<double>(i);
		pose.tvec[i] = tvec.at<double>(i);
	}
	for (int i = 0; i < 3; i++)
		if (!finite(pose.rvec[i]) || !finite(pose.tvec[i]))
			return std::nullopt;
	if (!(pose.tvec[2] > 0.0))
		return std::nullopt;
	return pose;
}

bool viewInformation(const CameraModel &model, const RtCamBoard &pose, const std::vector<cv::Point3d> &board,
		     IntrinsicMatrix *info)
{
	if (board.empty())
		return false;
	// The solver's own closed-form Jacobian of the view's residuals.
	std::vector<ReprojectionCorner> corners(board.size());
	for (size_t i = 0; i < board.size(); i++) {
		if (board[i].z != 0.0)
			return false;
		corners[i] = { board[i].x, board[i].y, 0.0, 0.0 };
	}
	const ReprojectionCost cost(std::move(corners), model.kind);
	const Eigen::Index rows = 2 * static_cast<Eigen::Index>(board.size());
	const int n = model.parameterCount(); // the cost's intrinsics block
	using RowsOf = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
	RowsOf jIntr(rows, n), jPose(rows, kPose);
	Eigen::VectorXd residuals(rows);
	const double poseParams[kPose] = { pose.rvec[0], pose.rvec[1], pose.rvec[2],
					   pose.tvec[0], pose.tvec[1], pose.tvec[2] };
	const double *params[2] = { model.params.data(), poseParams };
	double *jacobians[2] = { jIntr.data(), jPose.data() };
	if (!cost.Evaluate(params, residuals.data(), jacobians) || !jIntr.allFinite() || !jPose.allFinite())
		return false;
	const Eigen::Matrix<double, kPose, kPose> C = jPose.transpose() * jPose;
	Eigen::LDLT<Eigen::Matrix<double, kPose, kPose>> ldlt(C);
	if (ldlt.info() != Eigen::Success || !(ldlt.vectorD().minCoeff() > 0.0))
		return false;
	using Block = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, kIntrinsics, kIntrinsics>;
	const Eigen::Matrix<double, kPose, Eigen::Dynamic, 0, kPose, kIntrinsics> PtA = jPose.transpose() * jIntr;
	Block S = jIntr.transpose() * jIntr;
	S.noalias() -= PtA.transpose() * ldlt.solve(PtA);
	info->setZero();
	info->topLeftCorner(n, n) = 0.5 * (S + S.transpose());
	return info->allFinite();
}

bool projectBoard(const CameraModel &model, const RtCamBoard &pose, const std::vector<cv::Point3d> &board,
		  std::vector<cv::Point2d> *pixels)
{
	pixels->resize(board.size());
	const double r[3] = { pose.rvec[0], pose.rvec[1], pose.rvec[2] };
	for (size_t i = 0; i < board.size(); i++) {
		const double pb[3] = { board[i].x, board[i].y, board[i].z };
		double pc[3];
		ceres::AngleAxisRotatePoint(r, pb, pc);
		for (int k = 0; k < 3; k++)
			pc[k] += pose.tvec[k];
		if (!lensSeesBehind(model.kind) && !(pc[2] > 1e-9))
			return false;
		double u, v;
		if (!CameraModel::projectCamera(model.kind, model.params.data(), pc, &u, &v) || !finite(u) || !finite(v))
			return false;
		(*pixels)[i] = { u, v };
	}
	return true;
}

bool covarianceFromInformation(const IntrinsicMatrix &info, const IntrinsicMask &mask, IntrinsicMatrix *cov)
{
	return invertFree(info, mask, cov);
}

bool informationFromCovariance(const IntrinsicMatrix &cov, const IntrinsicMask &mask, IntrinsicMatrix *info)
{
	return invertFree(cov, mask, info);
}

bool calibrationCovariance(const Calibration &calib, IntrinsicMatrix *cov)
{
	if (calib.covariance.size() != static_cast<size_t>(kIntrinsics * kIntrinsics))
		return false;
	for (int i = 0; i < kIntrinsics; i++)
		for (int j = 0; j < kIntrinsics; j++)
			(*cov)(i, j) = calib.covariance[i * kIntrinsics + j];
	if (!cov->allFinite())
		return false;
	for (int i = 0; i < kIntrinsics; i++)
		if ((*cov)(i, i) < 0.0)
			return false;
	return true;
}

cv::Point2d gridPixel(cv::Size imageSize, int cols, int rows, int c, int r)
{
	return { (c + 0.5) * imageSize.width / std::max(cols, 1) - 0.5,
		 (r + 0.5) * imageSize.height / std::max(rows, 1) - 0.5 };
}

bool UncertaintyOptions::isValid(std::string *error) const
{
	if (gridCols < 2 || gridRows < 2 || gridCols > 200 || gridRows > 200)
		return optionError(error, "uncertainty_grid", "must be between 2x2 and 200x200 points");
	if (!finite(workingDistance))
		return optionError(error, "working_distance_m", "must be finite");
	return true;
}

namespace {

// The ray through a grid pixel: (x, y, 1) for the OpenCV kinds, the unit ray
// for the fisheye, ds and eucm (which may point behind the image plane).
bool gridRay(const CameraModel &model, const cv::Point2d &px, double validRadius, cv::Vec3d *ray)
{
	if (lensSeesBehind(model.kind))
		return model.unprojectRay(px, ray, validRadius);
	cv::Point2d xy;
	if (!model.undistort(px, &xy, validRadius))
		return false;
	*ray = { xy.x, xy.y, 1.0 };
	return true;
}

} // namespace

namespace {

// d(u,v)/d(intrinsics) (J) and d(u,v)/d(a small rotation w of the ray,
// P' = P + w x P) (R) at the ray through pixel px. False where the ray is
// undefined or a derivative is not finite.
bool pixelJacobians(const CameraModel &model, const cv::Point2d &px, double validRadius,
		    Eigen::Matrix<double, 2, kIntrinsics> *J, Eigen::Matrix<double, 2, 3> *R)
{
	using Jet13 = ceres::Jet<double, kIntrinsics + 3>;
	Jet13 intr[kIntrinsics];
	for (int i = 0; i < kIntrinsics; i++)
		intr[i] = Jet13(model.params[i], i);
	const Jet13 wx(0.0, kIntrinsics), wy(0.0, kIntrinsics + 1), wz(0.0, kIntrinsics + 2);
	cv::Vec3d ray;
	if (!gridRay(model, px, validRadius, &ray))
		return false;
	const Jet13 X(ray[0]), Y(ray[1]), Z(ray[2]);
	const Jet13 pr[3] = { X + wy * Z - wz * Y, Y + wz * X - wx * Z, Z + wx * Y - wy * X };
	Jet13 u, v;
	if (!CameraModel::projectCamera(model.kind, intr, pr, &u, &v))
		return false;
	J->row(0) = u.v.head<kIntrinsics>().transpose();
	J->row(1) = v.v.head<kIntrinsics>().transpose();
	R->row(0) = u.v.tail<3>().transpose();
	R->row(1) = v.v.tail<3>().transpose();
	return J->allFinite() && R->allFinite();
}

} // namespace

ProjectionGrid::ProjectionGrid(const CameraModel &model, int cols, int rows, bool alignRotation,
			       const std::vector<cv::Point2d> &alignAt)
	: cols_(std::max(cols, 2)), rows_(std::max(rows, 2))
{
	jacobians_.reserve(cols_ * rows_);
	std::vector<Eigen::Matrix<double, 2, 3>> rot;
	const double validRadius = model.validRadius();
	Eigen::Matrix<double, 2, kIntrinsics> J;
	Eigen::Matrix<double, 2, 3> R;
	for (int r = 0; r < rows_; r++) {
		for (int c = 0; c < cols_; c++) {
			const cv::Point2d px = gridPixel(model.imageSize, cols_, rows_, c, r);
			if (!pixelJacobians(model, px, validRadius, &J, &R))
				continue;
			index_.push_back(r * cols_ + c);
			pixels_.push_back(px);
			jacobians_.push_back(J);
			rot.push_back(R);
		}
	}
	if (!alignRotation || jacobians_.size() < 3)
		return;
	// The rotation that best absorbs a perturbation d of the intrinsics at the
	// alignment pixels is w = -M d, M = (sum R^T R)^-1 sum R^T J; what is left
	// at each grid point is (J - R M) d.
	Eigen::Matrix3d RtR = Eigen::Matrix3d::Zero();
	Eigen::Matrix<double, 3, kIntrinsics> RtJ = Eigen::Matrix<double, 3, kIntrinsics>::Zero();
	int fitted = 0;
	for (const cv::Point2d &px : alignAt) {
		if (!pixelJacobians(model, px, validRadius, &J, &R))
			continue;
		RtR += R.transpose() * R;
		RtJ += R.transpose() * J;
		fitted++;
	}
	if (fitted < 3) { // no pixels given (or too few the model maps): the grid
		RtR.setZero();
		RtJ.setZero();
		for (size_t i = 0; i < jacobians_.size(); i++) {
			RtR += rot[i].transpose() * rot[i];
			RtJ += rot[i].transpose() * jacobians_[i];
		}
	}
	Eigen::LDLT<Eigen::Matrix3d> ldlt(RtR);
	if (ldlt.info() != Eigen::Success || !(ldlt.vectorD().minCoeff() > 0.0))
		return;
	const Eigen::Matrix<double, 3, kIntrinsics> M = ldlt.solve(RtJ);
	for (size_t i = 0; i < jacobians_.size(); i++)
		jacobians_[i] -= rot[i] * M;
	aligned_ = true;
}

namespace {

double worstDirectionSigma(const Eigen::Matrix2d &c)
{
	const double a = c(0, 0), b = 0.5 * (c(0, 1) + c(1, 0)), d = c(1, 1);
	const double half = 0.5 * (a + d);
	const double rad = std::sqrt(0.25 * (a - d) * (a - d) + b * b);
	return std::sqrt(std::max(0.0, half + rad));
}

} // namespace

void ProjectionGrid::summary(const IntrinsicMatrix &cov, double *worst, double *mean) const
{
	double w = 0.0, sum = 0.0;
	for (const auto &J : jacobians_) {
		const Eigen::Matrix2d c = J * cov * J.transpose();
		const double s = worstDirectionSigma(c);
		w = std::max(w, s);
		sum += s;
	}
	*worst = w;
	*mean = jacobians_.empty() ? 0.0 : sum / jacobians_.size();
}

ProjectionUncertainty ProjectionGrid::evaluate(const IntrinsicMatrix &cov) const
{
	ProjectionUncertainty out;
	out.gridCols = cols_;
	out.gridRows = rows_;
	out.rotationAligned = aligned_;
	out.grid.assign(cols_ * rows_, std::numeric_limits<double>::quiet_NaN());
	if (jacobians_.empty() || !cov.allFinite())
		return out;
	double sum = 0.0;
	for (size_t i = 0; i < jacobians_.size(); i++) {
		const Eigen::Matrix2d c = jacobians_[i] * cov * jacobians_[i].transpose();
		const double s = worstDirectionSigma(c);
		out.grid[index_[i]] = s;
		sum += s;
		if (s > out.worstPx) {
			out.worstPx = s;
			out.worstAt = pixels_[i];
		}
	}
	out.meanPx = sum / jacobians_.size();
	out.valid = true;
	return out;
}

std::vector<cv::Point2d> alignmentPixels(const Calibration &calib, size_t maxPoints)
{
	std::vector<cv::Point2d> out;
	const std::vector<cv::Point3d> board = calib.pattern.boardPoints();
	if (calib.poses.empty() || board.empty())
		return out;
	const size_t total = calib.poses.size() * board.size();
	const size_t step = std::max<size_t>(1, (total + std::max<size_t>(maxPoints, 1) - 1) / std::max<size_t>(maxPoints, 1));
	const cv::Rect2d image(0.0, 0.0, calib.model.imageSize.width, calib.model.imageSize.height);
	std::vector<cv::Point2d> px;
	size_t k = 0;
	for (const RtCamBoard &pose : calib.poses) {
		if (!projectBoard(calib.model, pose, board, &px))
			continue;
		for (const cv::Point2d &p : px)
			if (k++ % step == 0 && image.contains(p))
				out.push_back(p);
	}
	return out;
}

double medianBoardDistance(const Calibration &calib)
{
	std::vector<double> d;
	for (const auto &p : calib.poses) {
		const double n = cv::norm(p.tvec);
		if (finite(n) && n > 0.0)
			d.push_back(n);
	}
	if (d.empty())
		return 0.0;
	std::nth_element(d.begin(), d.begin() + d.size() / 2, d.end());
	return d[d.size() / 2];
}

ProjectionUncertainty projectionUncertainty(const Calibration &calib, const UncertaintyOptions &options)
{
	ProjectionUncertainty out;
	std::string why;
	IntrinsicMatrix cov;
	if (!options.isValid(&why) || !calibrationCovariance(calib, &cov))
		return out;
	CameraModel model = calib.model;
	ProjectionGrid grid(model, options.gridCols, options.gridRows, options.alignRotation, alignmentPixels(calib));
	out = grid.evaluate(cov);
	out.distance = options.workingDistance > 0.0 ? options.workingDistance : medianBoardDistance(calib);
	return out;
}

bool currentInformation(const Calibration &calib, const PatternSpec &pattern, const std::vector<View> &kept,
			const IntrinsicMask &mask, IntrinsicMatrix *info)
{
	const double noise = pixelNoiseVariance(calib);
	// A kept view's own board points (a partial view's subset); the whole board
	// for a view not kept.
	auto boardOf = [&](const std::string &name) {
		for (const auto &view : kept)
			if (view.frameName == name && pattern.validCornerIds(view.ids, view.corners.size()))
				return pattern.boardPoints(view.ids);
		return pattern.boardPoints();
	};
	IntrinsicMatrix cov;
	bool have = calibrationCovariance(calib, &cov) && informationFromCovariance(cov, mask, info);
	if (!have && calib.poses.size() == calib.viewNames.size() && !calib.poses.empty()) {
		info->setZero();
		int used = 0;
		IntrinsicMatrix v;
		for (size_t i = 0; i < calib.poses.size(); ++i) {
			if (viewInformation(calib.model, calib.poses[i], boardOf(calib.viewNames[i]), &v)) {
				*info += v / noise;
				used++;
			}
		}
		have = used > 0;
	}
	if (!have)
		return false;

	IntrinsicMatrix v;
	auto listed = [](const std::vector<std::string> &names, const std::string &name) {
		return std::find(names.begin(), names.end(), name) != names.end();
	};
	for (const auto &view : kept) {
		// Views the calibration used are in its covariance; views its outlier
		// pass dropped bring no information.
		if (listed(calib.viewNames, view.frameName) || listed(calib.droppedViews, view.frameName))
			continue;
		if (!pattern.validCornerIds(view.ids, view.corners.size()))
			continue;
		const std::vector<cv::Point3d> board = pattern.boardPoints(view.ids);
		const auto pose = estimatePose(calib.model, board, view.corners);
		if (pose && viewInformation(calib.model, *pose, board, &v))
			*info += v / noise;
	}
	return info->allFinite();
}

} // namespace calibd
