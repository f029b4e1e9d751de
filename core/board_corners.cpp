// What a chessboard's corner estimates go through (board_corners.h).
#include "board_corners.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <limits>

#include <opencv2/imgproc.hpp>

#include "corner_integrity.h"

namespace calibd {

double medianSpacing(const std::vector<cv::Point2f> &c, int cols, int rows)
{
	std::vector<double> d;
	d.reserve(2 * c.size());
	for (int q = 0; q < rows; ++q) {
		for (int p = 0; p < cols; ++p) {
			const int k = q * cols + p;
			if (p + 1 < cols)
				d.push_back(cv::norm(c[k] - c[k + 1]));
			if (q + 1 < rows)
				d.push_back(cv::norm(c[k] - c[k + cols]));
		}
	}
	if (d.empty())
		return 0.0;
	std::nth_element(d.begin(), d.begin() + d.size() / 2, d.end());
	return d[d.size() / 2];
}

// Brings the corners into the canonical order described in detector.h.
void canonicalize(std::vector<cv::Point2f> *corners, int cols, int rows)
{
	auto &c = *corners;
	auto directions = [&](cv::Point2d *pdir, cv::Point2d *qdir) {
		*pdir = {};
		*qdir = {};
		for (int q = 0; q < rows; ++q)
			*pdir += cv::Point2d(c[q * cols + cols - 1] - c[q * cols]);
		for (int p = 0; p < cols; ++p)
			*qdir += cv::Point2d(c[(rows - 1) * cols + p] - c[p]);
	};

	cv::Point2d pdir, qdir;
	directions(&pdir, &qdir);
	if (pdir.x * qdir.y - pdir.y * qdir.x < 0.0) {
		// Mirrored order (board seen from behind): reverse each row.
		for (int q = 0; q < rows; ++q)
			std::reverse(c.begin() + q * cols, c.begin() + (q + 1) * cols);
		pdir = -pdir;
	}
	// Of the two orderings left (180° apart), keep the one whose row direction
	// has its angle (y down) in (-135°, 45°]: rows run rightwards or upwards.
	const double angle = std::atan2(pdir.y, pdir.x);
	if (angle > CV_PI / 4.0 || angle <= -3.0 * CV_PI / 4.0)
		std::reverse(c.begin(), c.end()); // 180°: keeps the handedness
}

namespace {

// Mean grey level of a small patch (3x3 bilinear samples `step` apart); false
// when it reaches outside the image.
bool patchMean(const cv::Mat &grey, cv::Point2d at, double step, double *mean)
{
	if (at.x - step < 0.0 || at.y - step < 0.0 || at.x + step > grey.cols - 1.0 || at.y + step > grey.rows - 1.0)
		return false;
	double sum = 0.0;
	for (int j = -1; j <= 1; ++j)
		for (int i = -1; i <= 1; ++i) {
			const double x = at.x + i * step, y = at.y + j * step;
			const int x0 = static_cast<int>(x), y0 = static_cast<int>(y);
			const int x1 = std::min(x0 + 1, grey.cols - 1), y1 = std::min(y0 + 1, grey.rows - 1);
			const double fx = x - x0, fy = y - y0;
			sum += (1 - fx) * (1 - fy) * grey.at<uint8_t>(y0, x0) + fx * (1 - fy) * grey.at<uint8_t>(y0, x1) +
			       (1 - fx) * fy * grey.at<uint8_t>(y1, x0) + fx * fy * grey.at<uint8_t>(y1, x1);
		}
	*mean = sum / 9.0;
	return true;
}

} // namespace

void markerBoardFigures(const cv::Mat &grey, const DetectorOptions &options, const std::vector<cv::Point2f> &corners,
			Detection *d)
{
	std::vector<double> nearest;
	for (size_t i = 0; i < corners.size(); ++i) {
		double best = std::numeric_limits<double>::infinity();
		for (size_t j = 0; j < corners.size(); ++j)
			if (j != i)
				best = std::min(best, static_cast<double>(cv::norm(corners[i] - corners[j])));
		nearest.push_back(best);
	}
	if (nearest.empty())
		return;
	std::nth_element(nearest.begin(), nearest.begin() + nearest.size() / 2, nearest.end());
	d->cornerSpacing = nearest[nearest.size() / 2];
	const int half = std::clamp(static_cast<int>(options.halfWindowFraction * d->cornerSpacing), options.minHalfWindow,
				    options.maxHalfWindow);
	d->sharpness = cornerSharpness(grey, corners, std::vector<int>(corners.size(), half));
}

double xJunctionScore(const cv::Mat &grey, cv::Point2d at, cv::Point2d dp, cv::Point2d dq)
{
	const double step = 0.06 * std::min(cv::norm(dp), cv::norm(dq));
	double a, b, c, d;
	if (!patchMean(grey, at + 0.25 * (-dp + dq), step, &a) || !patchMean(grey, at + 0.25 * (dp + dq), step, &b) ||
	    !patchMean(grey, at + 0.25 * (dp - dq), step, &c) || !patchMean(grey, at + 0.25 * (-dp - dq), step, &d))
		return std::numeric_limits<double>::quiet_NaN();
	const double range = std::max({ a, b, c, d }) - std::min({ a, b, c, d });
	if (range < 10.0)
		return std::numeric_limits<double>::quiet_NaN();
	return ((a + c) - (b + d)) / (2.0 * range);
}

namespace {

// True when the grid seems to go on beyond one of its sides: the pattern found
// is part of a larger board (findChessboardCorners returns an 8x6 part of a 9x6
// board when asked for 8x6), or the corners were followed onto the board shifted
// by whole squares.
bool gridContinues(const cv::Mat &grey, const std::vector<cv::Point2f> &c, int cols, int rows)
{
	auto at = [&](int p, int q) { return cv::Point2d(c[q * cols + p]); };
	// side: 0 p = -1, 1 p = cols, 2 q = -1, 3 q = rows.
	for (int side = 0; side < 4; ++side) {
		const bool alongP = side < 2; // stepping off the grid in p
		const int n = alongP ? rows : cols;
		std::vector<double> scores;
		for (int i = 0; i < n; ++i) {
			cv::Point2d edge, inner, other;
			if (alongP) {
				const int p = side == 0 ? 0 : cols - 1, pin = side == 0 ? 1 : cols - 2;
				edge = at(p, i);
				inner = at(pin, i);
				other = i + 1 < rows ? at(p, i + 1) - edge : edge - at(p, i - 1);
			} else {
				const int q = side == 2 ? 0 : rows - 1, qin = side == 2 ? 1 : rows - 2;
				edge = at(i, q);
				inner = at(i, qin);
				other = i + 1 < cols ? at(i + 1, q) - edge : edge - at(i - 1, q);
			}
			const cv::Point2d out = edge - inner;
			const double s = xJunctionScore(grey, edge + out, out, other);
			if (std::isfinite(s))
				scores.push_back(std::abs(s));
		}
		if (scores.size() * 2 < static_cast<size_t>(n))
			continue;
		std::nth_element(scores.begin(), scores.begin() + scores.size() / 2, scores.end());
		if (scores[scores.size() / 2] > 0.75)
			return true;
	}
	return false;
}


// Sub-pixel refinement at full resolution, windows fitted to the local corner
// spacing and to the image; then the windows are fitted again to the refined
// corners and the refinement repeated where one changed (the search's estimate,
// from a blurred, downscaled copy, can be a pixel off, and a window one pixel
// larger converges to a point up to 0.1 px away); then the grid check.
Detection::Failure refineAndCheck(const cv::Mat &grey, int cols, int rows, const DetectorOptions &options,
				  std::vector<cv::Point2f> *corners, std::vector<int> *halfWindows,
				  std::vector<cv::Vec3f> *covariance)
{
	const CornerRefineOptions ro = cornerRefineOptions(options);
	const std::vector<cv::Point2f> estimates = *corners;
	*halfWindows = fitHalfWindows(*corners, cols, rows, grey.size(), ro);
	auto cannotFit = [](const std::vector<int> &w) { return std::find(w.begin(), w.end(), 0) != w.end(); };
	if (cannotFit(*halfWindows))
		return Detection::Failure::Partial; // a corner too close to the border to refine
	refineCorners(grey, cols, rows, *halfWindows, ro, corners);

	const std::vector<int> refitted = fitHalfWindows(*corners, cols, rows, grey.size(), ro);
	if (cannotFit(refitted))
		return Detection::Failure::Partial;
	std::vector<bool> changed(corners->size());
	bool any = false;
	for (size_t k = 0; k < corners->size(); ++k)
		any |= changed[k] = refitted[k] != (*halfWindows)[k];
	if (any) {
		refineCorners(grey, cols, rows, refitted, ro, corners, changed);
		*halfWindows = refitted;
	}

	const GridCheckOptions check = gridCheckOptions(options);
	const GridCheck g = enforceGrid(grey, cols, rows, estimates, ro, check, halfWindows, corners);
	if (!g.ok)
		return Detection::Failure::OffGrid;
	if (!options.refitSaddles)
		return Detection::Failure::None;
	// The saddles again, their bends from the checked corners (not from the
	// cornerSubPix results, nor from a neighbour the check moved); kept
	// unless that takes a corner off the grid.
	const std::vector<cv::Point2f> checked = *corners;
	std::vector<cv::Point2f> predicted = checked;
	for (int k = 0; k < cols * rows; ++k)
		if (const GridPrediction gp = predictCorner(checked, cols, rows, k, {}); gp.ok)
			predicted[k] = cv::Point2f(gp.position);
	refitSaddles(grey, cols, rows, *halfWindows, ro, corners, &predicted, covariance);
	if (!offGridCorners(*corners, cols, rows, check.maxResidual).empty()) {
		*corners = checked;
		covariance->clear();
	}
	return Detection::Failure::None;
}

// The sum of the `top` (at most mags.size()) largest of `mags`, gradient
// magnitudes of 8-bit grey (3x3 Sobel / 8: under 181): the same values
// nth_element would leave at the end, found by a histogram of their integer
// parts, only those of the bin where the top ends ordered (nth_element over
// every pixel was most of the sharpness, a tenth of a followed frame).
double sumOfLargest(const std::vector<float> &mags, size_t top)
{
	constexpr int kBins = 192;
	auto bin = [](float m) { return std::min(kBins - 1, static_cast<int>(m)); };
	std::array<size_t, kBins> count{};
	for (const float m : mags)
		++count[bin(m)];
	size_t above = 0; // values in bins above `edge`
	int edge = kBins - 1;
	while (edge > 0 && above + count[edge] < top)
		above += count[edge--];
	thread_local std::vector<float> inEdge;
	inEdge.clear();
	double sum = 0.0;
	for (const float m : mags) {
		const int b = bin(m);
		if (b > edge)
			sum += m;
		else if (b == edge)
			inEdge.push_back(m);
	}
	const size_t rest = std::min(top - above, inEdge.size());
	std::nth_element(inEdge.begin(), inEdge.begin() + (inEdge.size() - rest), inEdge.end());
	for (size_t i = inEdge.size() - rest; i < inEdge.size(); ++i)
		sum += inEdge[i];
	return sum;
}

} // namespace

// Mean over the corners of (strongest 10% gradient magnitudes / contrast) in a
// window around each corner.
double cornerSharpness(const cv::Mat &grey, const std::vector<cv::Point2f> &corners,
		       const std::vector<int> &halfWindows)
{
	double sum = 0.0;
	int n = 0;
	std::vector<float> mags;
	for (size_t k = 0; k < corners.size(); ++k) {
		const int hw = std::max(halfWindows[k], 2);
		const int x0 = static_cast<int>(std::lround(corners[k].x)) - hw;
		const int y0 = static_cast<int>(std::lround(corners[k].y)) - hw;
		const cv::Rect roi = cv::Rect(x0 - 1, y0 - 1, 2 * hw + 3, 2 * hw + 3) &
				     cv::Rect(0, 0, grey.cols, grey.rows);
		if (roi.width < 5 || roi.height < 5)
			continue;
		const cv::Mat patch = grey(roi);
		int lo = 255, hi = 0;
		for (int y = 0; y < patch.rows; ++y) {
			const uint8_t *r = patch.ptr<uint8_t>(y);
			for (int x = 0; x < patch.cols; ++x) {
				lo = std::min<int>(lo, r[x]);
				hi = std::max<int>(hi, r[x]);
			}
		}
		const double contrast = hi - lo;
		if (contrast < 8.0)
			continue;
		// 3x3 Sobel scaled by 1/8 inside the patch (exact in float, as
		// cv::Sobel's), without its buffers: a frame's corners are many small patches.
		mags.resize(static_cast<size_t>((patch.rows - 2) * (patch.cols - 2)));
		float *mag = mags.data();
		for (int y = 1; y < patch.rows - 1; ++y) {
			const uint8_t *u = patch.ptr<uint8_t>(y - 1), *m = patch.ptr<uint8_t>(y), *l = patch.ptr<uint8_t>(y + 1);
			for (int x = 1; x < patch.cols - 1; ++x) {
				const int gx = (u[x + 1] - u[x - 1]) + 2 * (m[x + 1] - m[x - 1]) + (l[x + 1] - l[x - 1]);
				const int gy = (l[x - 1] - u[x - 1]) + 2 * (l[x] - u[x]) + (l[x + 1] - u[x + 1]);
				const float a = gx / 8.0f, b = gy / 8.0f;
				*mag++ = std::sqrt(a * a + b * b);
			}
		}
		const size_t top = std::max<size_t>(1, mags.size() / 10);
		sum += sumOfLargest(mags, top) / static_cast<double>(top) / contrast;
		++n;
	}
	return n ? sum / n : 0.0;
}

CornerRefineOptions cornerRefineOptions(const DetectorOptions &options)
{
	CornerRefineOptions r;
	r.halfWindowFraction = options.halfWindowFraction;
	r.minHalfWindow = options.minHalfWindow;
	r.maxHalfWindow = options.maxHalfWindow;
	r.saddleFit = options.saddleFit;
	r.bentEdges = options.bentEdges;
	return r;
}

GridCheckOptions gridCheckOptions(const DetectorOptions &options)
{
	GridCheckOptions check;
	check.maxResidual = options.maxGridResidual;
	check.maxShiftFraction = options.maxShiftFraction;
	check.recheckWindowFraction = options.recheckWindowFraction;
	return check;
}

Detection::Failure refineBoard(const cv::Mat &grey, int cols, int rows, const DetectorOptions &options,
			       std::vector<cv::Point2f> corners, Detection *d)
{
	std::vector<int> halfWindows;
	std::vector<cv::Vec3f> covariance;
	if (const auto f = refineAndCheck(grey, cols, rows, options, &corners, &halfWindows, &covariance);
	    f != Detection::Failure::None)
		return f;
	if (gridContinues(grey, corners, cols, rows))
		return Detection::Failure::NoBoard; // part of a larger board: wrong pattern size

	d->cornerSpacing = medianSpacing(corners, cols, rows);
	d->sharpness = cornerSharpness(grey, corners, halfWindows);
	const double margin = options.borderMarginSquares * d->cornerSpacing;
	for (const auto &c : corners)
		if (c.x < margin || c.y < margin || c.x > grey.cols - 1 - margin || c.y > grey.rows - 1 - margin)
			return Detection::Failure::Partial;
	d->corners = std::move(corners);
	d->cornerCovariance = std::move(covariance);
	return Detection::Failure::None;
}

} // namespace calibd
