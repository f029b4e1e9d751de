#pragma once

// Each corner's weight in the solve, from the covariance its detection
// measured (ViewObservation::cornerCovariance). A corner's error has, per
// axis, the variance its saddle fit measures, but never less than what the
// corners' residuals show of a typical corner (the variance of the residuals
// of an unweighted solve): what no corner's fit can see (the image's
// sampling, a lens the model does not quite follow) is left to the floor.
// Each residual is whitened by the corner's information relative to that
// floor, so a corner the image places clearly worse than a typical one (a
// few pixels of a strongly bent square near a wide lens' rim) counts for
// less, in the direction it is placed poorly, the others count alike, and
// the residuals stay in pixels of a typical corner.

#include <opencv2/core/matx.hpp>

namespace calibd {

// The whitening of one corner's residual (r_u, r_v):
// (uu r_u + uv r_v, vv r_v), the upper Cholesky factor of its relative
// information; the identity for a corner without a covariance.
struct CornerWhitening {
	double uu = 1.0, uv = 0.0, vv = 1.0;
};

// No corner counts for less than this part of a typical one.
constexpr double kMinRelativeInformation = 0.01;

// A covariance (xx, xy, yy) that is finite and positive definite.
bool positiveDefinite(const cv::Vec3f &c);

// One corner's whitening: floor C^-1 with its eigenvalues held within
// [kMinRelativeInformation, 1], `floor` the typical corner's variance per
// axis (px^2); the identity when the floor is not positive or the covariance
// is not positive definite.
CornerWhitening cornerWhitening(const cv::Vec3f &covariance, double floor);

} // namespace calibd
