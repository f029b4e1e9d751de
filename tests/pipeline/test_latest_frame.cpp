// LatestFrame: the last frame's outcome always, its image only when kept.
#include <gtest/gtest.h>

#include "latest_frame.h"

using namespace calibd;

TEST(LatestFrame, KeepsTheOutcomeAndTheImage)
{
	LatestFrame latest;
	EXPECT_FALSE(latest.outcome());
	cv::Mat grey;
	Detection det;
	EXPECT_FALSE(latest.copy(&grey, &det));

	// One-shot runs: the outcome, no image.
	Detection seen;
	seen.sequence = 7;
	latest.note(seen, "no_board");
	ASSERT_TRUE(latest.outcome());
	EXPECT_EQ(latest.outcome()->sequence, 7u);
	EXPECT_FALSE(latest.outcome()->found);
	EXPECT_EQ(latest.outcome()->decision, "no_board");
	EXPECT_FALSE(latest.copy(&grey, &det));

	seen.sequence = 8;
	seen.found = true;
	latest.update(cv::Mat(4, 6, CV_8UC1, cv::Scalar(9)), seen, "moving");
	std::string decision;
	ASSERT_TRUE(latest.copy(&grey, &det, &decision));
	EXPECT_EQ(grey.size(), cv::Size(6, 4));
	EXPECT_EQ(grey.at<uint8_t>(0, 0), 9);
	EXPECT_EQ(det.sequence, 8u);
	EXPECT_EQ(decision, "moving");
	EXPECT_TRUE(latest.outcome()->found);
	EXPECT_EQ(latest.outcome()->decision, "moving");
}
