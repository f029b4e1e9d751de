// Each corner's weight in the solve from its measured covariance.

#include <cmath>

#include <gtest/gtest.h>

#include "corner_weights.h"

using namespace calibd;

namespace {

// The relative information L^T L of a whitening.
cv::Matx22d information(const CornerWhitening &w)
{
	return { w.uu * w.uu, w.uu * w.uv, w.uu * w.uv, w.uv * w.uv + w.vv * w.vv };
}

bool identity(const CornerWhitening &w)
{
	return w.uu == 1.0 && w.uv == 0.0 && w.vv == 1.0;
}

constexpr double kFloor = 1e-4; // a typical corner's variance per axis, px^2

} // namespace

// A corner placed no worse than the residuals show of a typical one counts
// as one, however small its own covariance; so does one without a covariance.
TEST(CornerWeights, CornersWithinTheFloorCountAlike)
{
	EXPECT_TRUE(identity(cornerWhitening({ float(kFloor), 0.0f, float(kFloor) }, kFloor)));
	EXPECT_TRUE(identity(cornerWhitening({ float(0.01 * kFloor), 0.0f, float(0.01 * kFloor) }, kFloor)));
	EXPECT_TRUE(identity(cornerWhitening({}, kFloor)));                            // unknown
	EXPECT_TRUE(identity(cornerWhitening({ 1e-4f, 2e-4f, 1e-4f }, kFloor)));       // not positive definite
	EXPECT_TRUE(identity(cornerWhitening({ NAN, 0.0f, 1e-4f }, kFloor)));          // not finite
	EXPECT_TRUE(identity(cornerWhitening({ 1e-2f, 0.0f, 1e-2f }, 0.0)));           // no floor
	EXPECT_TRUE(identity(cornerWhitening({ 1e-2f, 0.0f, 1e-2f }, NAN)));
}

// Four times the floor's variance along x: a quarter of a corner along x, a
// whole one along y; a thousand times: held at a hundredth.
TEST(CornerWeights, ACornerPlacedWorseCountsLessAlongItsWorseAxis)
{
	const cv::Matx22d wide = information(cornerWhitening({ float(4 * kFloor), 0.0f, float(kFloor) }, kFloor));
	EXPECT_NEAR(wide(0, 0), 0.25, 1e-6);
	EXPECT_NEAR(wide(1, 1), 1.0, 1e-6);
	EXPECT_NEAR(wide(0, 1), 0.0, 1e-6);
	const cv::Matx22d poor = information(cornerWhitening({ float(1000 * kFloor), 0.0f, float(1000 * kFloor) }, kFloor));
	EXPECT_NEAR(poor(0, 0), kMinRelativeInformation, 1e-6);
	EXPECT_NEAR(poor(1, 1), kMinRelativeInformation, 1e-6);
}

// An anisotropic covariance: 9 times the floor along (1, 1) / sqrt(2), the
// floor across it: a ninth along, a whole corner across.
TEST(CornerWeights, TheWhiteningFollowsTheCovariancesAxes)
{
	const float a = float(5 * kFloor), b = float(4 * kFloor);
	const cv::Matx22d info = information(cornerWhitening({ a, b, a }, kFloor));
	const cv::Vec2d along(M_SQRT1_2, M_SQRT1_2), across(M_SQRT1_2, -M_SQRT1_2);
	EXPECT_NEAR((along.t() * info * along)(0), 1.0 / 9.0, 1e-6);
	EXPECT_NEAR((across.t() * info * across)(0), 1.0, 1e-6);
	EXPECT_NEAR((along.t() * info * across)(0), 0.0, 1e-6);
}
