#pragma once

#include <cstdint>
#include <vector>

#include <opencv2/core/types.hpp>

#include "detection.h"

namespace calibd {

// Averages a view over the still frames that follow it in a video stream.
//
// An operator holds the board still for a moment; a camera at 30 fps sees the
// same pose in 5-30 consecutive frames. The gate accepts the first of them and
// the rest are duplicates, but their corners carry independent noise: the mean
// of n frames has 1/sqrt(n) of one frame's, so the view costs nothing more and
// says more. Frames are merged while the board is found with every corner
// within `maxDeviationPx` of the running mean (the hold goes on) and until
// `maxFrames` are in; the first frame that breaks the hold ends it.
struct HoldAverageOptions {
	int maxFrames = 8;          // frames in one view, the accepted one included; 1: off
	double maxDeviationPx = 1.0;
};

class HoldAverager {
public:
	explicit HoldAverager(HoldAverageOptions options = {}) : options_(options) {}

	// Starts averaging on the view just accepted from a video stream; `ids` as
	// in Detection::ids. Only frames with every corner of the view are merged,
	// on the view's corners: a ChArUco board followed from frame to frame
	// (BoardTracker) gets back the corners the search of the accepted frame
	// missed, and its frames may hold more ids than the view.
	void begin(uint64_t viewId, const std::vector<cv::Point2f> &corners, const std::vector<int> &ids = {});
	// Offers the next frame's detection. True when it was merged into the
	// average (mean() changed); false ends the hold.
	bool offer(const Detection &det);
	// Forgets the average (it was applied to the view, or the view is gone):
	// frames() is 0 until the next begin().
	void end()
	{
		active_ = false;
		count_ = 0;
		sum_.clear();
	}

	bool active() const { return active_; }
	// True once maxFrames are in: nothing more will be merged.
	bool complete() const { return count_ >= options_.maxFrames; }
	uint64_t viewId() const { return viewId_; }
	int frames() const { return count_; }
	std::vector<cv::Point2f> mean() const;

private:
	HoldAverageOptions options_;
	bool active_ = false;
	uint64_t viewId_ = 0;
	int count_ = 0;
	bool viewCorners(const Detection &det, std::vector<cv::Point2f> *out) const;

	std::vector<cv::Point2d> sum_;
	std::vector<int> ids_;
};

} // namespace calibd
