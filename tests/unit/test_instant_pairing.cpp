// Instants from several cameras' frames: by capture time within a tolerance, by
// file name for recorded stills; the frames that found no partner are counted.
#include <gtest/gtest.h>

#include "instant_pairing.h"

using namespace calibd;

namespace {

constexpr int64_t kMs = 1000000;

// A camera at 30 fps starting at `offsetMs`, `count` frames.
std::vector<FrameStamp> stream(double offsetMs, int count, double periodMs = 33.333)
{
	std::vector<FrameStamp> s;
	for (int i = 0; i < count; ++i)
		s.push_back({ int64_t((offsetMs + i * periodMs) * kMs), uint64_t(i) });
	return s;
}

} // namespace

TEST(InstantPairing, FramesWithinTheTolerancePair)
{
	// Two free-running cameras 5 ms apart, a third 14 ms apart.
	const Pairing p = pairByTime({ stream(0, 10), stream(5, 10), stream(14, 10) }, 8 * kMs);
	ASSERT_EQ(p.instants.size(), 10u);
	for (size_t i = 0; i < p.instants.size(); ++i) {
		EXPECT_EQ(p.instants[i].frames[0], i);
		EXPECT_EQ(p.instants[i].frames[1], i) << "5 ms is within 8";
		EXPECT_FALSE(p.instants[i].frames[2].has_value()) << "14 ms is not";
	}
	EXPECT_EQ(p.unpaired[1], 0u);
	EXPECT_EQ(p.unpaired[2], 10u);
}

TEST(InstantPairing, EachFrameInOneInstantTheNearestTaken)
{
	// The second camera runs at twice the rate: of each two frames near a reference
	// frame the nearer pairs, the other is counted.
	const Pairing p = pairByTime({ stream(0, 5), stream(-2, 10, 16.667) }, 10 * kMs);
	ASSERT_EQ(p.instants.size(), 5u);
	for (size_t i = 0; i < 5; ++i)
		EXPECT_EQ(p.instants[i].frames[1], 2 * i) << "the frame 2 ms early, not the one 14.7 ms late";
	EXPECT_EQ(p.unpaired[1], 5u);
}

TEST(InstantPairing, ADroppedFrameLeavesAHoleNotAShift)
{
	std::vector<FrameStamp> right = stream(3, 8);
	right.erase(right.begin() + 3); // the driver dropped frame 3
	const Pairing p = pairByTime({ stream(0, 8), right }, 8 * kMs);
	ASSERT_EQ(p.instants.size(), 8u);
	EXPECT_FALSE(p.instants[3].frames[1].has_value());
	EXPECT_EQ(p.instants[4].frames[1], 4u) << "the frames after the gap keep their partners";
	EXPECT_EQ(p.unpaired[1], 0u);
}

TEST(InstantPairing, ClocksThatNeverPair)
{
	// A camera on another clock (seconds away): nothing pairs, every frame counted.
	const Pairing p = pairByTime({ stream(0, 6), stream(5e6, 6) }, 8 * kMs);
	ASSERT_EQ(p.instants.size(), 6u);
	for (const Instant &in : p.instants)
		EXPECT_FALSE(in.frames[1].has_value());
	EXPECT_EQ(p.unpaired[1], 6u);
	EXPECT_TRUE(pairByTime({}, kMs).instants.empty());
}

TEST(InstantPairing, StillsPairByName)
{
	const Pairing p = pairByName({ { "cal1.jpg", "cal2.jpg", "cal3.jpg" },
				       { "cal3.jpg", "cal1.jpg", "cal9.jpg" },
				       { "cal2.jpg" } });
	ASSERT_EQ(p.instants.size(), 3u);
	EXPECT_EQ(p.instants[0].frames[1], 1u); // cal1.jpg is the second file of camera 1
	EXPECT_FALSE(p.instants[1].frames[1].has_value());
	EXPECT_EQ(p.instants[2].frames[1], 0u);
	EXPECT_EQ(p.instants[1].frames[2], 0u);
	EXPECT_EQ(p.unpaired[1], 1u); // cal9.jpg
	EXPECT_EQ(p.unpaired[2], 0u);
}
