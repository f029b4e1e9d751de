#pragma once

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <mutex>
#include <optional>

namespace calibd {

// When the solver thread solves, and from what: numbered requests, the
// cancellation of a stale incremental solve, and the full-solve cadence. It
// does not solve; the pipeline's solver thread asks it for the next job and
// reports how the job ended. One lock.
//
// A newer request cancels a running incremental solve, at most three times in
// a row, so that views arriving faster than the solver cannot starve it. Every
// `fullSolveEvery`-th solve starts from the closed form instead of the previous
// result, so the incremental estimate cannot drift.
class SolveScheduler {
public:
	using Clock = std::chrono::steady_clock;
	static constexpr int kMaxConsecutiveCancels = 3;

	struct Job {
		uint64_t target = 0; // the newest request this job covers
		bool full = false;   // from the closed form, not warm-started
	};
	enum class Outcome { Solved, Failed, Cancelled };

	explicit SolveScheduler(int fullSolveEvery) : fullSolveEvery_(fullSolveEvery) {}
	SolveScheduler(const SolveScheduler &) = delete;
	SolveScheduler &operator=(const SolveScheduler &) = delete;

	// Any thread. `full` asks for a solve from the closed form. Returns the
	// request's number, for wait().
	uint64_t request(bool full);
	// Until request `target` is covered by a finished solve, or stop().
	void wait(uint64_t target);
	// Until every request made so far is covered, or stop().
	void waitIdle();

	// The solver thread: blocks for the next job (its `full` is what was
	// requested); nullopt once stopped.
	std::optional<Job> next();
	// The solver thread, once it has the views and the previous calibration:
	// decides whether the job is a full solve (asked for, nothing to start from
	// `haveWarm` false, or the cadence is due) and marks it running.
	void begin(Job *job, bool haveWarm);
	void finish(const Job &job, Outcome outcome);

	// Set while the running solve is stale; the solver passes it to Ceres.
	const std::atomic<bool> *cancelFlag() const { return &cancel_; }

	void stop(); // wakes every waiter; next() returns nullopt from now on
	// True when one solve has been running for longer than `limit`.
	bool hung(Clock::time_point now, Clock::duration limit) const;

private:
	const int fullSolveEvery_;
	mutable std::mutex mutex_;
	std::condition_variable cv_;
	uint64_t requested_ = 0;
	uint64_t started_ = 0;
	uint64_t completed_ = 0;
	bool fullRequested_ = false;
	bool runningFull_ = false;
	int consecutiveCancels_ = 0;
	int solvesSinceFull_ = 0;
	bool stop_ = false;
	Clock::time_point startedAt_{};
	std::atomic<bool> cancel_{ false };
};

} // namespace calibd
