#include "hold_average.h"

#include <cmath>

namespace calibd {

void HoldAverager::begin(uint64_t viewId, const std::vector<cv::Point2f> &corners, const std::vector<int> &ids)
{
	viewId_ = viewId;
	ids_ = ids;
	count_ = 1;
	sum_.assign(corners.begin(), corners.end());
	active_ = options_.maxFrames > 1 && !corners.empty();
}

// The detection's corners of the view's ids, in the view's order; false when
// it lacks one of them.
bool HoldAverager::viewCorners(const Detection &det, std::vector<cv::Point2f> *out) const
{
	if (det.ids == ids_) {
		*out = det.corners;
		return det.corners.size() == sum_.size();
	}
	if (ids_.empty() || det.ids.size() != det.corners.size())
		return false;
	out->clear();
	for (size_t i = 0, j = 0; i < ids_.size(); ++i) {
		while (j < det.ids.size() && det.ids[j] < ids_[i])
			++j;
		if (j == det.ids.size() || det.ids[j] != ids_[i])
			return false;
		out->push_back(det.corners[j]);
	}
	return out->size() == sum_.size();
}

bool HoldAverager::offer(const Detection &det)
{
	if (!active_)
		return false;
	std::vector<cv::Point2f> corners;
	if (complete() || !det.found || !viewCorners(det, &corners)) {
		active_ = false;
		return false;
	}
	const double limit2 = options_.maxDeviationPx * options_.maxDeviationPx;
	for (size_t i = 0; i < sum_.size(); i++) {
		const cv::Point2d m = sum_[i] / count_;
		const double dx = corners[i].x - m.x, dy = corners[i].y - m.y;
		// Also false for a NaN corner.
		if (!(dx * dx + dy * dy <= limit2)) {
			active_ = false;
			return false;
		}
	}
	for (size_t i = 0; i < sum_.size(); i++)
		sum_[i] += cv::Point2d(corners[i].x, corners[i].y);
	count_++;
	return true;
}

std::vector<cv::Point2f> HoldAverager::mean() const
{
	std::vector<cv::Point2f> out(sum_.size());
	for (size_t i = 0; i < sum_.size(); i++)
		out[i] = cv::Point2f(static_cast<float>(sum_[i].x / count_), static_cast<float>(sum_[i].y / count_));
	return out;
}

} // namespace calibd
