#include "solve_scheduler.h"

#include <algorithm>
#include <utility>

namespace calibd {

uint64_t SolveScheduler::request(bool full)
{
	std::lock_guard lock(mutex_);
	requested_++;
	if (full)
		fullRequested_ = true;
	// A newer request makes a running incremental solve stale.
	if (started_ > completed_ && !runningFull_ && consecutiveCancels_ < kMaxConsecutiveCancels)
		cancel_ = true;
	cv_.notify_all();
	return requested_;
}

void SolveScheduler::wait(uint64_t target)
{
	std::unique_lock lock(mutex_);
	cv_.wait(lock, [&] { return completed_ >= target || stop_; });
}

void SolveScheduler::waitIdle()
{
	std::unique_lock lock(mutex_);
	cv_.wait(lock, [&] { return completed_ >= requested_ || stop_; });
}

std::optional<SolveScheduler::Job> SolveScheduler::next()
{
	std::unique_lock lock(mutex_);
	cv_.wait(lock, [this] { return requested_ > started_ || stop_; });
	if (stop_)
		return std::nullopt;
	Job job;
	job.target = requested_;
	job.full = std::exchange(fullRequested_, false);
	started_ = job.target;
	cancel_ = false;
	return job;
}

void SolveScheduler::begin(Job *job, bool haveWarm)
{
	std::lock_guard lock(mutex_);
	job->full = job->full || !haveWarm || solvesSinceFull_ + 1 >= fullSolveEvery_;
	runningFull_ = job->full;
	startedAt_ = Clock::now();
}

void SolveScheduler::finish(const Job &job, Outcome outcome)
{
	std::lock_guard lock(mutex_);
	runningFull_ = false;
	if (outcome == Outcome::Cancelled) {
		consecutiveCancels_++;
		// A newer request is pending; it also covers this one.
		completed_ = std::max(completed_, job.target - 1);
	} else {
		consecutiveCancels_ = 0;
		completed_ = std::max(completed_, job.target);
	}
	if (outcome == Outcome::Solved)
		solvesSinceFull_ = job.full ? 0 : solvesSinceFull_ + 1;
	cv_.notify_all();
}

void SolveScheduler::stop()
{
	std::lock_guard lock(mutex_);
	stop_ = true;
	cancel_ = true;
	cv_.notify_all();
}

bool SolveScheduler::hung(Clock::time_point now, Clock::duration limit) const
{
	std::lock_guard lock(mutex_);
	return started_ > completed_ && now - startedAt_ > limit;
}

} // namespace calibd
