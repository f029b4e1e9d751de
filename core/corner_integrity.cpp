#include "corner_integrity.h"

#include <algorithm>
#include <cmath>

#include "homography.h"

namespace calibd {

namespace {

constexpr int kRadius = 2;       // the 5x5 block around a corner
constexpr size_t kMinPoints = 6; // fewer neighbours predict nothing reliable

cv::Point2d apply(const cv::Matx33d &H, double x, double y)
{
	const cv::Vec3d v = H * cv::Vec3d(x, y, 1.0);
	return { v[0] / v[2], v[1] / v[2] };
}

} // namespace

GridPrediction predictCorner(const std::vector<cv::Point2f> &corners, int cols, int rows, int k,
			     const std::vector<bool> &excluded)
{
	GridPrediction out;
	if (cols <= 0 || rows <= 0 || k < 0 || k >= cols * rows || corners.size() != static_cast<size_t>(cols * rows))
		return out;
	const int p0 = k % cols, q0 = k / cols;
	std::vector<cv::Point2d> grid, image;
	for (int q = std::max(0, q0 - kRadius); q <= std::min(rows - 1, q0 + kRadius); ++q)
		for (int p = std::max(0, p0 - kRadius); p <= std::min(cols - 1, p0 + kRadius); ++p) {
			const int j = q * cols + p;
			if (j == k || (!excluded.empty() && excluded[j]))
				continue;
			grid.emplace_back(p - p0, q - q0);
			image.emplace_back(corners[j]);
		}
	if (grid.size() < kMinPoints)
		return out;
	const auto H = estimateHomography(grid, image);
	if (!H)
		return out;
	out.position = apply(*H, 0.0, 0.0);
	const double sp = std::min(cv::norm(apply(*H, 0.5, 0.0) - apply(*H, -0.5, 0.0)),
				   cv::norm(apply(*H, 0.0, 0.5) - apply(*H, 0.0, -0.5)));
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
				std::vector<GridPrediction> *predictions)
{
	const int n = static_cast<int>(corners.size());
	std::vector<bool> excluded(corners.size(), false);
	std::vector<GridPrediction> pred(corners.size());
	std::vector<int> off;
	// Each round predicts every corner from the corners still trusted; the
	// worst one beyond the bound is set aside. A board has at most a few such
	// corners; more than a quarter of them off the grid is no board at all.
	for (int round = 0; round <= n / 4; ++round) {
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
