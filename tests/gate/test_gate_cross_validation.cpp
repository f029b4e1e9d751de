// The held-out check: two halves of a consistent set agree; a set mixing two
// cameras does not.

#include <gtest/gtest.h>

#include <random>

#include "calibrator.h"
#include "cross_validation.h"
#include "protocol_payloads.h"
#include "synthetic_views.h"

using namespace calibd;
using namespace calibd::testing;

namespace {

std::vector<RtCamBoard> poses(const CameraModel &m, const PatternSpec &p)
{
	const int dirs[][2] = { { 0, 0 }, { -1, -1 }, { 1, -1 }, { -1, 1 }, { 1, 1 }, { 0, -1 }, { 0, 1 }, { -1, 0 },
				{ 1, 0 }, { -1, -1 }, { 1, 1 }, { 1, -1 }, { -1, 1 }, { 0, 0 }, { 1, 0 }, { -1, 0 } };
	const double tilts[][2] = { { 0, 0 },     { 30, 0 },   { -30, 0 },  { 0, 35 },   { 0, -35 },  { 20, 25 },
				    { -25, 20 },  { 15, -30 }, { -20, -20 }, { 35, 10 }, { -10, 35 }, { 25, -25 },
				    { -30, -15 }, { 40, 0 },   { 0, 40 },   { 0, -40 } };
	std::vector<RtCamBoard> out;
	for (int i = 0; i < 16; i++)
		out.push_back(poseReaching(m, p, dirs[i][0], dirs[i][1], 0.38, tilts[i][0], tilts[i][1], (i % 3 - 1) * 8.0,
					   20.0));
	return out;
}

} // namespace

TEST(CrossValidation, ConsistentHalvesAgree)
{
	const CameraModel m = trueCamera();
	const PatternSpec p = board9x6();
	std::mt19937 rng(5);
	std::vector<ViewObservation> views;
	for (const auto &pose : poses(m, p))
		views.push_back({ "v" + std::to_string(views.size()), cornersAt(m, p, pose, 0.1, &rng) });
	const CrossValidation cv = crossValidate(Calibrator(), p, m.imageSize, views);
	ASSERT_TRUE(cv.valid) << cv.error;
	EXPECT_EQ(cv.evenViews, 8);
	EXPECT_EQ(cv.oddViews, 8);
	printf("consistent: %s\n", calibd::protocol::toJson(cv).dump().c_str());
	EXPECT_LT(cv.meanDiffPx, 0.3);
	// The halves' own covariances predict their difference (iid corner noise:
	// the 1-sigma of a difference, so within a factor of two of it).
	ASSERT_TRUE(cv.predicted);
	EXPECT_GT(cv.meanDiffPx, 0.5 * cv.predictedMeanDiffPx);
	EXPECT_LT(cv.meanDiffPx, 2.0 * cv.predictedMeanDiffPx);
	// Held out, each half's views fit the other half's model about as well as their own.
	EXPECT_LT(cv.rmsEvenUnderOdd, 1.5 * cv.rmsEven + 0.02);
	EXPECT_LT(cv.rmsOddUnderEven, 1.5 * cv.rmsOdd + 0.02);
}

TEST(CrossValidation, MixedCamerasDisagree)
{
	const CameraModel a = trueCamera();
	CameraModel b = a;
	b.params[CameraModel::K1] = -0.18; // another lens
	b.params[CameraModel::Fx] *= 1.02;
	b.params[CameraModel::Fy] *= 1.02;
	const PatternSpec p = board9x6();
	std::mt19937 rng(5);
	std::vector<ViewObservation> views;
	int i = 0;
	for (const auto &pose : poses(a, p)) {
		// Even views from one camera, odd ones from the other.
		views.push_back({ "v" + std::to_string(i), cornersAt(i % 2 ? b : a, p, pose, 0.1, &rng) });
		i++;
	}
	const CrossValidation cv = crossValidate(Calibrator(), p, a.imageSize, views);
	ASSERT_TRUE(cv.valid) << cv.error;
	printf("mixed: %s\n", calibd::protocol::toJson(cv).dump().c_str());
	EXPECT_GT(cv.worstDiffPx, 2.0);
	EXPECT_GT(cv.rmsEvenUnderOdd, 3.0 * cv.rmsEven);
}

TEST(CrossValidation, TooFewViews)
{
	const CameraModel m = trueCamera();
	const PatternSpec p = board9x6();
	std::vector<ViewObservation> views;
	for (const auto &pose : poses(m, p))
		if (views.size() < 5)
			views.push_back({ "v" + std::to_string(views.size()), cornersAt(m, p, pose) });
	const CrossValidation cv = crossValidate(Calibrator(), p, m.imageSize, views);
	EXPECT_FALSE(cv.valid);
	EXPECT_FALSE(cv.error.empty());
}
