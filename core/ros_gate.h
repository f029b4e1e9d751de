#pragma once

#include <array>
#include <string>
#include <vector>

#include <opencv2/core/types.hpp>

#include "coverage.h"
#include "detection.h"
#include "pattern.h"

namespace calibd {

// ROS camera_calibration's sample selection, as a baseline to measure our gate
// against: a view is kept when its (x, y, size, skew) differs by an L1 distance
// of more than 0.2 from every kept view (is_good_sample()); collection is
// "good enough" at 40 samples or when all four progress bars are full
// (compute_goodenough()).
struct RosGateOptions {
	// ROS's param_thresh.
	double paramThreshold = 0.2;
	// ROS's sample count at which calibration is offered.
	int maxSamples = 40;
	// ROS's max_chessboard_speed in px/frame (the largest corner motion from
	// the previous frame); <= 0 disables it, which is ROS's default.
	double maxMotionPxPerFrame = 0.0;
	// Bars' target ranges (ROS's param_ranges).
	std::array<double, 4> ranges{ 0.7, 0.7, 0.4, 0.5 };
};

class RosGate {
public:
	RosGate(const PatternSpec &pattern, RosGateOptions options = {});

	// Offers one detection (`previous`: the frame before, for the speed check,
	// or nullptr). Returns true when it is kept. Nothing is kept once done().
	bool consider(const Detection &det, const Detection *previous);

	// 40 samples, or every bar full.
	bool done() const;
	std::array<double, 4> progress() const;
	const std::vector<std::vector<cv::Point2f>> &samples() const { return samples_; }
	const std::vector<std::string> &names() const { return names_; }

private:
	PatternSpec pattern_;
	RosGateOptions options_;
	std::vector<RosParams> params_;
	std::vector<std::vector<cv::Point2f>> samples_;
	std::vector<std::string> names_;
};

} // namespace calibd
