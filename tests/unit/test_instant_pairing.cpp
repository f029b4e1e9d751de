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

// Live: two cameras 5 ms apart at 30 fps, the second's detections arriving a
// few frames late; every frame pairs with its partner, none twice.
TEST(StreamPairer, CamerasDeliveringOutOfStepStillPair)
{
	const int64_t ms = 1000000;
	StreamPairer p(2, 8 * ms, 200 * ms);
	std::vector<StreamPairer::Group> got;
	auto take = [&](std::vector<StreamPairer::Group> g) { got.insert(got.end(), g.begin(), g.end()); };
	for (int i = 0; i < 30; ++i) {
		take(p.offer(0, i * 33 * ms, uint64_t(i)));
		if (i >= 3) // camera 1 three frames behind
			take(p.offer(1, (i - 3) * 33 * ms + 5 * ms, uint64_t(100 + i - 3)));
	}
	for (int i = 27; i < 30; ++i)
		take(p.offer(1, i * 33 * ms + 5 * ms, uint64_t(100 + i)));
	take(p.flush());
	ASSERT_EQ(got.size(), 30u);
	for (size_t i = 0; i < got.size(); ++i) {
		ASSERT_EQ(got[i].size(), 2u);
		EXPECT_EQ(got[i][0].camera, 0);
		EXPECT_EQ(got[i][1].camera, 1);
		EXPECT_EQ(got[i][1].token, got[i][0].token + 100) << "instant " << i;
	}
	EXPECT_EQ(p.unpaired()[0], 0u);
	EXPECT_EQ(p.unpaired()[1], 0u);
}

// A camera that sees the board alone, and clocks 20 ms apart with an 8 ms
// tolerance: nothing pairs, every frame is counted unpaired once it is final.
TEST(StreamPairer, FramesWithoutAPartnerAreUnpairedOnceFinal)
{
	const int64_t ms = 1000000;
	StreamPairer p(3, 8 * ms, 100 * ms);
	size_t instants = 0;
	for (int i = 0; i < 10; ++i) {
		instants += p.offer(0, i * 50 * ms, i).size();
		instants += p.offer(2, i * 50 * ms + 20 * ms, i).size();
	}
	EXPECT_EQ(instants, 0u);
	EXPECT_GT(p.unpaired()[0], 0u); // the older ones are final already
	EXPECT_EQ(p.lastMissNs(), 20 * ms) << "camera 2 is 20 ms after camera 0";
	EXPECT_EQ(p.flush().size(), 0u);
	EXPECT_EQ(p.unpaired()[0], 10u);
	EXPECT_EQ(p.unpaired()[1], 0u);
	EXPECT_EQ(p.unpaired()[2], 10u);
	// Two of three cameras at once make an instant; out-of-range cameras are ignored.
	EXPECT_TRUE(p.offer(7, 0, 0).empty());
	p.offer(0, 1000 * ms, 1);
	p.offer(1, 1003 * ms, 2);
	const auto g = p.flush();
	ASSERT_EQ(g.size(), 1u);
	EXPECT_EQ(g[0].size(), 2u);
}
