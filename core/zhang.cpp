#include "zhang.h"

#include <algorithm>
#include <cmath>

#include <Eigen/Dense>
#include <opencv2/calib3d.hpp>

namespace calibd {

namespace {

Eigen::Matrix3d toEigen(const cv::Matx33d &m)
{
	Eigen::Matrix3d e;
	for (int r = 0; r < 3; ++r)
		for (int c = 0; c < 3; ++c)
			e(r, c) = m(r, c);
	return e;
}

// Zhang's v_ij for columns i, j of H (0-based), acting on
// b = (B11, B12, B22, B13, B23, B33).
Eigen::Matrix<double, 1, 6> vij(const Eigen::Matrix3d &H, int i, int j)
{
	const Eigen::Vector3d hi = H.col(i), hj = H.col(j);
	Eigen::Matrix<double, 1, 6> v;
	v << hi(0) * hj(0),
	     hi(0) * hj(1) + hi(1) * hj(0),
	     hi(1) * hj(1),
	     hi(2) * hj(0) + hi(0) * hj(2),
	     hi(2) * hj(1) + hi(1) * hj(2),
	     hi(2) * hj(2);
	return v;
}

std::optional<cv::Matx33d> fail(std::string *error, const std::string &why)
{
	if (error)
		*error = "degenerate: " + why;
	return std::nullopt;
}

// Pixel coordinates make the entries of H span many orders of magnitude.
// The system is conditioned with N = diag(1/s, 1/s, 1), s the typical image
// coordinate of the board origins: K' = N K is estimated from N H. Returns s,
// or 0 when a homography is not finite.
double conditioningScale(const std::vector<cv::Matx33d> &homographies)
{
	std::vector<double> mags;
	for (const auto &Hc : homographies) {
		const Eigen::Matrix3d H = toEigen(Hc);
		if (!H.allFinite())
			return 0.0;
		if (std::abs(H(2, 2)) > 0.0)
			mags.push_back(std::max(std::abs(H(0, 2) / H(2, 2)), std::abs(H(1, 2) / H(2, 2))));
	}
	double s = 1.0;
	if (!mags.empty()) {
		std::nth_element(mags.begin(), mags.begin() + mags.size() / 2, mags.end());
		s = mags[mags.size() / 2];
	}
	if (!std::isfinite(s) || s < 1e-6)
		s = 1.0;
	return s;
}

// K from b = (B11, B12, B22, B13, B23, B33), B = K^-T K^-1 up to scale
// (Zhang's appendix B).
Eigen::Matrix3d intrinsicsFromB(const Eigen::Matrix<double, 6, 1> &b, bool fixSkew)
{
	const double B11 = b(0), B12 = b(1), B22 = b(2), B13 = b(3), B23 = b(4), B33 = b(5);
	const double den = B11 * B22 - B12 * B12;
	const double v0 = (B12 * B13 - B11 * B23) / den;
	const double lambda = B33 - (B13 * B13 + v0 * (B12 * B13 - B11 * B23)) / B11;
	const double alpha = std::sqrt(lambda / B11);
	const double beta = std::sqrt(lambda * B11 / den);
	const double gamma = fixSkew ? 0.0 : -B12 * alpha * alpha * beta / lambda;
	const double u0 = gamma * v0 / beta - B13 * alpha * alpha / lambda;
	Eigen::Matrix3d Kn;
	Kn << alpha, gamma, u0,
	      0.0, beta, v0,
	      0.0, 0.0, 1.0;
	return Kn;
}

} // namespace

std::optional<cv::Matx33d> zhangIntrinsics(const std::vector<cv::Matx33d> &homographies, bool fixSkew,
					   std::string *error)
{
	const size_t minViews = fixSkew ? 2 : 3;
	if (homographies.size() < minViews)
		return fail(error, "the closed form needs at least " + std::to_string(minViews) + " views, got " +
					   std::to_string(homographies.size()));

	const double s = conditioningScale(homographies);
	if (!(s > 0.0))
		return fail(error, "non-finite homography");
	const Eigen::Matrix3d N = Eigen::Vector3d(1.0 / s, 1.0 / s, 1.0).asDiagonal();

	const int rows = 2 * static_cast<int>(homographies.size()) + (fixSkew ? 1 : 0);
	Eigen::MatrixXd V = Eigen::MatrixXd::Zero(std::max(rows, 6), 6);
	int r = 0;
	double maxRow = 0.0;
	for (const auto &Hc : homographies) {
		Eigen::Matrix3d H = N * toEigen(Hc);
		const double norm = H.norm();
		if (!(norm > 0.0))
			return fail(error, "zero homography");
		H /= norm;
		V.row(r++) = vij(H, 0, 1);
		V.row(r++) = vij(H, 0, 0) - vij(H, 1, 1);
		maxRow = std::max({ maxRow, V.row(r - 2).norm(), V.row(r - 1).norm() });
	}
	if (fixSkew) {
		// B12 = 0 <=> skew = 0; weighted so it holds far tighter than the data rows.
		V(r++, 1) = 1e3 * std::max(maxRow, 1.0);
	}

	Eigen::JacobiSVD<Eigen::MatrixXd> svd(V, Eigen::ComputeFullV);
	const auto &sv = svd.singularValues();
	// A unique b needs a one-dimensional null space: sv(4) well above zero.
	if (!(sv(4) > 1e-9 * sv(0)))
		return fail(error, "the views do not constrain K (boards parallel to each other or to the "
				   "image plane, or the same pose repeated)");

	Eigen::Matrix<double, 6, 1> b = svd.matrixV().col(5);
	if (b(0) < 0.0)
		b = -b;
	Eigen::Matrix3d B;
	B << b(0), b(1), b(3),
	     b(1), b(2), b(4),
	     b(3), b(4), b(5);
	Eigen::LLT<Eigen::Matrix3d> llt(B);
	if (llt.info() != Eigen::Success)
		return fail(error, "B = K^-T K^-1 is not positive definite (views too close to parallel or noise "
				   "dominates)");

	const Eigen::Matrix3d Kn = intrinsicsFromB(b, fixSkew);
	const Eigen::Matrix3d K = N.inverse() * Kn;
	if (!K.allFinite() || !(K(0, 0) > 0.0) || !(K(1, 1) > 0.0))
		return fail(error, "closed-form K is not finite or has non-positive focal lengths");

	cv::Matx33d out;
	for (int i = 0; i < 3; ++i)
		for (int j = 0; j < 3; ++j)
			out(i, j) = K(i, j);
	return out;
}

RtCamBoard poseFromHomography(const cv::Matx33d &Kc, const cv::Matx33d &Hc)
{
	const Eigen::Matrix3d Kinv = toEigen(Kc).inverse();
	const Eigen::Matrix3d H = toEigen(Hc);
	const Eigen::Vector3d a1 = Kinv * H.col(0);
	const Eigen::Vector3d a2 = Kinv * H.col(1);
	const Eigen::Vector3d a3 = Kinv * H.col(2);

	double lambda = 1.0 / a1.norm();
	// The board is in front of the camera: t_z > 0.
	if (a3(2) * lambda < 0.0)
		lambda = -lambda;

	const Eigen::Vector3d r1 = lambda * a1;
	const Eigen::Vector3d r2 = lambda * a2;
	const Eigen::Vector3d t = lambda * a3;
	Eigen::Matrix3d Q;
	Q.col(0) = r1;
	Q.col(1) = r2;
	Q.col(2) = r1.cross(r2);

	// Nearest rotation (Frobenius): U V^T, with the determinant forced to +1.
	Eigen::JacobiSVD<Eigen::Matrix3d> svd(Q, Eigen::ComputeFullU | Eigen::ComputeFullV);
	Eigen::Matrix3d D = Eigen::Matrix3d::Identity();
	if ((svd.matrixU() * svd.matrixV().transpose()).determinant() < 0.0)
		D(2, 2) = -1.0;
	const Eigen::Matrix3d R = svd.matrixU() * D * svd.matrixV().transpose();

	cv::Matx33d Rc;
	for (int i = 0; i < 3; ++i)
		for (int j = 0; j < 3; ++j)
			Rc(i, j) = R(i, j);
	RtCamBoard pose;
	cv::Rodrigues(Rc, pose.rvec);
	pose.tvec = { t(0), t(1), t(2) };
	return pose;
}

} // namespace calibd
