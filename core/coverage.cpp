#include "coverage.h"

#include <algorithm>
#include <cmath>

#include <opencv2/calib3d.hpp>

#include "homography.h"
#include "option_error.h"

namespace calibd {

namespace {

double angleAt(const cv::Point2d &a, const cv::Point2d &b, const cv::Point2d &c)
{
	const cv::Point2d ab = a - b, cb = c - b;
	const double n = std::hypot(ab.x, ab.y) * std::hypot(cb.x, cb.y);
	if (!(n > 0.0))
		return M_PI / 2.0;
	return std::acos(std::clamp(ab.dot(cb) / n, -1.0, 1.0));
}

// calibrator.py's _get_outside_corners (up_left, up_right, down_right,
// down_left) of the part of the board a view holds: for a whole board its
// outer corners; for a partial view the corners of the smallest rectangle of
// the board's grid around the corners it holds, through their homography.
bool outsideCorners(const PatternSpec &pattern, const std::vector<cv::Point2f> &corners, const std::vector<int> &ids,
		    cv::Point2d out[4])
{
	const int n = pattern.cornerCount();
	if (ids.empty()) {
		if (n < 4 || static_cast<int>(corners.size()) != n)
			return false;
		out[0] = corners[0];
		out[1] = corners[pattern.cols - 1];
		out[2] = corners[n - 1];
		out[3] = corners[n - pattern.cols];
		return true;
	}
	if (ids.size() < 4 || !pattern.validCornerIds(ids, corners.size()) || pattern.cornersCollinear(ids))
		return false;
	int p0 = pattern.cols, p1 = -1, q0 = pattern.rows, q1 = -1;
	std::vector<cv::Point2d> grid, image;
	for (size_t i = 0; i < ids.size(); ++i) {
		const int p = ids[i] % pattern.cols, q = ids[i] / pattern.cols;
		p0 = std::min(p0, p), p1 = std::max(p1, p), q0 = std::min(q0, q), q1 = std::max(q1, q);
		grid.emplace_back(p, q);
		image.emplace_back(corners[i].x, corners[i].y);
	}
	const auto H = estimateHomography(grid, image);
	if (!H)
		return false;
	const cv::Point2d at[4] = { { double(p0), double(q0) }, { double(p1), double(q0) }, { double(p1), double(q1) },
				    { double(p0), double(q1) } };
	for (int k = 0; k < 4; ++k) {
		const cv::Vec3d h = *H * cv::Vec3d(at[k].x, at[k].y, 1.0);
		if (!(std::abs(h[2]) > 1e-12))
			return false;
		out[k] = { h[0] / h[2], h[1] / h[2] };
	}
	return true;
}

} // namespace

double RosParams::distance(const RosParams &o) const
{
	return std::abs(x - o.x) + std::abs(y - o.y) + std::abs(size - o.size) + std::abs(skew - o.skew);
}

std::optional<RosParams> rosParams(const PatternSpec &pattern, const std::vector<cv::Point2f> &corners,
				   cv::Size imageSize, const std::vector<int> &ids)
{
	cv::Point2d outside[4];
	if (imageSize.width <= 0 || imageSize.height <= 0 || !outsideCorners(pattern, corners, ids, outside))
		return std::nullopt;
	const size_t n = corners.size();
	const cv::Point2d ul = outside[0], ur = outside[1], dr = outside[2], dl = outside[3];

	// _get_area: the quadrilateral's area from its diagonals.
	const cv::Point2d a = ur - ul, b = dr - ur, c = dl - dr;
	const cv::Point2d p = b + c, q = a + b;
	const double area = std::abs(p.x * q.y - p.y * q.x) / 2.0;
	if (!std::isfinite(area) || !(area > 0.0))
		return std::nullopt;

	double mx = 0.0, my = 0.0;
	for (const auto &pt : corners) {
		if (!std::isfinite(pt.x) || !std::isfinite(pt.y))
			return std::nullopt;
		mx += pt.x;
		my += pt.y;
	}
	mx /= n;
	my /= n;

	const double w = imageSize.width, h = imageSize.height;
	const double border = std::sqrt(area);
	RosParams r;
	// ROS divides by (width - border); a board as large as the image leaves x at 0.5.
	r.x = w - border > 0.0 ? std::clamp((mx - border / 2.0) / (w - border), 0.0, 1.0) : 0.5;
	r.y = h - border > 0.0 ? std::clamp((my - border / 2.0) / (h - border), 0.0, 1.0) : 0.5;
	r.size = std::sqrt(area / (w * h));
	r.skew = std::min(1.0, 2.0 * std::abs(M_PI / 2.0 - angleAt(ul, ur, dr)));
	return r;
}

Tilt boardTilt(const RtCamBoard &pose)
{
	cv::Matx33d R;
	cv::Rodrigues(pose.rvec, R);
	// Optical axis in board coordinates: R^T e_z (the third row of R).
	const double ax = R(2, 0), ay = R(2, 1), az = R(2, 2);
	Tilt t;
	t.aboutX = std::atan2(ay, az) * 180.0 / M_PI;
	t.aboutY = std::atan2(-ax, az) * 180.0 / M_PI;
	return t;
}

bool CoverageOptions::isValid(std::string *error) const
{
	if (gridCols < 2 || gridRows < 2 || gridCols > 64 || gridRows > 64)
		return optionError(error, "coverage_grid", "must be between 2x2 and 64x64 cells");
	for (double r : rosRanges)
		if (!std::isfinite(r) || r <= 0.0 || r > 1.0)
			return optionError(error, "ros_progress_ranges", "must be in (0, 1]");
	return true;
}

Coverage::Coverage(const PatternSpec &pattern, cv::Size imageSize, CoverageOptions options)
	: pattern_(pattern), imageSize_(imageSize), options_(options)
{
	std::string why;
	if (!options_.isValid(&why))
		options_ = CoverageOptions{};
	cells_.assign(options_.gridCols * options_.gridRows, 0);
}

int Coverage::cellOf(const cv::Point2f &p) const
{
	if (!std::isfinite(p.x) || !std::isfinite(p.y) || imageSize_.width <= 0 || imageSize_.height <= 0)
		return -1;
	if (p.x < -0.5f || p.y < -0.5f || p.x > imageSize_.width - 0.5f || p.y > imageSize_.height - 0.5f)
		return -1;
	const int c = std::clamp(static_cast<int>((p.x + 0.5) * options_.gridCols / imageSize_.width), 0,
				 options_.gridCols - 1);
	const int r = std::clamp(static_cast<int>((p.y + 0.5) * options_.gridRows / imageSize_.height), 0,
				 options_.gridRows - 1);
	return r * options_.gridCols + c;
}

void Coverage::add(const std::vector<cv::Point2f> &corners, const RtCamBoard *pose, const std::vector<int> &ids)
{
	views_++;
	for (const auto &p : corners) {
		const int c = cellOf(p);
		if (c >= 0)
			cells_[c]++;
	}
	if (auto r = rosParams(pattern_, corners, imageSize_, ids))
		ros_.push_back(*r);
	if (pose)
		tilts_.push_back(boardTilt(*pose));
}

int Coverage::newCells(const std::vector<cv::Point2f> &corners) const
{
	std::vector<char> seen(cells_.size(), 0);
	int n = 0;
	for (const auto &p : corners) {
		const int c = cellOf(p);
		if (c >= 0 && cells_[c] == 0 && !seen[c]) {
			seen[c] = 1;
			n++;
		}
	}
	return n;
}

int Coverage::occupiedCells() const
{
	return static_cast<int>(std::count_if(cells_.begin(), cells_.end(), [](int c) { return c > 0; }));
}

std::vector<std::string> Coverage::missingImageCorners() const
{
	const int C = options_.gridCols, R = options_.gridRows;
	const std::pair<int, const char *> corners[] = {
		{ 0, "top-left" }, { C - 1, "top-right" }, { (R - 1) * C, "bottom-left" }, { R * C - 1, "bottom-right" }
	};
	std::vector<std::string> missing;
	for (const auto &[cell, name] : corners)
		if (cells_[cell] == 0)
			missing.push_back(name);
	return missing;
}

bool Coverage::imageCornersCovered() const
{
	return missingImageCorners().empty();
}

std::array<double, 4> Coverage::progress() const
{
	std::array<double, 4> out{};
	if (ros_.empty())
		return out;
	std::array<double, 4> lo{}, hi{};
	lo.fill(1e9);
	hi.fill(-1e9);
	for (const auto &r : ros_) {
		const auto v = r.values();
		for (int i = 0; i < 4; i++) {
			lo[i] = std::min(lo[i], v[i]);
			hi[i] = std::max(hi[i], v[i]);
		}
	}
	// As compute_goodenough(): size and skew count from 0, not from their minimum.
	lo[2] = 0.0;
	lo[3] = 0.0;
	for (int i = 0; i < 4; i++)
		out[i] = std::min(1.0, std::max(0.0, (hi[i] - lo[i]) / options_.rosRanges[i]));
	return out;
}

bool Coverage::rosComplete() const
{
	const auto p = progress();
	return std::all_of(p.begin(), p.end(), [](double v) { return v >= 1.0; });
}

bool Coverage::tiltRange(Tilt *min, Tilt *max) const
{
	if (tilts_.empty())
		return false;
	*min = *max = tilts_.front();
	for (const auto &t : tilts_) {
		min->aboutX = std::min(min->aboutX, t.aboutX);
		min->aboutY = std::min(min->aboutY, t.aboutY);
		max->aboutX = std::max(max->aboutX, t.aboutX);
		max->aboutY = std::max(max->aboutY, t.aboutY);
	}
	return true;
}

} // namespace calibd
