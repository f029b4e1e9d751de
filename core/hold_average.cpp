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

bool HoldAverager::offer(const Detection &det)
{
	if (!active_)
		return false;
	if (complete() || !det.found || det.corners.size() != sum_.size() || det.ids != ids_) {
		active_ = false;
		return false;
	}
	const double limit2 = options_.maxDeviationPx * options_.maxDeviationPx;
	for (size_t i = 0; i < sum_.size(); i++) {
		const cv::Point2d m = sum_[i] / count_;
		const double dx = det.corners[i].x - m.x, dy = det.corners[i].y - m.y;
		// Also false for a NaN corner.
		if (!(dx * dx + dy * dy <= limit2)) {
			active_ = false;
			return false;
		}
	}
	for (size_t i = 0; i < sum_.size(); i++)
		sum_[i] += cv::Point2d(det.corners[i].x, det.corners[i].y);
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
