// Corner integrity on a real detection: a corner moved onto the neighbouring
// saddle and one slid along an edge are caught, refined again from where their
// neighbours put them, or the view is refused.

#include "corner_integrity.h"
#include "detector.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

using namespace calibd;

namespace {

struct RealView {
	cv::Mat grey;
	Detection d;
};

RealView left(const char *name)
{
	RealView v;
	v.grey = cv::imread(std::string(CALIBD_TEST_DATA) + "/opencv-left/" + name, cv::IMREAD_GRAYSCALE);
	std::string err;
	DetectorOptions o;
	o.timeBudgetMs = 5000.0;
	o.exhaustive = true;
	v.d = Detector(*PatternSpec::parse("chessboard:9x6:0.025", &err), o).detect(v.grey);
	return v;
}

} // namespace

TEST(CornerIntegrity, TrueCornersAreOnTheGrid)
{
	for (const char *name : { "left01.jpg", "left02.jpg", "left12.jpg" }) {
		const RealView v = left(name);
		ASSERT_TRUE(v.d.found) << name;
		double worst = 0.0;
		for (double r : gridResiduals(v.d.corners, 9, 6))
			worst = std::max(worst, r);
		std::printf("%s: largest grid residual %.3f of the spacing\n", name, worst);
		EXPECT_LT(worst, 0.05) << name;
		EXPECT_TRUE(offGridCorners(v.d.corners, 9, 6, 0.15).empty()) << name;
	}
}

TEST(CornerIntegrity, CatchesACornerOnTheNextSaddleAndOneOnAnEdge)
{
	const RealView v = left("left01.jpg");
	ASSERT_TRUE(v.d.found);
	std::vector<cv::Point2f> c = v.d.corners;
	const int jumped = 2 * 9 + 4, slid = 4 * 9 + 6; // inner corners
	c[jumped] = v.d.corners[jumped + 1];                                     // onto the next saddle
	c[slid] = 0.6f * v.d.corners[slid] + 0.4f * v.d.corners[slid + 9];         // along the edge to the next row
	std::vector<int> off = offGridCorners(c, 9, 6, 0.15);
	std::sort(off.begin(), off.end());
	EXPECT_EQ(off, (std::vector<int>{ jumped, slid }));

	// enforceGrid restarts both from their predictions and refines them back.
	CornerRefineOptions ro;
	std::vector<int> windows = fitHalfWindows(c, 9, 6, v.grey.size(), ro);
	const GridCheck g = enforceGrid(v.grey, 9, 6, v.d.corners, ro, GridCheckOptions{}, &windows, &c);
	ASSERT_TRUE(g.ok);
	EXPECT_EQ(g.rerefined.size(), 2u);
	EXPECT_LT(cv::norm(c[jumped] - v.d.corners[jumped]), 0.1);
	EXPECT_LT(cv::norm(c[slid] - v.d.corners[slid]), 0.1);
}

// A partial (ChArUco) view: the missing corners, marked absent, are neither
// checked nor used to predict the others; the one that jumped is still found.
TEST(CornerIntegrity, AbsentCornersAreLeftOutOfThePredictions)
{
	const RealView v = left("left01.jpg");
	ASSERT_TRUE(v.d.found);
	std::vector<cv::Point2f> c = v.d.corners;
	std::vector<bool> absent(c.size(), false);
	for (int q = 0; q < 6; ++q)
		for (int p = 0; p < 3; ++p) {
			absent[q * 9 + p] = true; // the left third of the board out of view
			c[q * 9 + p] = cv::Point2f(0.0f, 0.0f);
		}
	const int jumped = 2 * 9 + 6;
	c[jumped] = v.d.corners[jumped + 1];
	std::vector<GridPrediction> pred;
	EXPECT_EQ(offGridCorners(c, 9, 6, 0.15, &pred, &absent), (std::vector<int>{ jumped }));
	EXPECT_TRUE(pred[jumped].ok);
	EXPECT_LT(cv::norm(cv::Point2d(v.d.corners[jumped]) - pred[jumped].position), 0.1 * pred[jumped].spacing);
	// Without the mask the missing corners (at the origin) read as corners off the grid.
	EXPECT_GT(offGridCorners(c, 9, 6, 0.15).size(), 1u);
}

TEST(CornerIntegrity, ACornerThatMovedFarFromItsEstimateIsCheckedAgain)
{
	const RealView v = left("left03.jpg");
	ASSERT_TRUE(v.d.found);
	// The refined corner is where it should be, but the estimate it came from
	// was a square away: it is refined again from the prediction, and stays.
	std::vector<cv::Point2f> estimates = v.d.corners, c = v.d.corners;
	estimates[20] = v.d.corners[21];
	CornerRefineOptions ro;
	std::vector<int> windows = fitHalfWindows(c, 9, 6, v.grey.size(), ro);
	const GridCheck g = enforceGrid(v.grey, 9, 6, estimates, ro, GridCheckOptions{}, &windows, &c);
	ASSERT_TRUE(g.ok);
	EXPECT_EQ(g.rerefined, (std::vector<int>{ 20 }));
	EXPECT_LT(cv::norm(c[20] - v.d.corners[20]), 0.1);
}

TEST(CornerIntegrity, ACornerThatStaysOffTheGridRefusesTheView)
{
	const RealView v = left("left01.jpg");
	ASSERT_TRUE(v.d.found);
	std::vector<cv::Point2f> c = v.d.corners;
	c[30] = v.d.corners[31];
	// A bound no real corner meets (0.2 % of the spacing): after the second
	// refinement some corner is still off (or, with most set aside, cannot be
	// predicted: residual -1), and the view is refused with it.
	GridCheckOptions strict;
	strict.maxResidual = 0.002;
	CornerRefineOptions ro;
	std::vector<int> windows = fitHalfWindows(c, 9, 6, v.grey.size(), ro);
	const GridCheck g = enforceGrid(v.grey, 9, 6, v.d.corners, ro, strict, &windows, &c);
	EXPECT_FALSE(g.ok);
	EXPECT_GE(g.offGrid, 0);
	EXPECT_TRUE(g.residual > 0.002 || g.residual == -1.0) << g.residual;
}
