#include "corner_integrity.h"

#include <algorithm>
#include <cmath>

#include <Eigen/Dense>

namespace calibd {

namespace {

constexpr int kRadius = 2;       // the 5x5 block around a corner
constexpr size_t kMinPoints = 6; // fewer neighbours predict nothing reliable

// Terms of the fit in a grid offset (x, y): 1, x, y, xy, then x^2 and y^2
// where the block spans three columns or rows (a board of two rows has no
// curvature across them to fit).
void fitTerms(double x, double y, bool curvedX, bool curvedY, double *t)
{
	int n = 0;
	t[n++] = 1.0;
	t[n++] = x;
	t[n++] = y;
	t[n++] = x * y;
	if (curvedX)
		t[n++] = x * x;
	if (curvedY)
		t[n] = y * y;
}

} // namespace

// The neighbours' image positions as a quadratic of their grid offsets, fitted
// by least squares and evaluated at the corner (offset 0). A homography holds
// exactly for a board seen without distortion; over a 5x5 block the quadratic
// holds as well under perspective and follows the bend of strong distortion
// too, which a homography does not: on rendered views through a 200-degree
// fisheye the true corners lie within 0.11 of the spacing of the quadratic's
// prediction and up to 0.35 of the homography's (0.018 and 0.047 through a
// wide rational lens).
GridPrediction predictCorner(const std::vector<cv::Point2f> &corners, int cols, int rows, int k,
			     const std::vector<bool> &excluded)
{
	GridPrediction out;
	if (cols <= 0 || rows <= 0 || k < 0 || k >= cols * rows || corners.size() != static_cast<size_t>(cols * rows))
		return out;
	const int p0 = k % cols, q0 = k / cols;
	const int pLo = std::max(0, p0 - kRadius), pHi = std::min(cols - 1, p0 + kRadius);
	const int qLo = std::max(0, q0 - kRadius), qHi = std::min(rows - 1, q0 + kRadius);
	std::vector<std::pair<cv::Point, cv::Point2f>> near; // (grid offset, image position)
	for (int q = qLo; q <= qHi; ++q)
		for (int p = pLo; p <= pHi; ++p) {
			const int j = q * cols + p;
			if (j != k && (excluded.empty() || !excluded[j]))
				near.push_back({ { p - p0, q - q0 }, corners[j] });
		}
	if (near.size() < kMinPoints)
		return out;
	// The curvature terms only with two equations to spare (a board corner
	// with a neighbour left out is predicted bilinearly).
	const bool spare = near.size() >= 8;
	const bool curvedX = spare && pHi - pLo >= 2, curvedY = spare && qHi - qLo >= 2;
	using Normal = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, 6, 6>;
	using Rhs = Eigen::Matrix<double, Eigen::Dynamic, 2, 0, 6, 2>;
	const int n = 4 + curvedX + curvedY;
	Normal AtA = Normal::Zero(n, n);
	Rhs Atb = Rhs::Zero(n, 2);
	for (const auto &[offset, image] : near) {
		double t[6];
		fitTerms(offset.x, offset.y, curvedX, curvedY, t);
		const Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, 1, 0, 6, 1>> v(t, n);
		AtA += v * v.transpose();
		Atb.col(0) += v * image.x;
		Atb.col(1) += v * image.y;
	}
	// Offsets are small integers: the normal equations are well conditioned
	// unless the neighbours left are degenerate, which the pivots show.
	const Eigen::LDLT<Normal> ldlt(AtA);
	if (ldlt.info() != Eigen::Success || !(ldlt.vectorD().minCoeff() > 1e-9 * AtA.trace()))
		return out;
	const Rhs c = ldlt.solve(Atb);
	out.position = { c(0, 0), c(0, 1) };
	// The grid steps at the corner: the derivatives along the two grid axes.
	const double sp = std::min(std::hypot(c(1, 0), c(1, 1)), std::hypot(c(2, 0), c(2, 1)));
	out.spacing = sp;
	out.ok = std::isfinite(out.position.x) && std::isfinite(out.position.y) && std::isfinite(sp) && sp > 0.0;
	return out;
}

std::vector<double> gridResiduals(const std::vector<cv::Point2f> &corners, int cols, int rows)
{
	std::vector<double> r(corners.size(), -1.0);
	for (int k = 0; k < static_cast<int>(corners.size()); ++k) {
		const GridPrediction g = predictCorner(corners, cols, rows, k, {});
		if (g.ok)
			r[k] = cv::norm(cv::Point2d(corners[k]) - g.position) / g.spacing;
	}
	return r;
}

std::vector<int> offGridCorners(const std::vector<cv::Point2f> &corners, int cols, int rows, double maxResidual,
				std::vector<GridPrediction> *predictions, const std::vector<bool> *absent)
{
	const int n = static_cast<int>(corners.size());
	std::vector<bool> excluded(corners.size(), false);
	if (absent && absent->size() == corners.size())
		excluded = *absent;
	const auto present = static_cast<int>(std::count(excluded.begin(), excluded.end(), false));
	std::vector<GridPrediction> pred(corners.size());
	std::vector<int> off;
	// Each round predicts every corner from the corners still trusted; the
	// worst one beyond the bound is set aside. A board has at most a few such
	// corners; more than a quarter of them off the grid is no board at all.
	for (int round = 0; round <= present / 4; ++round) {
		int worst = -1;
		double worstResidual = maxResidual;
		for (int k = 0; k < n; ++k) {
			pred[k] = predictCorner(corners, cols, rows, k, excluded);
			if (excluded[k] || !pred[k].ok)
				continue;
			const double r = cv::norm(cv::Point2d(corners[k]) - pred[k].position) / pred[k].spacing;
			if (r > worstResidual) {
				worstResidual = r;
				worst = k;
			}
		}
		if (worst < 0)
			break;
		excluded[worst] = true;
		off.push_back(worst);
	}
	if (predictions)
		*predictions = std::move(pred);
	return off;
}

namespace {

// Corners to check again: off the grid, or far from where the search put them.
std::vector<bool> suspects(const std::vector<cv::Point2f> &corners, const std::vector<cv::Point2f> &estimates,
			   int cols, int rows, const GridCheckOptions &check, std::vector<GridPrediction> *pred)
{
	std::vector<bool> which(corners.size(), false);
	for (int k : offGridCorners(corners, cols, rows, check.maxResidual, pred))
		which[k] = true;
	for (size_t k = 0; k < corners.size(); ++k) {
		const GridPrediction &g = (*pred)[k];
		if (g.ok && cv::norm(corners[k] - estimates[k]) > check.maxShiftFraction * g.spacing)
			which[k] = true;
	}
	return which;
}

} // namespace

GridCheck enforceGrid(const cv::Mat &grey, int cols, int rows, const std::vector<cv::Point2f> &estimates,
		      const CornerRefineOptions &refine, const GridCheckOptions &check,
		      std::vector<int> *halfWindows, std::vector<cv::Point2f> *corners)
{
	GridCheck out;
	std::vector<GridPrediction> pred;
	const std::vector<bool> which = suspects(*corners, estimates, cols, rows, check, &pred);
	auto fail = [&](int k, double residual) {
		out.ok = false;
		out.offGrid = k;
		out.residual = residual;
		return out;
	};
	for (size_t k = 0; k < which.size(); ++k) {
		if (!which[k])
			continue;
		if (!pred[k].ok)
			return fail(static_cast<int>(k), -1.0);
		out.rerefined.push_back(static_cast<int>(k));
		(*corners)[k] = cv::Point2f(pred[k].position);
	}
	if (out.rerefined.empty())
		return out;
	// Windows for the restarted corners: shrunk to the recheck fraction of
	// the spacing and fitted inside the image.
	const std::vector<int> fitted = fitHalfWindows(*corners, cols, rows, grey.size(), refine);
	for (int k : out.rerefined) {
		const int cap = static_cast<int>(std::floor(check.recheckWindowFraction * pred[k].spacing));
		(*halfWindows)[k] = std::min(fitted[k], cap);
		if ((*halfWindows)[k] < refine.minHalfWindow)
			return fail(k, -1.0);
	}
	refineCorners(grey, cols, rows, *halfWindows, refine, corners, which);

	// Every corner once more, and each restarted one against its prediction.
	std::vector<GridPrediction> after;
	const std::vector<int> off = offGridCorners(*corners, cols, rows, check.maxResidual, &after);
	if (!off.empty()) {
		const GridPrediction &g = after[off.front()];
		return fail(off.front(), cv::norm(cv::Point2d((*corners)[off.front()]) - g.position) / g.spacing);
	}
	for (int k : out.rerefined) {
		const double r = cv::norm(cv::Point2d((*corners)[k]) - pred[k].position) / pred[k].spacing;
		if (r > check.maxResidual)
			return fail(k, r);
	}
	return out;
}

} // namespace calibd
