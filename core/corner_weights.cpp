// Each corner's weight in the solve (corner_weights.h).
#include "corner_weights.h"

#include <algorithm>
#include <cmath>

namespace calibd {

bool positiveDefinite(const cv::Vec3f &c)
{
	return std::isfinite(c[0]) && std::isfinite(c[1]) && std::isfinite(c[2]) && c[0] > 0.0f && c[2] > 0.0f &&
	       double(c[0]) * c[2] - double(c[1]) * c[1] > 0.0;
}

CornerWhitening cornerWhitening(const cv::Vec3f &cov, double floor)
{
	if (!(floor > 0.0) || !std::isfinite(floor) || !positiveDefinite(cov))
		return {};
	const double a = cov[0], b = cov[1], c = cov[2];
	const double det = a * c - b * b;
	// The relative information and its eigen decomposition (symmetric 2x2).
	const double i00 = floor * c / det, i01 = -floor * b / det, i11 = floor * a / det;
	const double mean = 0.5 * (i00 + i11), diff = std::hypot(0.5 * (i00 - i11), i01);
	const double angle = 0.5 * std::atan2(2.0 * i01, i00 - i11);
	const double l1 = std::clamp(mean + diff, kMinRelativeInformation, 1.0);
	const double l2 = std::clamp(mean - diff, kMinRelativeInformation, 1.0);
	if (l1 == 1.0 && l2 == 1.0)
		return {};
	const double cs = std::cos(angle), sn = std::sin(angle);
	const double j00 = l1 * cs * cs + l2 * sn * sn, j01 = (l1 - l2) * cs * sn, j11 = l1 * sn * sn + l2 * cs * cs;
	CornerWhitening w;
	w.uu = std::sqrt(j00);
	w.uv = j01 / w.uu;
	w.vv = std::sqrt(std::max(j11 - w.uv * w.uv, kMinRelativeInformation * kMinRelativeInformation));
	return w;
}

} // namespace calibd
