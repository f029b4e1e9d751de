#include "view_quality.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "option_error.h"

namespace calibd {

bool QualityOptions::isValid(std::string *error) const
{
	if (!std::isfinite(maxMotionPxPerFrame) || maxMotionPxPerFrame <= 0.0)
		return optionError(error, "max_motion_px_per_frame", "must be > 0 px/frame");
	if (!std::isfinite(minSharpness) || minSharpness < 0.0)
		return optionError(error, "min_sharpness", "must be >= 0");
	if (!std::isfinite(duplicatePx) || duplicatePx < 0.0)
		return optionError(error, "duplicate_px", "must be >= 0 px");
	if (!std::isfinite(borderPx) || borderPx < 0.0)
		return optionError(error, "border_px", "must be >= 0 px");
	return true;
}

bool cornersInsideImage(const std::vector<cv::Point2f> &corners, cv::Size imageSize, double borderPx)
{
	if (corners.empty() || imageSize.width <= 0 || imageSize.height <= 0)
		return false;
	// Pixel centres are integers: the image spans [-0.5, size - 0.5].
	const double lo = -0.5 + borderPx;
	const double hiX = imageSize.width - 0.5 - borderPx;
	const double hiY = imageSize.height - 0.5 - borderPx;
	for (const auto &p : corners) {
		if (!std::isfinite(p.x) || !std::isfinite(p.y))
			return false;
		if (p.x < lo || p.y < lo || p.x > hiX || p.y > hiY)
			return false;
	}
	return true;
}

namespace {

// Calls f(i, j) for each corner i of a and j of b with the same id (empty ids:
// corner i has id i); returns how many.
template <typename F>
size_t forCommonCorners(size_t aCount, const std::vector<int> &aIds, size_t bCount, const std::vector<int> &bIds, F f)
{
	auto idOf = [](const std::vector<int> &ids, size_t i) { return ids.empty() ? static_cast<int>(i) : ids[i]; };
	size_t i = 0, j = 0, n = 0;
	while (i < aCount && j < bCount) {
		const int a = idOf(aIds, i), b = idOf(bIds, j);
		if (a < b) {
			++i;
		} else if (b < a) {
			++j;
		} else {
			f(i++, j++);
			++n;
		}
	}
	return n;
}

} // namespace

double cornerMotionPxPerFrame(const Detection &det, const Detection &previous)
{
	if (!det.found || !previous.found || det.corners.empty())
		return -1.0;
	// Frames skipped in between (a busy detector on a paced stream): the
	// displacement over the gap is not spread over its frames — a board
	// speeding up moves most in the last one — but charged to the last frame
	// whole, which bounds its motion while the board moves one way. Too long a
	// gap says nothing of the frame itself.
	if (det.sequence > previous.sequence && det.sequence - previous.sequence > kMaxStillnessGapFrames)
		return -1.0;
	double worst = 0.0;
	const size_t common = forCommonCorners(
		det.corners.size(), det.ids, previous.corners.size(), previous.ids, [&](size_t i, size_t j) {
			const double d = std::hypot(det.corners[i].x - previous.corners[j].x,
						    det.corners[i].y - previous.corners[j].y);
			worst = std::isfinite(d) ? std::max(worst, d) : std::numeric_limits<double>::infinity();
		});
	if (2 * common < det.corners.size() || common == 0 || !std::isfinite(worst))
		return -1.0;
	return worst;
}

double meanCornerDistance(const std::vector<cv::Point2f> &a, const std::vector<cv::Point2f> &b)
{
	if (a.empty() || a.size() != b.size())
		return std::numeric_limits<double>::infinity();
	double sum = 0.0;
	for (size_t i = 0; i < a.size(); i++)
		sum += std::hypot(a[i].x - b[i].x, a[i].y - b[i].y);
	const double m = sum / a.size();
	return std::isfinite(m) ? m : std::numeric_limits<double>::infinity();
}

double meanCornerDistance(const std::vector<cv::Point2f> &a, const std::vector<int> &aIds,
			  const std::vector<cv::Point2f> &b, const std::vector<int> &bIds)
{
	if (aIds.empty() && bIds.empty())
		return meanCornerDistance(a, b);
	double sum = 0.0;
	const size_t n = forCommonCorners(a.size(), aIds, b.size(), bIds, [&](size_t i, size_t j) {
		sum += std::hypot(a[i].x - b[j].x, a[i].y - b[j].y);
	});
	if (n == 0 || 4 * n < 3 * std::max(a.size(), b.size()))
		return std::numeric_limits<double>::infinity();
	const double m = sum / n;
	return std::isfinite(m) ? m : std::numeric_limits<double>::infinity();
}

int findDuplicate(const std::vector<cv::Point2f> &corners, const std::vector<View> &kept, double thresholdPx)
{
	return findDuplicate(corners, {}, kept, thresholdPx);
}

int findDuplicate(const std::vector<cv::Point2f> &corners, const std::vector<int> &ids, const std::vector<View> &kept,
		  double thresholdPx)
{
	for (size_t i = 0; i < kept.size(); i++)
		if (meanCornerDistance(corners, ids, kept[i].corners, kept[i].ids) < thresholdPx)
			return static_cast<int>(i);
	return -1;
}

} // namespace calibd
