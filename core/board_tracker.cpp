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
	if (pattern.isCharuco() && options.charuco)
		charuco_ = std::make_shared<const CharucoDetector>(pattern, charucoOptions(detector));
}

void BoardTracker::reset()
{
	last_ = {};
	before_ = {};
}

void BoardTracker::update(const cv::Mat &grey, const Detection &detection)
{
	const size_t n = static_cast<size_t>(pattern_.cols) * static_cast<size_t>(pattern_.rows);
	if (charuco_ && options_.enabled && detection.found && !detection.ids.empty() &&
	    detection.ids.size() == detection.corners.size()) {
		before_ = std::move(last_);
		last_ = { detection.sequence, detection.corners, {}, detection.ids, detection.cornerSpacing };
		return;
	}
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
	if (!d.found) {
		d.corners.clear();
		d.ids.clear();
	}
	d.timeMs = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
	return d;
}

// The prediction refined and checked as a search's corners (refineBoard), then
// against a jump and for the same X junctions as in the frame before.
Detection::Failure BoardTracker::follow(const cv::Mat &grey, uint64_t sequence, Detection *d) const
{
	const int cols = pattern_.cols, rows = pattern_.rows;
	if (charuco_ && options_.enabled && grey.type() == CV_8UC1)
		return followCharuco(grey, sequence, d);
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
		followed_ = { sequence, d->corners, std::move(signs), {}, d->cornerSpacing };
	return Detection::Failure::None;
}

// The last corners (ids ascending), moved at the velocity of the last two
// detections when they are at most maxFrameGap frames apart and moved less
// than a square a frame: each corner seen in both at its own, the others at
// the median of those.
bool BoardTracker::predictCharuco(uint64_t sequence, std::vector<int> *ids, std::vector<cv::Point2f> *predicted) const
{
	if (last_.corners.empty() || sequence <= last_.sequence ||
	    sequence - last_.sequence > static_cast<uint64_t>(options_.maxFrameGap))
		return false;
	*ids = last_.ids;
	*predicted = last_.corners;
	const uint64_t dt = last_.sequence - before_.sequence;
	if (before_.corners.empty() || before_.sequence >= last_.sequence || dt > static_cast<uint64_t>(options_.maxFrameGap))
		return true;
	std::vector<cv::Point2f> v(last_.corners.size());
	std::vector<bool> has(v.size(), false);
	std::vector<double> speed, vx, vy;
	for (size_t i = 0, j = 0; i < last_.ids.size(); ++i) {
		while (j < before_.ids.size() && before_.ids[j] < last_.ids[i])
			++j;
		if (j == before_.ids.size() || before_.ids[j] != last_.ids[i])
			continue;
		v[i] = (last_.corners[i] - before_.corners[j]) / static_cast<float>(dt);
		has[i] = true;
		speed.push_back(cv::norm(v[i]));
		vx.push_back(v[i].x);
		vy.push_back(v[i].y);
	}
	if (speed.empty() || median(speed) > last_.spacing)
		return true;
	const cv::Point2f typical(static_cast<float>(median(vx)), static_cast<float>(median(vy)));
	const auto ahead = static_cast<float>(sequence - last_.sequence);
	for (size_t i = 0; i < v.size(); ++i)
		(*predicted)[i] += ahead * (has[i] ? v[i] : typical);
	return true;
}

// The corners followed by id (CharucoDetector::followCorners: those predicted
// and those the grid adds, refined and checked as a search's), then: no jump
// (the corners predicted against where they settled), the X junctions of
// their ids' sign (a corner that is none is dropped), the markers between
// them theirs (else lost: a marker misread now and then on a board followed
// right drops none of its corners), and enough corners left.
Detection::Failure BoardTracker::followCharuco(const cv::Mat &grey, uint64_t sequence, Detection *d) const
{
	std::vector<int> ids;
	std::vector<cv::Point2f> predicted;
	if (!predictCharuco(sequence, &ids, &predicted))
		return Detection::Failure::NoBoard;
	const CharucoDetection r = charuco_->followCorners(grey, ids, predicted);
	if (!r.ok())
		return Detection::Failure::NoBoard;
	std::vector<double> shift;
	for (size_t i = 0, j = 0; i < r.ids.size(); ++i) {
		while (j < ids.size() && ids[j] < r.ids[i])
			++j;
		if (j < ids.size() && ids[j] == r.ids[i])
			shift.push_back(cv::norm(r.corners[i] - predicted[j]));
	}
	markerBoardFigures(grey, detector_, r.corners, d);
	if (shift.empty() || median(shift) > options_.maxJumpFraction * d->cornerSpacing)
		return Detection::Failure::NoBoard;

	const std::vector<bool> junction = charuco_->junctionsHold(grey, r.ids, r.corners, options_.minJunctionScore);
	std::vector<int> keptIds;
	std::vector<cv::Point2f> kept;
	for (size_t i = 0; i < r.ids.size(); ++i)
		if (junction[i]) {
			keptIds.push_back(r.ids[i]);
			kept.push_back(r.corners[i]);
		}
	if (2 * kept.size() < r.ids.size())
		return Detection::Failure::NoBoard; // most corners are no junction of their sign: a jump by a square
	const CharucoDetector::MarkerCheck markers = charuco_->checkMarkers(grey, keptIds, kept);
	if (markers.matched == 0 || 3 * markers.mismatched > markers.matched)
		return Detection::Failure::NoBoard;
	d->ids = std::move(keptIds);
	d->corners = std::move(kept);
	if (!charuco_->enoughCorners(d->ids))
		return Detection::Failure::NoBoard;
	if (d->ids.size() != r.ids.size())
		markerBoardFigures(grey, detector_, d->corners, d);
	return Detection::Failure::None;
}

} // namespace calibd
