// FrameStats: counts, decisions by reason, medians of the times recorded.
#include <gtest/gtest.h>

#include "frame_stats.h"

using namespace calibd;

TEST(FrameStats, CountsFramesAndDecisions)
{
	FrameStats s;
	s.recordDetection(true, 4.0);
	s.recordDetection(false, 2.0);
	s.recordDetection(true, 6.0);
	s.recordDecision("gain");
	s.recordDecision("no_board");
	s.recordDecision("gain");
	const FrameStats::Snapshot snap = s.snapshot();
	EXPECT_EQ(snap.processed, 3u);
	EXPECT_EQ(snap.detected, 2u);
	EXPECT_EQ(snap.decisions.at("gain"), 2u);
	EXPECT_EQ(snap.decisions.at("no_board"), 1u);
	EXPECT_DOUBLE_EQ(snap.detectMedianMs, 4.0);
	EXPECT_DOUBLE_EQ(s.detectMedianMs(), 4.0);

	s.clearDecisions(); // a reset: the decisions go, the frames stay counted
	EXPECT_TRUE(s.snapshot().decisions.empty());
	EXPECT_EQ(s.snapshot().processed, 3u);
}

TEST(FrameStats, AFailedSolveCountsAsLastButNotInTheMedian)
{
	FrameStats s;
	s.recordSolve(10.0, true);
	s.recordSolve(30.0, true);
	s.recordSolve(500.0, false);
	EXPECT_DOUBLE_EQ(s.lastSolveMs(), 500.0);
	EXPECT_DOUBLE_EQ(s.snapshot().solveMedianMs, 30.0); // the upper middle of 10 and 30
}

TEST(FrameStats, Median)
{
	EXPECT_DOUBLE_EQ(FrameStats::median({}), 0.0);
	EXPECT_DOUBLE_EQ(FrameStats::median({ 3.0f }), 3.0);
	EXPECT_DOUBLE_EQ(FrameStats::median({ 5.0f, 1.0f, 3.0f }), 3.0);
	EXPECT_DOUBLE_EQ(FrameStats::median({ 4.0f, 1.0f, 3.0f, 2.0f }), 3.0); // the upper middle
}
