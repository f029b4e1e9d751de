// FrameSlot: the latest-frame slot between a driver's thread and the worker.
#include <atomic>
#include <chrono>
#include <thread>
#include <vector>

#include <gtest/gtest.h>

#include "frame_slot.h"

using namespace calibd;
using namespace std::chrono_literals;

namespace {

Frame frame(uint64_t seq)
{
	Frame f;
	f.sequence = seq;
	f.timestampNs = static_cast<int64_t>(seq) * 1000;
	f.grey = cv::Mat(4, 4, CV_8UC1, cv::Scalar(static_cast<double>(seq)));
	f.name = "f" + std::to_string(seq);
	return f;
}

struct Taken {
	FrameSlot::Take what;
	cv::Mat image;
	std::string name;
	FrameSlot::FrameContext ctx;
};

Taken take(FrameSlot &slot, std::chrono::milliseconds timeout = 1000ms)
{
	Taken t;
	t.what = slot.take(timeout, &t.image, &t.name, &t.ctx);
	return t;
}

} // namespace

TEST(FrameSlot, ALiveFrameReplacesTheWaitingOneAndTheSkipIsCounted)
{
	FrameSlot slot;
	slot.beginSource(true, false);
	slot.put(frame(1));
	slot.put(frame(2));
	const Taken t = take(slot);
	ASSERT_EQ(t.what, FrameSlot::Take::Frame);
	EXPECT_EQ(t.ctx.sequence, 2u);
	EXPECT_EQ(t.ctx.timestampNs, 2000);
	EXPECT_EQ(t.name, "f2");
	EXPECT_EQ(t.image.at<uint8_t>(0, 0), 2);
	EXPECT_TRUE(t.ctx.isVideo);
	EXPECT_FALSE(t.ctx.isLossless);
	EXPECT_EQ(slot.counts().delivered, 2u);
	EXPECT_EQ(slot.counts().skipped, 1u);
}

TEST(FrameSlot, OnlyTheFirstFrameOfASourceIsMarkedNew)
{
	FrameSlot slot;
	slot.beginSource(true, false);
	slot.put(frame(1));
	EXPECT_TRUE(take(slot).ctx.newSource);
	slot.put(frame(2));
	EXPECT_FALSE(take(slot).ctx.newSource);
	slot.beginSource(false, false);
	slot.put(frame(3));
	const Taken t = take(slot);
	EXPECT_TRUE(t.ctx.newSource);
	EXPECT_FALSE(t.ctx.isVideo);
}

TEST(FrameSlot, ALosslessSourceWaitsForTheWorkerAndLosesNothing)
{
	FrameSlot slot;
	slot.beginSource(false, true);
	slot.put(frame(1));
	std::atomic<bool> second{ false };
	std::thread producer([&] {
		slot.put(frame(2));
		second = true;
	});
	std::this_thread::sleep_for(100ms);
	EXPECT_FALSE(second.load()) << "put() returned while the slot was full";
	EXPECT_EQ(take(slot).ctx.sequence, 1u);
	producer.join();
	EXPECT_EQ(take(slot).ctx.sequence, 2u);
	EXPECT_EQ(slot.counts().skipped, 0u);
}

TEST(FrameSlot, TheEndIsReportedOnceAfterTheLastFrame)
{
	FrameSlot slot;
	slot.beginSource(false, true);
	slot.put(frame(1));
	slot.endOfStream();
	EXPECT_EQ(take(slot).what, FrameSlot::Take::Frame);
	EXPECT_EQ(take(slot).what, FrameSlot::Take::Drained);
	EXPECT_EQ(take(slot, 10ms).what, FrameSlot::Take::Idle);
	slot.beginSource(false, true); // a new source ends afresh
	slot.endOfStream();
	EXPECT_EQ(take(slot).what, FrameSlot::Take::Drained);
}

TEST(FrameSlot, StopReleasesABlockedProducerAndTheWorker)
{
	FrameSlot slot;
	slot.beginSource(false, true);
	slot.put(frame(1));
	std::thread producer([&] { slot.put(frame(2)); });
	std::this_thread::sleep_for(50ms);
	slot.stop();
	producer.join();
	EXPECT_EQ(take(slot).what, FrameSlot::Take::Stopped);
}

TEST(FrameSlot, AFrameLeftWaitingMeansTheWorkerIsStuck)
{
	FrameSlot slot;
	slot.beginSource(true, false);
	const auto now = FrameSlot::Clock::now();
	EXPECT_FALSE(slot.workerStuck(now + 20s, 10s)); // nothing waits
	slot.put(frame(1));
	EXPECT_TRUE(slot.workerStuck(FrameSlot::Clock::now() + 20s, 10s));
	EXPECT_FALSE(slot.workerStuck(FrameSlot::Clock::now(), 10s));
	take(slot);
	EXPECT_FALSE(slot.workerStuck(FrameSlot::Clock::now() + 20s, 10s));
}

namespace {

// What the ready hook was told, in order.
struct HookCalls {
	std::vector<FrameSlot::Clock::time_point> times;
	FrameSlot::ReadyHook hook()
	{
		return [this](FrameSlot::Clock::time_point since) { times.push_back(since); };
	}
};

} // namespace

// A pool's thread comes when the hook says a frame waits; a frame that replaces
// a waiting one keeps that one's time, so the camera keeps its place.
TEST(FrameSlot, TheReadyHookIsToldWhenAFrameStartsToWait)
{
	FrameSlot slot;
	HookCalls calls;
	slot.setReadyHook(calls.hook());
	slot.beginSource(true, false);
	const auto before = FrameSlot::Clock::now();
	slot.put(frame(1));
	ASSERT_EQ(calls.times.size(), 1u);
	EXPECT_GE(calls.times[0], before);
	slot.put(frame(2)); // replaces frame 1: no new call, frame 1's time stands
	EXPECT_EQ(calls.times.size(), 1u);
	EXPECT_TRUE(slot.workerStuck(calls.times[0] + 10s + 1ms, 10s));
	EXPECT_FALSE(slot.workerStuck(calls.times[0] + 10s - 1ms, 10s));
	EXPECT_EQ(take(slot, 0ms).ctx.sequence, 2u);
	EXPECT_EQ(take(slot, 0ms).what, FrameSlot::Take::Idle); // a pool's step does not wait
	slot.put(frame(3));
	ASSERT_EQ(calls.times.size(), 2u);
	EXPECT_GE(calls.times[1], calls.times[0]);
}

// The end of a source must be taken too: the hook is told when it comes and,
// when a frame was still waiting then, again once that frame is taken.
TEST(FrameSlot, TheReadyHookIsToldOfTheEndUntilItIsTaken)
{
	FrameSlot slot;
	HookCalls calls;
	slot.setReadyHook(calls.hook());
	slot.beginSource(true, false);
	slot.put(frame(1));
	slot.endOfStream();
	ASSERT_EQ(calls.times.size(), 2u);
	EXPECT_EQ(calls.times[1], calls.times[0]); // the waiting frame's time
	EXPECT_EQ(take(slot, 0ms).what, FrameSlot::Take::Frame);
	ASSERT_EQ(calls.times.size(), 3u); // the end still waits
	EXPECT_EQ(take(slot, 0ms).what, FrameSlot::Take::Drained);
	EXPECT_EQ(take(slot, 0ms).what, FrameSlot::Take::Idle);
	EXPECT_EQ(calls.times.size(), 3u);
	slot.stop();
	slot.endOfStream(); // after stop(): nobody is told
	slot.put(frame(2));
	EXPECT_EQ(calls.times.size(), 3u);
}
