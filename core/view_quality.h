#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <opencv2/core/types.hpp>

#include "detection.h"
#include "view.h"

namespace calibd {

// The checks a detection must pass before it can count as a view, whatever the
// gate then thinks of its information: fully inside the image, still (video
// only), sharp, not a copy of a view already kept.
struct QualityOptions {
	// Largest corner motion between consecutive frames of a video, px/frame
	// (the largest over the corners, divided by the frame gap). Above it the
	// board is moving: motion blur and rolling shutter bias the corners.
	double maxMotionPxPerFrame = 1.0;
	// Smallest Detection::sharpness. The detector normalizes it by the local
	// contrast (see Detector: ~1 for a step edge, ~0.4/sigma for a Gaussian
	// blur of sigma px), so the threshold does not depend on the lighting.
	// 0.2 rejects blur wider than ~2 px. 0 disables the check.
	double minSharpness = 0.2;
	// A view whose mean corner distance to a kept view is below this is a
	// duplicate of it, px.
	double duplicatePx = 3.0;
	// Corners must lie at least this far inside the image, px.
	double borderPx = 0.0;

	bool isValid(std::string *error) const;
};

// True when every corner is finite and inside the image (by borderPx).
bool cornersInsideImage(const std::vector<cv::Point2f> &corners, cv::Size imageSize, double borderPx = 0.0);

// Frames between two detections beyond which the earlier one says nothing
// of the later one's motion.
constexpr uint64_t kMaxStillnessGapFrames = 8;

// Corner motion of `det`, px/frame: the largest corner displacement from
// `previous`. When frames were skipped in between (sequence numbers more than
// one apart) the whole displacement over the gap is charged to the last frame,
// an upper bound of its motion while the board moves one way; dividing it by
// the gap would let a board speeding up pass as still. Negative when it cannot
// be measured: previous has no board, or other corners, or is more than
// kMaxStillnessGapFrames frames before. Partial views are compared over the
// corners (by id) both hold, at least half of det's.
double cornerMotionPxPerFrame(const Detection &det, const Detection &previous);

// Mean distance between corresponding corners, px; +inf when the counts differ.
double meanCornerDistance(const std::vector<cv::Point2f> &a, const std::vector<cv::Point2f> &b);
// The same between two views that may each hold a subset of the board's
// corners (ids as in Detection::ids, empty = all in board order), over the
// corners both hold; +inf when those are fewer than 3/4 of either view's.
double meanCornerDistance(const std::vector<cv::Point2f> &a, const std::vector<int> &aIds,
			  const std::vector<cv::Point2f> &b, const std::vector<int> &bIds);

// The kept view `corners` (with `ids`) duplicates, or -1: the first whose mean
// corner distance is below `thresholdPx`.
int findDuplicate(const std::vector<cv::Point2f> &corners, const std::vector<View> &kept, double thresholdPx);
int findDuplicate(const std::vector<cv::Point2f> &corners, const std::vector<int> &ids, const std::vector<View> &kept,
		  double thresholdPx);

} // namespace calibd
