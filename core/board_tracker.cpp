// Following a chessboard from frame to frame (board_tracker.h).
#include "board_tracker.h"

#include <algorithm>
#include <chrono>
#include <cmath>

#include <opencv2/core.hpp>

#include "board_corners.h"
#include "option_error.h"

namespace calibd {

namespace {

double median(std::vector<double> v)
{
	if (v.empty())
		return 0.0;
	std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
	return v[v.size() / 2];
}

// The steps from corner k to its next corners along its row and its column
// (from the one before at the grid's last column or row): the same directions
// all over the grid, so a junction's sign means the same square everywhere.
void gridSteps(const std::vector<cv::Point2f> &c, int cols, int rows, int k, cv::Point2d *dp, cv::Point2d *dq)
{
	const int p = k % cols, q = k / cols;
	*dp = p + 1 < cols ? cv::Point2d(c[k + 1] - c[k]) : cv::Point2d(c[k] - c[k - 1]);
	*dq = q + 1 < rows ? cv::Point2d(c[k + cols] - c[k]) : cv::Point2d(c[k] - c[k - cols]);
}

} // namespace

bool TrackerOptions::isValid(std::string *error) const
{
	if (maxFrameGap < 1 || maxFrameGap > 30)
		return optionError(error, "detector.tracking_max_frame_gap", "must be between 1 and 30");
	if (!std::isfinite(maxJumpFraction) || maxJumpFraction <= 0.0 || maxJumpFraction > 0.4)
		return optionError(error, "detector.tracking_max_jump", "must be > 0 and <= 0.4");
	if (!std::isfinite(minJunctionScore) || minJunctionScore < 0.0 || minJunctionScore > 1.0)
		return optionError(error, "detector.tracking_min_junction", "must be between 0 and 1");
	return true;
}

BoardTracker::BoardTracker(const PatternSpec &pattern, DetectorOptions detector, TrackerOptions options)
	: pattern_(pattern), detector_(detector), options_(options)
{
}

void BoardTracker::reset()
{
	last_ = {};
	before_ = {};
}

void BoardTracker::update(const cv::Mat &grey, const Detection &detection)
{
	const size_t n = static_cast<size_t>(pattern_.cols) * static_cast<size_t>(pattern_.rows);
	if (!options_.enabled || pattern_.hasMarkers() || !detection.found || detection.corners.size() != n ||
	    grey.type() != CV_8UC1) {
		reset();
		return;
	}
	before_ = std::move(last_);
	last_.sequence = detection.sequence;
	last_.corners = detection.corners;
	const bool followed = detection.tracked && followed_.sequence == detection.sequence &&
			      followed_.corners == detection.corners && followed_.signs.size() == n;
	last_.signs = followed ? std::move(followed_.signs) : junctionSigns(grey, last_.corners);
	followed_ = {};
}

std::vector<int8_t> BoardTracker::junctionSigns(const cv::Mat &grey, const std::vector<cv::Point2f> &corners) const
{
	std::vector<int8_t> signs(corners.size(), 0);
	for (size_t k = 0; k < corners.size(); ++k) {
		cv::Point2d dp, dq;
		gridSteps(corners, pattern_.cols, pattern_.rows, static_cast<int>(k), &dp, &dq);
		const double s = xJunctionScore(grey, corners[k], dp, dq);
		if (std::isfinite(s) && std::abs(s) >= options_.minJunctionScore)
			signs[k] = s > 0.0 ? 1 : -1;
	}
	return signs;
}

// The last corners, moved at the velocity of the last two detections when
// they are at most maxFrameGap frames apart and moved less than a square a
// frame (more is a board that was put in the other order, or a blur).
std::vector<cv::Point2f> BoardTracker::predict(uint64_t sequence) const
{
	if (last_.corners.empty() || sequence <= last_.sequence ||
	    sequence - last_.sequence > static_cast<uint64_t>(options_.maxFrameGap))
		return {};
	std::vector<cv::Point2f> predicted = last_.corners;
	const uint64_t dt = last_.sequence - before_.sequence;
	if (before_.corners.size() != last_.corners.size() || before_.sequence >= last_.sequence ||
	    dt > static_cast<uint64_t>(options_.maxFrameGap))
		return predicted;
	std::vector<double> moved;
	for (size_t k = 0; k < predicted.size(); ++k)
		moved.push_back(cv::norm(last_.corners[k] - before_.corners[k]) / static_cast<double>(dt));
	if (median(moved) > medianSpacing(last_.corners, pattern_.cols, pattern_.rows))
		return predicted;
	const float ahead = static_cast<float>(sequence - last_.sequence) / static_cast<float>(dt);
	for (size_t k = 0; k < predicted.size(); ++k)
		predicted[k] += ahead * (last_.corners[k] - before_.corners[k]);
	return predicted;
}

Detection BoardTracker::track(const cv::Mat &grey, uint64_t sequence) const
{
	const auto t0 = std::chrono::steady_clock::now();
	Detection d;
	d.imageSize = grey.size();
	Detection::Failure f = Detection::Failure::NoBoard;
	try {
		f = follow(grey, sequence, &d);
	} catch (const cv::Exception &) {
		f = Detection::Failure::NoBoard;
	}
	d.failure = f;
	d.found = d.tracked = f == Detection::Failure::None;
	if (!d.found)
		d.corners.clear();
	d.timeMs = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
	return d;
}

// The prediction refined and checked as a search's corners (refineBoard), then
// against a jump and for the same X junctions as in the frame before.
Detection::Failure BoardTracker::follow(const cv::Mat &grey, uint64_t sequence, Detection *d) const
{
	const int cols = pattern_.cols, rows = pattern_.rows;
	if (!options_.enabled || pattern_.hasMarkers() || grey.type() != CV_8UC1 || cols < 3 || rows < 3)
		return Detection::Failure::NoBoard;
	const std::vector<cv::Point2f> predicted = predict(sequence);
	if (predicted.empty())
		return Detection::Failure::NoBoard;
	if (const auto f = refineBoard(grey, cols, rows, detector_, predicted, d); f != Detection::Failure::None)
		return f;

	std::vector<double> shift;
	for (size_t k = 0; k < predicted.size(); ++k)
		shift.push_back(cv::norm(d->corners[k] - predicted[k]));
	if (median(shift) > options_.maxJumpFraction * d->cornerSpacing)
		return Detection::Failure::NoBoard;
	std::vector<int8_t> signs = junctionSigns(grey, d->corners);
	for (size_t k = 0; k < signs.size(); ++k)
		if (signs[k] == 0 || signs[k] != last_.signs[k])
			return Detection::Failure::NoBoard;
	const std::vector<cv::Point2f> before = d->corners;
	canonicalize(&d->corners, cols, rows);
	followed_ = {};
	if (d->corners == before)
		followed_ = { sequence, d->corners, std::move(signs) };
	return Detection::Failure::None;
}

} // namespace calibd
