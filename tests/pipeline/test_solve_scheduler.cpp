// SolveScheduler: requests, cancellation of stale solves, the full-solve cadence.
#include <atomic>
#include <chrono>
#include <thread>

#include <gtest/gtest.h>

#include "solve_scheduler.h"

using namespace calibd;
using namespace std::chrono_literals;
using Outcome = SolveScheduler::Outcome;

TEST(SolveScheduler, OneJobCoversEveryRequestBeforeIt)
{
	SolveScheduler s(8);
	s.request(false);
	s.request(false);
	const uint64_t last = s.request(false);
	auto job = s.next();
	ASSERT_TRUE(job);
	EXPECT_EQ(job->target, last);
	s.begin(&*job, true);
	s.finish(*job, Outcome::Solved);
	s.wait(last); // returns: covered
	s.waitIdle();
}

TEST(SolveScheduler, ANewerRequestCancelsARunningIncrementalSolve)
{
	SolveScheduler s(8);
	s.request(false);
	auto job = s.next();
	s.begin(&*job, true);
	EXPECT_FALSE(job->full);
	EXPECT_FALSE(s.cancelFlag()->load());
	s.request(false);
	EXPECT_TRUE(s.cancelFlag()->load());
	s.finish(*job, Outcome::Cancelled);
	// The cancelled job covers the requests before the newer one, not the newer one.
	s.wait(job->target - 1);
	auto again = s.next();
	ASSERT_TRUE(again);
	EXPECT_FALSE(s.cancelFlag()->load()) << "a new job starts uncancelled";
}

TEST(SolveScheduler, AFullSolveIsNotCancelled)
{
	SolveScheduler s(8);
	s.request(true);
	auto job = s.next();
	s.begin(&*job, true);
	EXPECT_TRUE(job->full);
	s.request(false);
	EXPECT_FALSE(s.cancelFlag()->load());
}

TEST(SolveScheduler, AtMostThreeCancelsInARow)
{
	SolveScheduler s(100);
	s.request(false);
	for (int i = 0; i < SolveScheduler::kMaxConsecutiveCancels; i++) {
		auto job = s.next();
		s.begin(&*job, true);
		s.request(false);
		EXPECT_TRUE(s.cancelFlag()->load()) << "cancel " << i;
		s.finish(*job, Outcome::Cancelled);
	}
	auto job = s.next();
	s.begin(&*job, true);
	s.request(false);
	EXPECT_FALSE(s.cancelFlag()->load()) << "a fourth cancel in a row would starve the solver";
	s.finish(*job, Outcome::Solved);
	job = s.next();
	s.begin(&*job, true);
	s.request(false);
	EXPECT_TRUE(s.cancelFlag()->load()) << "a finished solve starts the count again";
}

TEST(SolveScheduler, WithoutAPreviousResultOrOnCadenceTheSolveIsFull)
{
	SolveScheduler s(3);
	std::vector<bool> full;
	for (int i = 0; i < 7; i++) {
		s.request(false);
		auto job = s.next();
		s.begin(&*job, i > 0); // the first one has nothing to start from
		full.push_back(job->full);
		s.finish(*job, Outcome::Solved);
	}
	EXPECT_EQ(full, (std::vector<bool>{ true, false, false, true, false, false, true }));
}

TEST(SolveScheduler, AFailedSolveDoesNotAdvanceTheCadence)
{
	SolveScheduler s(2);
	s.request(true);
	auto job = s.next();
	s.begin(&*job, true);
	s.finish(*job, Outcome::Solved); // full
	s.request(false);
	job = s.next();
	s.begin(&*job, true);
	EXPECT_FALSE(job->full);
	s.finish(*job, Outcome::Failed);
	s.request(false);
	job = s.next();
	s.begin(&*job, true);
	EXPECT_FALSE(job->full) << "only solved jobs count towards the cadence";
}

TEST(SolveScheduler, StopReleasesWaitersAndEndsTheSolver)
{
	SolveScheduler s(8);
	const uint64_t target = s.request(false);
	std::atomic<bool> released{ false };
	std::thread waiter([&] {
		s.wait(target);
		released = true;
	});
	std::this_thread::sleep_for(50ms);
	EXPECT_FALSE(released.load());
	s.stop();
	waiter.join();
	EXPECT_FALSE(s.next().has_value());
	EXPECT_TRUE(s.cancelFlag()->load());
}

TEST(SolveScheduler, ASolveRunningTooLongIsHung)
{
	SolveScheduler s(8);
	const auto now = SolveScheduler::Clock::now();
	EXPECT_FALSE(s.hung(now + 1h, 120s));
	s.request(false);
	auto job = s.next();
	s.begin(&*job, true);
	EXPECT_TRUE(s.hung(SolveScheduler::Clock::now() + 121s, 120s));
	EXPECT_FALSE(s.hung(SolveScheduler::Clock::now(), 120s));
	s.finish(*job, Outcome::Solved);
	EXPECT_FALSE(s.hung(SolveScheduler::Clock::now() + 1h, 120s));
}
