// Each corner's weight in the solve (corner_weights.h).
#include "corner_weights.h"

#include <algorithm>
#include <cmath>

namespace calibd {

namespace {

bool positiveDefinite(const cv::Vec3f &c)
{
	return std::isfinite(c[0]) && std::isfinite(c[1]) && std::isfinite(c[2]) && c[0] > 0.0f && c[2] > 0.0f &&
	       double(c[0]) * c[2] - double(c[1]) * c[1] > 0.0;
}

// The kTypicalQuantile of (xx + yy) / 2 over the views' corners; 0 when none has a covariance.
double typicalVariance(const std::vector<ViewObservation> &views)
{
	std::vector<double> v;
	for (const ViewObservation &o : views)
		for (const cv::Vec3f &c : o.cornerCovariance)
			if (positiveDefinite(c))
				v.push_back(0.5 * (double(c[0]) + c[2]));
	if (v.empty())
		return 0.0;
	const auto mid = v.begin() + static_cast<std::ptrdiff_t>(kTypicalQuantile * (v.size() - 1));
	std::nth_element(v.begin(), mid, v.end());
	return *mid;
}

// sigma2 C^-1 with its eigenvalues clamped, factored as L^T L, L upper triangular.
CornerWhitening whitening(const cv::Vec3f &cov, double sigma2)
{
	const double a = cov[0], b = cov[1], c = cov[2];
	const double det = a * c - b * b;
	// The information and its eigen decomposition (symmetric 2x2).
	const double i00 = sigma2 * c / det, i01 = -sigma2 * b / det, i11 = sigma2 * a / det;
	const double mean = 0.5 * (i00 + i11), diff = std::hypot(0.5 * (i00 - i11), i01);
	const double angle = 0.5 * std::atan2(2.0 * i01, i00 - i11);
	const double l1 = std::clamp(mean + diff, kMinRelativeInformation, 1.0);
	const double l2 = std::clamp(mean - diff, kMinRelativeInformation, 1.0);
	const double cs = std::cos(angle), sn = std::sin(angle);
	const double j00 = l1 * cs * cs + l2 * sn * sn, j01 = (l1 - l2) * cs * sn, j11 = l1 * sn * sn + l2 * cs * cs;
	CornerWhitening w;
	w.uu = std::sqrt(j00);
	w.uv = j01 / w.uu;
	w.vv = std::sqrt(std::max(j11 - w.uv * w.uv, kMinRelativeInformation * kMinRelativeInformation));
	return w;
}

} // namespace

std::vector<std::vector<CornerWhitening>> cornerWhitening(const std::vector<ViewObservation> &views)
{
	std::vector<std::vector<CornerWhitening>> out(views.size());
	const double sigma2 = typicalVariance(views);
	for (size_t i = 0; i < views.size(); ++i) {
		const ViewObservation &v = views[i];
		out[i].assign(v.imagePoints.size(), CornerWhitening{});
		if (!(sigma2 > 0.0) || v.cornerCovariance.size() != v.imagePoints.size())
			continue;
		for (size_t k = 0; k < v.imagePoints.size(); ++k)
			if (positiveDefinite(v.cornerCovariance[k]))
				out[i][k] = whitening(v.cornerCovariance[k], sigma2);
	}
	return out;
}

} // namespace calibd
