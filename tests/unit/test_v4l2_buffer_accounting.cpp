// Whose loss a V4L2 sequence gap is (BufferAccounting): scripted queue/dequeue
// events, and a fake capture device that knows the truth of every frame it loses.
#include <gtest/gtest.h>

#include <deque>
#include <random>
#include <vector>

#include "buffer_accounting.h"

using namespace calibd;

namespace {

// A capture device as vb2 and vivid behave: it fills its empty buffers in the order
// queued and hands them back in that order; a tick with no empty buffer loses its
// frame (the capturer's loss); a late tick first steps over the frames it missed
// (the device's own loss).
struct FakeDevice {
	explicit FakeDevice(uint32_t buffers) : sequenceOf(buffers, 0)
	{
		for (uint32_t i = 0; i < buffers; ++i)
			empty.push_back(i);
	}
	void tick(uint32_t late)
	{
		sequence += late;
		lostLate += late;
		if (empty.empty()) {
			++sequence;
			++lostNoBuffer;
			return;
		}
		const uint32_t index = empty.front();
		empty.pop_front();
		sequenceOf[index] = sequence++;
		done.push_back(index);
	}
	uint32_t emptyCount() const { return uint32_t(empty.size()); }

	std::deque<uint32_t> empty, done;
	std::vector<uint32_t> sequenceOf;
	uint32_t sequence = 0;
	uint64_t lostLate = 0, lostNoBuffer = 0;
};

// The capturer: dequeues into its hands, re-queues the oldest it holds.
struct Capturer {
	Capturer(FakeDevice *d, uint32_t buffers) : dev(d), acc(buffers) {}
	bool dequeue()
	{
		if (dev->done.empty())
			return false;
		const uint32_t index = dev->done.front();
		dev->done.pop_front();
		gaps += acc.dequeued(index, dev->sequenceOf[index]);
		held.push_back(index);
		return true;
	}
	bool requeue()
	{
		if (held.empty())
			return false;
		const uint32_t index = held.front();
		held.pop_front();
		acc.beforeQueue(index, dev->emptyCount());
		dev->empty.push_back(index);
		return true;
	}
	FakeDevice *dev;
	BufferAccounting acc;
	std::deque<uint32_t> held;
	uint64_t gaps = 0;
};

} // namespace

TEST(BufferAccounting, FirstFrameStartsTheCountAndNoGapIsCharged)
{
	BufferAccounting acc(4);
	EXPECT_EQ(acc.inDriver(), 4u);
	EXPECT_EQ(acc.dequeued(0, 57), 0u) << "a stream may start at any sequence";
	EXPECT_EQ(acc.inDriver(), 3u);
	const BufferAccounting::Settled s = acc.beforeQueue(0, 3);
	EXPECT_EQ(s.deviceGaps + s.starvedGaps, 0u);
	EXPECT_EQ(acc.inDriver(), 4u);
	EXPECT_EQ(acc.dequeued(1, 58), 0u);
	EXPECT_EQ(acc.emptyMin(), 3u);
}

TEST(BufferAccounting, AGapWithEmptyBuffersAllAlongIsTheDevices)
{
	BufferAccounting acc(4);
	for (uint32_t seq = 0; seq < 8; ++seq) {
		acc.dequeued(seq % 4, seq);
		acc.beforeQueue(seq % 4, 2);
	}
	EXPECT_EQ(acc.dequeued(0, 11), 3u); // 8, 9 and 10 missing
	const BufferAccounting::Settled s = acc.beforeQueue(0, 2);
	EXPECT_EQ(s.deviceGaps, 3u);
	EXPECT_EQ(s.starvedGaps, 0u);
	EXPECT_EQ(acc.deviceGaps(), 3u);
	EXPECT_EQ(acc.starvedGaps(), 0u);
}

TEST(BufferAccounting, AGapAfterHoldingEveryBufferIsCalibds)
{
	BufferAccounting acc(2);
	acc.dequeued(0, 0);
	acc.dequeued(1, 1);
	EXPECT_EQ(acc.inDriver(), 0u);
	acc.beforeQueue(0, 0); // the driver had nothing to write into
	acc.beforeQueue(1, 1);
	acc.dequeued(0, 4);
	const BufferAccounting::Settled s = acc.beforeQueue(0, 1);
	EXPECT_EQ(s.starvedGaps, 2u);
	EXPECT_EQ(s.deviceGaps, 0u);
	EXPECT_EQ(acc.emptyMin(), 0u);
}

TEST(BufferAccounting, FinishedBuffersLeftUndequeuedCountAsNoneEmpty)
{
	// Every buffer queued, but all hold finished frames calibd has not dequeued.
	BufferAccounting acc(3);
	acc.dequeued(0, 0);
	acc.beforeQueue(0, 0); // the other two were already full
	acc.dequeued(1, 1);
	acc.beforeQueue(1, 1);
	acc.dequeued(2, 3);
	const BufferAccounting::Settled s = acc.beforeQueue(2, 1);
	EXPECT_EQ(s.starvedGaps, 1u) << "the device had no empty buffer between frames 1 and 3";
}

TEST(BufferAccounting, AStarvationBeforeTheSpanIsNotChargedToALaterGap)
{
	BufferAccounting acc(3);
	acc.dequeued(0, 0);
	acc.beforeQueue(0, 0); // once, no empty buffer
	for (uint32_t seq = 1; seq < 10; ++seq) {
		acc.dequeued(seq % 3, seq);
		acc.beforeQueue(seq % 3, 1);
	}
	acc.dequeued(10 % 3, 12);
	const BufferAccounting::Settled s = acc.beforeQueue(10 % 3, 1);
	EXPECT_EQ(s.deviceGaps, 2u);
	EXPECT_EQ(s.starvedGaps, 0u);
}

TEST(BufferAccounting, AStarvationWhileThePreviousFrameWaitedIsInTheSpan)
{
	// Frame 7 arrives in buffer 1, given back to the driver after frame 4; at a
	// re-queue after that (frame 6's) the driver had no empty buffer, so the frame
	// missing after 7 may have been lost then, while frame 7 waited.
	BufferAccounting acc(3);
	for (uint32_t seq = 0; seq < 3; ++seq) {
		acc.dequeued(seq, seq);
		acc.beforeQueue(seq, 2);
	}
	acc.dequeued(0, 3);
	acc.beforeQueue(0, 2);
	acc.dequeued(1, 4);
	acc.beforeQueue(1, 2);
	acc.dequeued(2, 5);
	acc.beforeQueue(2, 2);
	acc.dequeued(0, 6);
	acc.beforeQueue(0, 0);
	acc.dequeued(1, 7);
	acc.beforeQueue(1, 2);
	acc.dequeued(2, 9);
	const BufferAccounting::Settled s = acc.beforeQueue(2, 2);
	EXPECT_EQ(s.starvedGaps, 1u);
	EXPECT_EQ(s.deviceGaps, 0u);
}

TEST(BufferAccounting, NeverChargesTheDeviceWithTheCapturersLoss)
{
	// Random schedules on the fake device: whatever the capturer does, the gaps
	// charged to the device are at most those the device made itself, and every
	// gap is charged to one or the other.
	std::mt19937 rng(20240611);
	uint64_t starvedRuns = 0, lateRuns = 0;
	for (int run = 0; run < 400; ++run) {
		const uint32_t buffers = 2 + run % 4;
		FakeDevice dev(buffers);
		Capturer cap(&dev, buffers);
		std::uniform_real_distribution<double> u(0.0, 1.0);
		// Every other run a prompt capturer (ticks rare against its steps), as
		// calibd's capture thread; the others as slow as it comes.
		const bool prompt = run % 2 == 0;
		const double pTick = prompt ? 0.05 + 0.1 * u(rng) : 0.2 + 0.6 * u(rng);
		const double pLate = 0.1 * u(rng), pRequeue = 0.3 + 0.7 * u(rng);
		for (int step = 0; step < 600; ++step) {
			const double r = u(rng);
			if (r < pTick)
				dev.tick(u(rng) < pLate ? 1 + uint32_t(u(rng) * 3) : 0);
			else if (prompt && cap.dequeue())
				cap.requeue();
			else if (prompt)
				continue;
			else if (u(rng) < pRequeue || !cap.dequeue())
				cap.requeue();
		}
		while (cap.requeue()) {
		}
		while (cap.dequeue())
			cap.requeue();
		const BufferAccounting &a = cap.acc;
		ASSERT_EQ(a.deviceGaps() + a.starvedGaps(), cap.gaps) << "run " << run;
		ASSERT_LE(a.deviceGaps(), dev.lostLate) << "run " << run;
		if (a.emptyMin() >= 1) {
			// Never without an empty buffer: every gap is the device's, and was.
			ASSERT_EQ(dev.lostNoBuffer, 0u) << "run " << run;
			ASSERT_EQ(a.deviceGaps(), cap.gaps) << "run " << run;
		}
		starvedRuns += dev.lostNoBuffer > 0;
		lateRuns += dev.lostLate > 0 && dev.lostNoBuffer == 0;
	}
	// Both kinds of loss were exercised.
	EXPECT_GT(starvedRuns, 50u);
	EXPECT_GT(lateRuns, 20u);
}
