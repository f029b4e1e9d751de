#pragma once

// Each corner's weight in the solve, from the covariance its detection
// measured (ViewObservation::cornerCovariance): the residual is whitened by
// the corner's information relative to a typical corner of the same views,
// so a corner the image places poorly (a few pixels of a strongly bent
// square near a wide lens' rim) counts for less, in the direction it is
// placed poorly, and the residuals stay in pixels of a typical corner.

#include <vector>

#include "calibration.h"

namespace calibd {

// The whitening of one corner's residual (r_u, r_v):
// (uu r_u + uv r_v, vv r_v), the upper Cholesky factor of its relative
// information; the identity for a corner without a covariance.
struct CornerWhitening {
	double uu = 1.0, uv = 0.0, vv = 1.0;
};

// Relative information of a corner: sigma^2 C^-1, sigma^2 the
// kTypicalQuantile over every corner with a covariance of the mean of its two
// variances, its eigenvalues held within [kMinRelativeInformation, 1]: most
// corners count alike, as without weights (their covariances differ by less
// than what they leave out: the renderer's area quantization, a lens' model
// error; weighed by the median, a rendered rational lens' model error doubled),
// and only those the image places clearly worse count less; none less than a
// hundredth.
constexpr double kTypicalQuantile = 0.9;
constexpr double kMinRelativeInformation = 0.01;

// One entry per view and corner of `views` (identity where a view has no
// covariances, or a corner has none: zeros, or not positive definite).
std::vector<std::vector<CornerWhitening>> cornerWhitening(const std::vector<ViewObservation> &views);

} // namespace calibd
