// Each corner's weight in the solve from its measured covariance.

#include <cmath>

#include <gtest/gtest.h>

#include "corner_weights.h"

using namespace calibd;

namespace {

ViewObservation view(const std::vector<cv::Vec3f> &covariance)
{
	ViewObservation v;
	v.name = "v";
	v.imagePoints.assign(covariance.size(), cv::Point2f(10.0f, 10.0f));
	v.cornerCovariance = covariance;
	return v;
}

// The relative information L^T L of a whitening.
cv::Matx22d information(const CornerWhitening &w)
{
	return { w.uu * w.uu, w.uu * w.uv, w.uu * w.uv, w.uv * w.uv + w.vv * w.vv };
}

bool identity(const CornerWhitening &w)
{
	return w.uu == 1.0 && w.uv == 0.0 && w.vv == 1.0;
}

} // namespace

TEST(CornerWeights, WithoutCovariancesEveryCornerCountsAlike)
{
	ViewObservation plain;
	plain.imagePoints.assign(5, cv::Point2f(1.0f, 2.0f));
	const auto w = cornerWhitening({ plain, view({ {}, {}, {} }) });
	ASSERT_EQ(w.size(), 2u);
	ASSERT_EQ(w[0].size(), 5u);
	ASSERT_EQ(w[1].size(), 3u);
	for (const auto &v : w)
		for (const CornerWhitening &c : v)
			EXPECT_TRUE(identity(c));
}

// Ten typical corners (variance s2) beside a few others: one four times the
// typical variance along x counts a quarter along x and as a typical one
// along y; none counts more than a typical corner, and one a thousand times
// worse a hundredth.
TEST(CornerWeights, TheTypicalCornerSetsTheScale)
{
	const float s2 = 1e-4f;
	std::vector<cv::Vec3f> typicalOnes(10, cv::Vec3f(s2, 0, s2));
	typicalOnes.push_back({ 4 * s2, 0, s2 });
	const auto w = cornerWhitening({ view(typicalOnes),
					 view({ { 0.25f * s2, 0, 0.25f * s2 }, { 1000 * s2, 0, 1000 * s2 }, {},
						{ s2, 2 * s2, s2 } }) });
	const cv::Matx22d typical = information(w[0][0]);
	EXPECT_NEAR(typical(0, 0), 1.0, 1e-9);
	EXPECT_NEAR(typical(1, 1), 1.0, 1e-9);
	EXPECT_NEAR(typical(0, 1), 0.0, 1e-9);
	const cv::Matx22d wide = information(w[0][10]);
	EXPECT_NEAR(wide(0, 0), 0.25, 1e-6);
	EXPECT_NEAR(wide(1, 1), 1.0, 1e-6);
	EXPECT_NEAR(wide(0, 1), 0.0, 1e-6);
	const cv::Matx22d precise = information(w[1][0]);
	EXPECT_NEAR(precise(0, 0), 1.0, 1e-6); // held at a typical corner's
	EXPECT_NEAR(precise(1, 1), 1.0, 1e-6);
	const cv::Matx22d poor = information(w[1][1]);
	EXPECT_NEAR(poor(0, 0), kMinRelativeInformation, 1e-6);
	EXPECT_NEAR(poor(1, 1), kMinRelativeInformation, 1e-6);
	EXPECT_TRUE(identity(w[1][2])); // unknown
	EXPECT_TRUE(identity(w[1][3])); // not positive definite
}

// A corner placed poorly along one diagonal counts less along that diagonal only.
TEST(CornerWeights, AnElongatedCovarianceWeighsItsDirection)
{
	const float s2 = 1e-4f;
	// Variance 9 s2 along (1, 1) / sqrt(2), s2 across it.
	const float a = 5 * s2, b = 4 * s2;
	std::vector<cv::Vec3f> corners(10, cv::Vec3f(s2, 0, s2));
	corners.push_back({ a, b, a });
	const auto w = cornerWhitening({ view(corners) });
	const cv::Matx22d info = information(w[0][10]);
	const cv::Vec2d along(M_SQRT1_2, M_SQRT1_2), across(M_SQRT1_2, -M_SQRT1_2);
	EXPECT_NEAR((along.t() * info * along)(0), 1.0 / 9.0, 1e-6);
	EXPECT_NEAR((across.t() * info * across)(0), 1.0, 1e-6);
	EXPECT_NEAR((along.t() * info * across)(0), 0.0, 1e-6);
}
