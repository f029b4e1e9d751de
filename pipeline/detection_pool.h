#pragma once

// The detection threads several cameras share. A camera is one unit of work (a
// Member): its steps (one frame each, DetectionWorker::step) run one at a time and
// in order, on whichever thread of the pool is free. A free thread takes the camera
// whose waiting frame has waited longest; a frame replaced in its camera's slot keeps
// the place of the one it replaced, so a camera behind is never overtaken for good.
// A camera whose steps take seconds (a lossless source: stills' searches, waits for
// each solve; a source's end, which waits for the last solves) is dedicated: it gets
// a thread of its own, beside the shared ones, so that it holds up no other camera.
//
// The threads start in the constructor and inherit the signal mask of the thread
// that makes the pool: make it after the daemon has blocked its signals.
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <functional>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

namespace calibd {

// What `status` shows of the pool (daemon.detection).
struct DetectionPoolStats {
	int threads = 0;           // shared threads
	size_t cameras = 0;        // members
	size_t dedicated = 0;      // members on a thread of their own
	size_t busy = 0;           // threads running a step now (shared and dedicated)
	uint64_t steps = 0;        // steps run since the pool started
	double waitTotalMs = 0.0;  // the time their frames waited for a thread, summed
};

class DetectionPool {
public:
	using Clock = std::chrono::steady_clock;
	// One step of a camera's work; returns when it is done (never waits for more work).
	using Step = std::function<void()>;

	class Member;

	// The number of threads a pool gets by default: the machine's cores (at least 1).
	static int defaultThreads();

	// Starts `threads` (>= 1) threads named `threadName`.
	explicit DetectionPool(int threads, std::string threadName = "calibd-detect");
	DetectionPool(const DetectionPool &) = delete;
	DetectionPool &operator=(const DetectionPool &) = delete;
	// Every member must have left (Member's destructor leaves).
	~DetectionPool();

	// A new camera; its steps run once ready() says a frame waits.
	std::shared_ptr<Member> join(Step step);

	DetectionPoolStats stats() const;

private:
	struct Entry;
	void runShared();
	void runDedicated(std::shared_ptr<Entry> e);
	std::shared_ptr<Entry> pickLocked() const;
	void runStep(std::unique_lock<std::mutex> &lock, const std::shared_ptr<Entry> &e);
	void ready(Entry *e, Clock::time_point since);
	void setDedicated(const std::shared_ptr<Entry> &e, bool dedicated);
	void leave(Entry *e);

	const std::string threadName_;
	const int threads_;
	mutable std::mutex mutex_;
	std::condition_variable work_;    // a step may be taken, or stopping
	std::condition_variable stepped_; // a step ended
	std::vector<std::shared_ptr<Entry>> entries_;
	std::vector<std::thread> shared_;
	std::vector<std::thread> retired_; // dedicated threads whose member left from its own step
	size_t busy_ = 0;
	uint64_t steps_ = 0;
	double waitTotalMs_ = 0.0;
	bool stopping_ = false;
};

// One camera in the pool. Thread-safe.
class DetectionPool::Member {
public:
	Member(DetectionPool *pool, std::shared_ptr<Entry> entry) : pool_(pool), entry_(std::move(entry)) {}
	Member(const Member &) = delete;
	Member &operator=(const Member &) = delete;
	~Member() { leave(); }

	// A frame waits since `since` (an earlier time already noted is kept): a step
	// will run. Any thread; takes the pool's lock only (never held over a step), so
	// it may be called under the caller's own lock.
	void ready(Clock::time_point since) { pool_->ready(entry_.get(), since); }
	// On a thread of its own (true) or on the shared ones; from the next step on.
	void setDedicated(bool dedicated) { pool_->setDedicated(entry_, dedicated); }
	// Leaves the pool: returns once its running step (if any) has ended, and no step
	// runs after. From the member's own step it returns at once (that step is its last).
	void leave() { pool_->leave(entry_.get()); }

private:
	DetectionPool *pool_;
	std::shared_ptr<Entry> entry_;
};

} // namespace calibd
