#include "homography.h"

#include <algorithm>
#include <cmath>

#include <Eigen/Dense>

namespace calibd {

namespace {

// Hartley normalization: translate the centroid to the origin and scale so the
// mean distance from it is sqrt(2). Fails for coincident points.
bool normalization(const std::vector<cv::Point2d> &pts, Eigen::Matrix3d *T)
{
	double mx = 0.0, my = 0.0;
	for (const auto &p : pts) {
		mx += p.x;
		my += p.y;
	}
	mx /= pts.size();
	my /= pts.size();
	double meanDist = 0.0;
	for (const auto &p : pts)
		meanDist += std::hypot(p.x - mx, p.y - my);
	meanDist /= pts.size();
	if (!std::isfinite(meanDist) || meanDist <= 0.0)
		return false;
	const double s = std::sqrt(2.0) / meanDist;
	*T << s, 0.0, -s * mx,
	      0.0, s, -s * my,
	      0.0, 0.0, 1.0;
	return true;
}

// True when the normalized points span two dimensions (not all on one line).
bool spansPlane(const std::vector<cv::Point2d> &pts, const Eigen::Matrix3d &T)
{
	Eigen::Matrix2d C = Eigen::Matrix2d::Zero();
	for (const auto &p : pts) {
		const Eigen::Vector2d q = (T * Eigen::Vector3d(p.x, p.y, 1.0)).head<2>();
		C += q * q.transpose();
	}
	C /= pts.size();
	// After normalization the trace is about 2; a line leaves one eigenvalue ~0.
	Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> es(C);
	return es.eigenvalues()(0) > 1e-10 * es.eigenvalues()(1);
}

} // namespace

std::optional<cv::Matx33d> estimateHomography(const std::vector<cv::Point2d> &board,
					      const std::vector<cv::Point2d> &image)
{
	const size_t n = board.size();
	if (n < 4 || image.size() != n)
		return std::nullopt;
	for (size_t i = 0; i < n; ++i) {
		if (!std::isfinite(board[i].x) || !std::isfinite(board[i].y) ||
		    !std::isfinite(image[i].x) || !std::isfinite(image[i].y))
			return std::nullopt;
	}

	Eigen::Matrix3d Tb, Ti;
	if (!normalization(board, &Tb) || !normalization(image, &Ti))
		return std::nullopt;
	if (!spansPlane(board, Tb) || !spansPlane(image, Ti))
		return std::nullopt;

	// Two rows per correspondence (seed eqs. 16-18) on normalized points,
	// accumulated into L^T L: its eigenvector of the smallest eigenvalue is the
	// right singular vector of L of the smallest singular value (as OpenCV's
	// findHomography solves it), without the SVD of a 2n x 9 matrix, which was
	// most of a fisheye's start.
	Eigen::Matrix<double, 9, 9> LtL = Eigen::Matrix<double, 9, 9>::Zero();
	for (size_t i = 0; i < n; ++i) {
		const Eigen::Vector3d b = Tb * Eigen::Vector3d(board[i].x, board[i].y, 1.0);
		const Eigen::Vector3d m = Ti * Eigen::Vector3d(image[i].x, image[i].y, 1.0);
		const double X = b.x(), Y = b.y(), u = m.x(), v = m.y();
		Eigen::Matrix<double, 9, 1> r1, r2;
		r1 << X, Y, 1.0, 0.0, 0.0, 0.0, -u * X, -u * Y, -u;
		r2 << 0.0, 0.0, 0.0, X, Y, 1.0, -v * X, -v * Y, -v;
		LtL.noalias() += r1 * r1.transpose();
		LtL.noalias() += r2 * r2.transpose();
	}
	const Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, 9, 9>> eig(LtL);
	if (eig.info() != Eigen::Success)
		return std::nullopt;
	// Ascending eigenvalues (squared singular values of L). One null vector
	// only: the second smallest must stand clear (a singular value ratio of
	// 1e-7; L^T L's own rounding is 1e-16 of the largest).
	const auto &ev = eig.eigenvalues();
	if (!(ev(1) > 1e-14 * ev(8)))
		return std::nullopt;

	const Eigen::Matrix<double, 9, 1> h = eig.eigenvectors().col(0);
	Eigen::Matrix3d Hn;
	Hn << h(0), h(1), h(2), h(3), h(4), h(5), h(6), h(7), h(8);
	Eigen::Matrix3d H = Ti.inverse() * Hn * Tb;
	if (std::abs(H(2, 2)) > 1e-12 * H.norm())
		H /= H(2, 2);
	else
		H /= H.norm();
	if (!H.allFinite())
		return std::nullopt;

	cv::Matx33d out;
	for (int r = 0; r < 3; ++r)
		for (int c = 0; c < 3; ++c)
			out(r, c) = H(r, c);
	return out;
}

} // namespace calibd
