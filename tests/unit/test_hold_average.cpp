#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "hold_average.h"

using namespace calibd;

namespace {

std::vector<cv::Point2f> grid()
{
	std::vector<cv::Point2f> c;
	for (int y = 0; y < 6; y++)
		for (int x = 0; x < 9; x++)
			c.emplace_back(100.0f + 30.0f * x, 80.0f + 30.0f * y);
	return c;
}

Detection noisy(const std::vector<cv::Point2f> &truth, double sigma, std::mt19937 *rng)
{
	std::normal_distribution<double> n(0.0, sigma);
	Detection d;
	d.found = true;
	d.failure = Detection::Failure::None;
	d.imageSize = { 640, 480 };
	for (const auto &p : truth)
		d.corners.emplace_back(static_cast<float>(p.x + n(*rng)), static_cast<float>(p.y + n(*rng)));
	return d;
}

double rmsError(const std::vector<cv::Point2f> &a, const std::vector<cv::Point2f> &truth)
{
	double s = 0;
	for (size_t i = 0; i < a.size(); i++)
		s += std::pow(a[i].x - truth[i].x, 2) + std::pow(a[i].y - truth[i].y, 2);
	return std::sqrt(s / a.size());
}

} // namespace

TEST(HoldAverage, MeanOfAHoldHasLessNoiseThanOneFrame)
{
	std::mt19937 rng(5);
	const auto truth = grid();
	HoldAverageOptions o;
	o.maxFrames = 9;
	HoldAverager avg(o);
	const Detection first = noisy(truth, 0.1, &rng);
	avg.begin(7, first.corners);
	EXPECT_TRUE(avg.active());
	EXPECT_EQ(avg.viewId(), 7u);
	for (int i = 1; i < 9; i++) {
		EXPECT_FALSE(avg.complete());
		EXPECT_TRUE(avg.offer(noisy(truth, 0.1, &rng))) << i;
	}
	EXPECT_EQ(avg.frames(), 9);
	EXPECT_TRUE(avg.complete());
	// 1/sqrt(9) of one frame's noise, give or take the sampling.
	const double one = rmsError(first.corners, truth), mean = rmsError(avg.mean(), truth);
	EXPECT_LT(mean, 0.5 * one) << one << " -> " << mean;
	// Full: the next frame is not merged and ends the hold.
	EXPECT_FALSE(avg.offer(noisy(truth, 0.1, &rng)));
	EXPECT_FALSE(avg.active());
	EXPECT_EQ(avg.frames(), 9);
}

TEST(HoldAverage, TheHoldEndsWhenTheBoardMovesOrIsLost)
{
	std::mt19937 rng(6);
	const auto truth = grid();
	HoldAverager avg;
	avg.begin(1, truth);
	ASSERT_TRUE(avg.offer(noisy(truth, 0.05, &rng)));
	// One corner 1.5 px off the mean: the board moved.
	Detection moved = noisy(truth, 0.0, &rng);
	moved.corners[20].x += 1.5f;
	EXPECT_FALSE(avg.offer(moved));
	EXPECT_FALSE(avg.active());
	EXPECT_EQ(avg.frames(), 2);
	const auto mean = avg.mean();
	EXPECT_LT(rmsError(mean, truth), 0.1) << "the moved frame must not be in the mean";

	// Lost board, a different corner count and a NaN corner end it too.
	for (int k = 0; k < 3; k++) {
		avg.begin(2, truth);
		Detection d = noisy(truth, 0.0, &rng);
		if (k == 0)
			d.found = false;
		else if (k == 1)
			d.corners.pop_back();
		else
			d.corners[3].y = NAN;
		EXPECT_FALSE(avg.offer(d)) << k;
		EXPECT_FALSE(avg.active()) << k;
		EXPECT_EQ(avg.frames(), 1) << k;
	}
}

TEST(HoldAverage, OneFrameMeansOff)
{
	HoldAverageOptions o;
	o.maxFrames = 1;
	HoldAverager avg(o);
	avg.begin(1, grid());
	EXPECT_FALSE(avg.active());
	Detection d;
	d.found = true;
	d.corners = grid();
	EXPECT_FALSE(avg.offer(d));
	EXPECT_EQ(avg.frames(), 1);
}

// A partial view (ids): a frame with every corner of the view and more (a
// followed ChArUco board gets back corners the accepted frame's search
// missed) is merged on the view's corners; one that lacks a corner of the
// view ends the hold.
TEST(HoldAverage, PartialViewsMergeFramesHoldingTheirCorners)
{
	std::mt19937 rng(8);
	const auto all = grid();
	std::vector<int> viewIds;
	std::vector<cv::Point2f> viewTruth;
	for (int k = 0; k < static_cast<int>(all.size()); k += 2) {
		viewIds.push_back(k);
		viewTruth.push_back(all[static_cast<size_t>(k)]);
	}
	auto frame = [&](const std::vector<int> &ids) {
		std::vector<cv::Point2f> truth;
		for (int k : ids)
			truth.push_back(all[static_cast<size_t>(k)]);
		Detection d = noisy(truth, 0.05, &rng);
		d.ids = ids;
		return d;
	};
	std::vector<int> more(all.size());
	for (size_t k = 0; k < more.size(); ++k)
		more[k] = static_cast<int>(k);
	HoldAverager avg;
	const Detection first = frame(viewIds);
	avg.begin(1, first.corners, viewIds);
	for (int i = 0; i < 5; ++i)
		ASSERT_TRUE(avg.offer(frame(more))) << "a frame with more corners than the view, " << i;
	EXPECT_EQ(avg.frames(), 6);
	ASSERT_EQ(avg.mean().size(), viewTruth.size());
	EXPECT_LT(rmsError(avg.mean(), viewTruth), rmsError(first.corners, viewTruth));

	std::vector<int> fewer = viewIds;
	fewer.erase(fewer.begin() + 3);
	EXPECT_FALSE(avg.offer(frame(fewer)));
	EXPECT_FALSE(avg.active());
	EXPECT_EQ(avg.frames(), 6);
}
