// Following a ChArUco board from frame to frame (charuco.h; BoardTracker):
// the corners where the frames before predict them, refined and checked as a
// search's, their X junctions, and the markers between them read again.
#include "charuco.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include <opencv2/aruco/charuco.hpp>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

#include "board_corners.h"
#include "corner_integrity.h"
#include "marker_board.h"

namespace calibd {

namespace {

// A marker is read where its bits are at least this wide (px), its border
// and margin this far apart in grey levels; its samples correlating with its
// bits this well match it, under kMismatch they are another marker's.
constexpr double kMinBitPx = 1.5;
constexpr double kMinMarkerContrast = 10.0;
constexpr double kMatch = 0.5;
constexpr double kMismatch = 0.2;

bool inside(cv::Point2d p, cv::Size s, double margin)
{
	return p.x >= margin && p.y >= margin && p.x <= s.width - 1.0 - margin && p.y <= s.height - 1.0 - margin;
}

// True when a corner next to k on the grid (8-neighbourhood) is present.
bool touchesPresent(const std::vector<bool> &absent, int cols, int rows, int k)
{
	const int p0 = k % cols, q0 = k / cols;
	for (int q = std::max(0, q0 - 1); q <= std::min(rows - 1, q0 + 1); ++q)
		for (int p = std::max(0, p0 - 1); p <= std::min(cols - 1, p0 + 1); ++p)
			if (!absent[static_cast<size_t>(q * cols + p)])
				return true;
	return false;
}

// The corners the grid predicts from those present (predictCorner: a quadratic
// of the grid offsets over the 5x5 block around each), a ring of corners next
// to the present ones at a time, for as long as the ring has corners inside
// the image: so a prediction never reaches more than two squares past the
// corners it comes from.
void growGrid(std::vector<cv::Point2f> *grid, std::vector<bool> *absent, int cols, int rows, cv::Size image)
{
	for (int round = 0; round < cols + rows; ++round) {
		std::vector<std::pair<int, cv::Point2f>> ring;
		for (int k = 0; k < cols * rows; ++k) {
			if (!(*absent)[static_cast<size_t>(k)] || !touchesPresent(*absent, cols, rows, k))
				continue;
			const GridPrediction g = predictCorner(*grid, cols, rows, k, *absent);
			if (g.ok && inside(g.position, image, 0.0))
				ring.emplace_back(k, cv::Point2f(g.position));
		}
		if (ring.empty())
			return;
		for (const auto &[k, at] : ring) {
			(*grid)[static_cast<size_t>(k)] = at;
			(*absent)[static_cast<size_t>(k)] = false;
		}
	}
}

// The step of one square along the board's p (alongP) or q axis at corner k:
// the mean of its neighbours' on that line, else the one there is. False
// without either.
bool gridStep(const std::vector<cv::Point2f> &grid, const std::vector<bool> &absent, int cols, int rows, int k,
	      bool alongP, cv::Point2d *d)
{
	const int p = k % cols, q = k / cols, step = alongP ? 1 : cols;
	const bool before = alongP ? p > 0 : q > 0, after = alongP ? p + 1 < cols : q + 1 < rows;
	const bool hasBefore = before && !absent[static_cast<size_t>(k - step)];
	const bool hasAfter = after && !absent[static_cast<size_t>(k + step)];
	if (hasBefore && hasAfter)
		*d = 0.5 * cv::Point2d(grid[k + step] - grid[k - step]);
	else if (hasAfter)
		*d = cv::Point2d(grid[k + step] - grid[k]);
	else if (hasBefore)
		*d = cv::Point2d(grid[k] - grid[k - step]);
	return hasBefore || hasAfter;
}

double bilinear(const cv::Mat &grey, cv::Point2d p)
{
	const int x = static_cast<int>(std::floor(p.x)), y = static_cast<int>(std::floor(p.y));
	const double fx = p.x - x, fy = p.y - y;
	const uint8_t *r0 = grey.ptr<uint8_t>(y), *r1 = grey.ptr<uint8_t>(std::min(y + 1, grey.rows - 1));
	const int x1 = std::min(x + 1, grey.cols - 1);
	return (1 - fy) * ((1 - fx) * r0[x] + fx * r0[x1]) + fy * ((1 - fx) * r1[x] + fx * r1[x1]);
}

// The map of a square's corners on the board to the image: the perspective
// one from four, the affine one from three.
cv::Matx33d squareMap(const std::vector<cv::Point2f> &board, const std::vector<cv::Point2f> &image)
{
	if (board.size() == 4)
		return cv::Matx33d(cv::getPerspectiveTransform(board, image));
	const cv::Matx23d A(cv::getAffineTransform(board.data(), image.data()));
	cv::Matx33d T = cv::Matx33d::eye();
	for (int r = 0; r < 2; ++r)
		for (int c = 0; c < 3; ++c)
			T(r, c) = A(r, c);
	return T;
}

double correlation(const std::vector<double> &a, const std::vector<double> &b)
{
	double ma = 0.0, mb = 0.0;
	for (size_t i = 0; i < a.size(); ++i) {
		ma += a[i];
		mb += b[i];
	}
	ma /= a.size();
	mb /= b.size();
	double sab = 0.0, saa = 0.0, sbb = 0.0;
	for (size_t i = 0; i < a.size(); ++i) {
		sab += (a[i] - ma) * (b[i] - mb);
		saa += (a[i] - ma) * (a[i] - ma);
		sbb += (b[i] - mb) * (b[i] - mb);
	}
	return saa > 0.0 && sbb > 0.0 ? sab / std::sqrt(saa * sbb) : 0.0;
}

} // namespace

// Marker `marker`'s outline in the image, carried from corner `cornerId` at
// `at` by the grid steps there (an affine map: the marker is a fraction of a
// square away).
std::vector<cv::Point2d> CharucoDetector::markerOutline(int marker, cv::Point2f at, int cornerId, cv::Point2d dirP,
						       cv::Point2d dirQ) const
{
	const cv::Point3f c = board_->chessboardCorners[static_cast<size_t>(cornerId)];
	const double sq = pattern_.squareSize;
	std::vector<cv::Point2d> out;
	for (const cv::Point3f &b : board_->objPoints[static_cast<size_t>(marker)])
		out.push_back(cv::Point2d(at) + (b.x - c.x) / sq * dirP + (b.y - c.y) / sq * dirQ);
	return out;
}

// A start for every corner of the grid in view as a search sees it: inside
// the image, its grid steps known, one of its nearest markers wholly inside
// the image (the search needs one found). Ascending by id.
std::vector<CharucoDetector::Start> CharucoDetector::startsFrom(const cv::Mat &grey,
							       const std::vector<cv::Point2f> &grid,
							       const std::vector<bool> &absent) const
{
	const int cols = pattern_.cols, rows = pattern_.rows;
	std::vector<Start> out;
	for (int k = 0; k < cols * rows; ++k) {
		Start s;
		s.id = k;
		s.at = grid[static_cast<size_t>(k)];
		if (absent[static_cast<size_t>(k)] || !inside(s.at, grey.size(), 0.0) ||
		    !gridStep(grid, absent, cols, rows, k, true, &s.dirP) ||
		    !gridStep(grid, absent, cols, rows, k, false, &s.dirQ))
			continue;
		s.clearance = std::numeric_limits<double>::infinity();
		bool markerInView = false;
		for (int j : board_->nearestMarkerIdx[static_cast<size_t>(k)]) {
			const std::vector<cv::Point2d> m = markerOutline(j, s.at, k, s.dirP, s.dirQ);
			markerInView = markerInView || std::all_of(m.begin(), m.end(), [&](const cv::Point2d &p) {
					       return inside(p, grey.size(), 0.0);
				       });
			s.clearance = std::min(s.clearance, chebyshevToMarker(s.at, std::vector<cv::Point2f>(m.begin(), m.end())));
		}
		if (markerInView)
			out.push_back(s);
	}
	return out;
}

CharucoDetection CharucoDetector::followCorners(const cv::Mat &grey, const std::vector<int> &ids,
						const std::vector<cv::Point2f> &predicted) const
{
	CharucoDetection out;
	if (!board_ || grey.empty() || grey.type() != CV_8UC1 || ids.size() != predicted.size())
		return out;
	const int n = pattern_.cornerCount();
	std::vector<cv::Point2f> grid(static_cast<size_t>(n));
	std::vector<bool> absent(grid.size(), true);
	for (size_t i = 0; i < ids.size(); ++i)
		if (ids[i] >= 0 && ids[i] < n && std::isfinite(predicted[i].x) && std::isfinite(predicted[i].y)) {
			grid[static_cast<size_t>(ids[i])] = predicted[i];
			absent[static_cast<size_t>(ids[i])] = false;
		}
	growGrid(&grid, &absent, pattern_.cols, pattern_.rows, grey.size());
	const std::vector<Start> starts = startsFrom(grey, grid, absent);
	refineCorners(grey, starts, &out);
	if (options_.refine)
		enforceGrid(grey, starts, &out);
	if (options_.refine && options_.saddleFit && options_.bentEdges)
		bendEdges(grey, starts, &out);
	finish(&out);
	return out;
}

std::vector<bool> CharucoDetector::junctionsHold(const cv::Mat &grey, const std::vector<int> &ids,
						 const std::vector<cv::Point2f> &corners, double minScore) const
{
	std::vector<bool> out(ids.size(), false);
	if (!board_ || ids.size() != corners.size() || ids.size() < 4)
		return out;
	std::vector<cv::Point2f> board;
	for (int id : ids) {
		const cv::Point3f b = board_->chessboardCorners[static_cast<size_t>(id)];
		board.emplace_back(b.x, b.y);
	}
	const cv::Mat Hm = cv::findHomography(board, corners, 0);
	if (Hm.empty())
		return out;
	const cv::Matx33d H(Hm);
	// Sampled in the middle of the white margin around the markers.
	const double scale = 1.0 - pattern_.markerSize / pattern_.squareSize;
	const auto half = static_cast<float>(0.5 * pattern_.squareSize);
	for (size_t i = 0; i < ids.size(); ++i) {
		const size_t k = static_cast<size_t>(ids[i]);
		const cv::Point3f c = board_->chessboardCorners[k];
		const cv::Point2d dp = projectThrough(H, c + cv::Point3f(half, 0, 0)) - projectThrough(H, c - cv::Point3f(half, 0, 0));
		const cv::Point2d dq = projectThrough(H, c + cv::Point3f(0, half, 0)) - projectThrough(H, c - cv::Point3f(0, half, 0));
		const double s = xJunctionScore(grey, corners[i], scale * dp, scale * dq);
		// The squares at +-(dp - dq)/4 are the white ones (with markers)
		// when a nearest marker lies that way.
		const auto &m = board_->objPoints[static_cast<size_t>(board_->nearestMarkerIdx[k].front())];
		const cv::Point3f centre = (m[0] + m[2]) * 0.5f - c;
		const bool lightThere = (centre.x > 0.0f) != (centre.y > 0.0f);
		const double expected = lightThere != pattern_.inverted ? 1.0 : -1.0;
		out[i] = std::isfinite(s) && s * expected >= minScore;
	}
	return out;
}

// Marker `marker` read through the square around it (the perspective map of
// its four corners, or the affine one of three found): +1 its bits, -1 another
// marker's (the corners used in *cornerIds), 0 unreadable (out of view, too
// small, no contrast, or undecided).
int CharucoDetector::readMarker(const cv::Mat &grey, int marker, const std::vector<cv::Point2f> &grid,
				const std::vector<bool> &absent, std::vector<int> *cornerIds) const
{
	const int cols = pattern_.cols, rows = pattern_.rows;
	const double sq = pattern_.squareSize;
	const auto &m = board_->objPoints[static_cast<size_t>(marker)];
	const cv::Point3f centre = (m[0] + m[2]) * 0.5f;
	const int sx = static_cast<int>(std::floor(centre.x / sq)), sy = static_cast<int>(std::floor(centre.y / sq));
	std::vector<cv::Point2f> board, image;
	cornerIds->clear();
	for (int Y = sy; Y <= sy + 1; ++Y)
		for (int X = sx; X <= sx + 1; ++X) {
			const int id = (Y - 1) * cols + (X - 1);
			if (X < 1 || X > cols || Y < 1 || Y > rows || absent[static_cast<size_t>(id)])
				continue;
			board.emplace_back(static_cast<float>(X * sq), static_cast<float>(Y * sq));
			image.push_back(grid[static_cast<size_t>(id)]);
			cornerIds->push_back(id);
		}
	if (board.size() < 3)
		return 0;
	const cv::Matx33d T = squareMap(board, image);
	const int bits = board_->dictionary->markerSize, cells = bits + 2;
	const cv::Point3f du = m[1] - m[0], dv = m[3] - m[0];
	auto at = [&](double u, double v) { return projectThrough(T, m[0] + du * float(u) + dv * float(v)); };
	if (cv::norm(at(1.0, 0.0) - at(0.0, 0.0)) < kMinBitPx * cells || cv::norm(at(0.0, 1.0) - at(0.0, 0.0)) < kMinBitPx * cells)
		return 0;
	const double margin = 0.25 * (sq - pattern_.markerSize) / pattern_.markerSize; // mid-margin, marker units
	std::vector<cv::Point2d> border, white;
	std::vector<double> inner, expected;
	const cv::Mat code = cv::aruco::Dictionary::getBitsFromByteList(
		board_->dictionary->bytesList.rowRange(board_->ids[static_cast<size_t>(marker)],
						       board_->ids[static_cast<size_t>(marker)] + 1), bits);
	std::vector<cv::Point2d> innerAt;
	for (int r = 0; r < cells; ++r)
		for (int c = 0; c < cells; ++c) {
			const double u = (c + 0.5) / cells, v = (r + 0.5) / cells;
			if (r == 0 || c == 0 || r == cells - 1 || c == cells - 1) {
				border.push_back(at(u, v));
			} else {
				innerAt.push_back(at(u, v));
				expected.push_back(code.at<uint8_t>(r - 1, c - 1));
			}
		}
	for (int i = 0; i < cells; ++i) {
		const double t = (i + 0.5) / cells;
		for (const cv::Point2d &p : { at(t, -margin), at(t, 1.0 + margin), at(-margin, t), at(1.0 + margin, t) })
			white.push_back(p);
	}
	auto allInside = [&](const std::vector<cv::Point2d> &v) {
		return std::all_of(v.begin(), v.end(), [&](const cv::Point2d &p) { return inside(p, grey.size(), 1.0); });
	};
	if (!allInside(border) || !allInside(white) || !allInside(innerAt))
		return 0;
	auto value = [&](const cv::Point2d &p) { return pattern_.inverted ? 255.0 - bilinear(grey, p) : bilinear(grey, p); };
	double black = 0.0, light = 0.0;
	for (const cv::Point2d &p : border)
		black += value(p) / border.size();
	for (const cv::Point2d &p : white)
		light += value(p) / white.size();
	if (light - black < kMinMarkerContrast)
		return 0;
	for (const cv::Point2d &p : innerAt)
		inner.push_back(value(p));
	const double rho = correlation(inner, expected);
	return rho >= kMatch ? 1 : rho < kMismatch ? -1 : 0;
}

CharucoDetector::MarkerCheck CharucoDetector::checkMarkers(const cv::Mat &grey, const std::vector<int> &ids,
							   const std::vector<cv::Point2f> &corners) const
{
	MarkerCheck out;
	if (!board_ || ids.size() != corners.size() || grey.type() != CV_8UC1)
		return out;
	std::vector<cv::Point2f> grid(static_cast<size_t>(pattern_.cornerCount()));
	std::vector<bool> absent(grid.size(), true);
	for (size_t i = 0; i < ids.size(); ++i) {
		grid[static_cast<size_t>(ids[i])] = corners[i];
		absent[static_cast<size_t>(ids[i])] = false;
	}
	std::vector<int> used;
	for (size_t j = 0; j < board_->objPoints.size(); ++j) {
		const int r = readMarker(grey, static_cast<int>(j), grid, absent, &used);
		out.matched += r > 0;
		out.mismatched += r < 0;
	}
	return out;
}

} // namespace calibd
