// DetectionPool: the detection threads cameras share. Which camera a free thread
// takes (the one whose frame has waited longest), one step of a camera at a time,
// leaving while a step runs or from the camera's own step, and a dedicated camera
// (a lossless source's long steps) holding up no shared thread.
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include <gtest/gtest.h>

#include "detection_pool.h"
#include "wait_for.h"

using namespace calibd;
using namespace std::chrono_literals;
using calibd::test::waitFor;

namespace {

using Clock = DetectionPool::Clock;

// A gate a step waits at until the test opens it.
class Gate {
public:
	void open()
	{
		std::lock_guard lock(m_);
		open_ = true;
		cv_.notify_all();
	}
	bool wait(std::chrono::milliseconds limit = 10s)
	{
		std::unique_lock lock(m_);
		return cv_.wait_for(lock, limit, [this] { return open_; });
	}

private:
	std::mutex m_;
	std::condition_variable cv_;
	bool open_ = false;
};

// The order steps ran in, by camera name.
class Order {
public:
	void add(const std::string &name)
	{
		std::lock_guard lock(m_);
		names_.push_back(name);
	}
	std::vector<std::string> names() const
	{
		std::lock_guard lock(m_);
		return names_;
	}
	size_t size() const { return names().size(); }

private:
	mutable std::mutex m_;
	std::vector<std::string> names_;
};

} // namespace

TEST(DetectionPool, AFreeThreadTakesTheCameraWhoseFrameWaitedLongest)
{
	DetectionPool pool(1);
	Gate gate;
	std::atomic<bool> blocking{ false };
	Order order;
	auto busy = pool.join([&] {
		blocking = true;
		gate.wait();
	});
	auto b = pool.join([&] { order.add("b"); });
	auto c = pool.join([&] { order.add("c"); });
	auto d = pool.join([&] { order.add("d"); });
	busy->ready(Clock::now());
	ASSERT_TRUE(waitFor([&] { return blocking.load(); }, 5s));
	// While the one thread is busy: b's frame is the newest, c's the oldest. The
	// order of joining (b, c, d) and of ready() (b, d, c) are both another order.
	const auto t0 = Clock::now();
	b->ready(t0 + 30ms);
	d->ready(t0 + 20ms);
	c->ready(t0 + 10ms);
	// A frame that replaces a waiting one keeps that one's place.
	c->ready(t0 + 40ms);
	gate.open();
	ASSERT_TRUE(waitFor([&] { return order.size() == 3; }, 5s));
	EXPECT_EQ(order.names(), (std::vector<std::string>{ "c", "d", "b" }));
}

// Two cameras that always have a frame waiting, on one thread: each step's new
// frame is newer than the other camera's, so they alternate strictly. A pool
// that took the newest frame (or the same camera again) would not.
TEST(DetectionPool, TwoBusyCamerasOnOneThreadAlternate)
{
	DetectionPool pool(1);
	Order order;
	Gate bWaits;
	std::atomic<int> clock{ 0 }; // the frames' times, one tick apart
	const auto t0 = Clock::now();
	constexpr size_t kRuns = 42;
	std::shared_ptr<DetectionPool::Member> a, b;
	auto stepOf = [&](const std::string name, std::shared_ptr<DetectionPool::Member> *self) {
		return [&, name, self] {
			order.add(name);
			if (order.size() == 1)
				bWaits.wait(); // a's first step: until b's frame waits too
			if (order.size() < kRuns)
				(*self)->ready(t0 + std::chrono::microseconds(++clock));
		};
	};
	a = pool.join(stepOf("a", &a));
	b = pool.join(stepOf("b", &b));
	a->ready(t0);
	ASSERT_TRUE(waitFor([&] { return order.size() == 1; }, 5s));
	b->ready(t0 + std::chrono::microseconds(++clock));
	bWaits.open();
	ASSERT_TRUE(waitFor([&] { return order.size() >= kRuns && pool.stats().busy == 0; }, 10s));
	const std::vector<std::string> names = order.names();
	ASSERT_GE(names.size(), kRuns);
	for (size_t i = 0; i < kRuns; ++i)
		EXPECT_EQ(names[i], i % 2 ? "b" : "a") << "step " << i;
	a->leave();
	b->leave();
}

TEST(DetectionPool, ACamerasStepsNeverRunAtOnceButTwoCamerasDo)
{
	DetectionPool pool(4);
	std::atomic<int> inside{ 0 }, most{ 0 }, steps{ 0 };
	auto one = pool.join([&] {
		const int n = ++inside;
		for (int seen = most.load(); n > seen && !most.compare_exchange_weak(seen, n);) {
		}
		std::this_thread::yield();
		--inside;
		++steps;
	});
	// Frames from several threads at once, while steps run.
	std::vector<std::thread> producers;
	for (int t = 0; t < 4; ++t)
		producers.emplace_back([&] {
			for (int i = 0; i < 500; ++i)
				one->ready(Clock::now());
		});
	for (std::thread &t : producers)
		t.join();
	one->leave(); // after the running step
	EXPECT_EQ(most.load(), 1);
	EXPECT_GE(steps.load(), 1);

	// Two cameras on two free threads run at the same time: each step waits
	// until the other has started.
	Gate aStarted, bStarted;
	std::atomic<bool> together{ true };
	std::atomic<int> ended{ 0 };
	auto a = pool.join([&] {
		aStarted.open();
		together = together && bStarted.wait(5s);
		ended++;
	});
	auto b = pool.join([&] {
		bStarted.open();
		together = together && aStarted.wait(5s);
		ended++;
	});
	a->ready(Clock::now());
	b->ready(Clock::now());
	ASSERT_TRUE(waitFor([&] { return ended.load() == 2; }, 10s));
	EXPECT_TRUE(together.load());
}

TEST(DetectionPool, LeaveReturnsAfterTheRunningStepAndNoStepRunsAfter)
{
	DetectionPool pool(2);
	Gate gate;
	std::atomic<bool> inStep{ false }, stepEnded{ false }, left{ false };
	std::atomic<int> steps{ 0 };
	auto m = pool.join([&] {
		steps++;
		inStep = true;
		gate.wait();
		stepEnded = true;
	});
	m->ready(Clock::now());
	ASSERT_TRUE(waitFor([&] { return inStep.load(); }, 5s));
	std::thread leaver([&] {
		m->leave();
		left = true;
	});
	// leave() is waiting for the step: it has not returned before the step ends.
	EXPECT_FALSE(waitFor([&] { return left.load(); }, 50ms));
	EXPECT_FALSE(stepEnded.load());
	m->ready(Clock::now()); // a frame that arrives meanwhile is not looked at
	gate.open();
	leaver.join();
	EXPECT_TRUE(stepEnded.load());
	EXPECT_EQ(pool.stats().cameras, 0u);
	m->ready(Clock::now());
	// The pool's threads are idle and stay so: the member is gone.
	EXPECT_TRUE(waitFor([&] { return pool.stats().busy == 0; }, 5s));
	EXPECT_EQ(steps.load(), 1);
}

TEST(DetectionPool, ACameraMayLeaveFromItsOwnStep)
{
	for (const bool dedicated : { false, true }) {
		DetectionPool pool(1);
		std::shared_ptr<DetectionPool::Member> m;
		std::atomic<int> steps{ 0 };
		std::atomic<bool> returned{ false };
		m = pool.join([&] {
			steps++;
			m->leave(); // returns at once: this step is the last
			returned = true;
		});
		m->setDedicated(dedicated);
		m->ready(Clock::now());
		ASSERT_TRUE(waitFor([&] { return returned.load(); }, 5s)) << "dedicated " << dedicated;
		m->ready(Clock::now());
		ASSERT_TRUE(waitFor([&] { return pool.stats().busy == 0; }, 5s));
		EXPECT_EQ(pool.stats().cameras, 0u);
		EXPECT_EQ(steps.load(), 1);
		m.reset(); // the pool then joins a dedicated thread that ended
	}
}

// A camera whose step takes long (a still's search) on a thread of its own: the
// one shared thread goes on with the other camera's frames meanwhile.
TEST(DetectionPool, ADedicatedCameraHoldsUpNoSharedThread)
{
	DetectionPool pool(1);
	Gate gate;
	std::atomic<bool> longStepRunning{ false };
	std::atomic<int> videoSteps{ 0 };
	auto stills = pool.join([&] {
		longStepRunning = true;
		gate.wait();
	});
	auto video = pool.join([&] { videoSteps++; });
	stills->setDedicated(true);
	stills->ready(Clock::now());
	ASSERT_TRUE(waitFor([&] { return longStepRunning.load(); }, 5s));
	const DetectionPoolStats s = pool.stats();
	EXPECT_EQ(s.threads, 1);
	EXPECT_EQ(s.cameras, 2u);
	EXPECT_EQ(s.dedicated, 1u);
	EXPECT_EQ(s.busy, 1u);
	for (int i = 1; i <= 5; ++i) {
		video->ready(Clock::now());
		ASSERT_TRUE(waitFor([&] { return videoSteps.load() == i; }, 5s)) << "frame " << i;
	}
	gate.open();
	// Shared again: the long step is the shared thread's once more.
	stills->setDedicated(false);
	EXPECT_EQ(pool.stats().dedicated, 0u);
	stills->leave();
	video->leave();
	EXPECT_EQ(pool.stats().cameras, 0u);
}

TEST(DetectionPool, TheStatsCountStepsAndTheirFramesWait)
{
	DetectionPool pool(2);
	std::atomic<int> steps{ 0 };
	auto m = pool.join([&] { steps++; });
	// A frame that has waited 200 ms when it is taken.
	m->ready(Clock::now() - 200ms);
	ASSERT_TRUE(waitFor([&] { return steps.load() == 1 && pool.stats().busy == 0; }, 5s));
	const DetectionPoolStats s = pool.stats();
	EXPECT_EQ(s.steps, 1u);
	EXPECT_GE(s.waitTotalMs, 200.0);
	EXPECT_EQ(s.threads, 2);
	EXPECT_EQ(s.cameras, 1u);
	EXPECT_GE(DetectionPool::defaultThreads(), 1);
}
