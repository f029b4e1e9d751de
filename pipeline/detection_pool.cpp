// DetectionPool (detection_pool.h): the detection threads the cameras share.
#include "detection_pool.h"

#include <pthread.h>

#include <algorithm>

#include "thread_priority.h"

namespace calibd {

struct DetectionPool::Entry {
	Step step;
	bool waiting = false;      // a frame waits (since `since`)
	Clock::time_point since{};
	bool running = false;      // a thread runs its step now
	std::thread::id runner{};  // that thread
	bool dedicated = false;    // taken only by `own`
	bool left = false;
	std::thread own;           // its thread, once it was dedicated
};

namespace {

// Named so that its CPU is told apart in /proc; below the capture threads'
// priority (thread_priority.h): a frame's detection waits, the driver must not.
void nameThread(const std::string &name)
{
	pthread_setname_np(pthread_self(), name.substr(0, 15).c_str());
	lowerThisThreadPriority();
}

} // namespace

int DetectionPool::defaultThreads()
{
	const unsigned n = std::thread::hardware_concurrency();
	return n ? int(n) : 1;
}

DetectionPool::DetectionPool(int threads, std::string threadName)
	: threadName_(std::move(threadName)), threads_(std::max(threads, 1))
{
	for (int i = 0; i < threads_; ++i)
		shared_.emplace_back([this] { runShared(); });
}

DetectionPool::~DetectionPool()
{
	std::vector<std::thread> threads;
	{
		std::lock_guard lock(mutex_);
		stopping_ = true;
		for (const auto &e : entries_)
			if (e->own.joinable())
				threads.push_back(std::move(e->own));
		for (std::thread &t : retired_)
			threads.push_back(std::move(t));
		work_.notify_all();
	}
	for (std::thread &t : shared_)
		t.join();
	for (std::thread &t : threads)
		t.join();
}

std::shared_ptr<DetectionPool::Member> DetectionPool::join(Step step)
{
	auto e = std::make_shared<Entry>();
	e->step = std::move(step);
	std::lock_guard lock(mutex_);
	entries_.push_back(e);
	return std::make_shared<Member>(this, std::move(e));
}

DetectionPoolStats DetectionPool::stats() const
{
	std::lock_guard lock(mutex_);
	DetectionPoolStats s;
	s.threads = threads_;
	s.cameras = entries_.size();
	s.dedicated = size_t(std::count_if(entries_.begin(), entries_.end(), [](const auto &e) { return e->dedicated; }));
	s.busy = busy_;
	s.steps = steps_;
	s.waitTotalMs = waitTotalMs_;
	return s;
}

// The shared camera whose frame has waited longest, not running and not dedicated.
std::shared_ptr<DetectionPool::Entry> DetectionPool::pickLocked() const
{
	std::shared_ptr<Entry> best;
	for (const auto &e : entries_) {
		if (!e->waiting || e->running || e->dedicated || e->left)
			continue;
		if (!best || e->since < best->since)
			best = e;
	}
	return best;
}

void DetectionPool::runShared()
{
	nameThread(threadName_);
	std::unique_lock lock(mutex_);
	for (;;) {
		std::shared_ptr<Entry> e;
		work_.wait(lock, [&] { return stopping_ || (e = pickLocked()) != nullptr; });
		if (stopping_)
			return;
		runStep(lock, e);
	}
}

void DetectionPool::runDedicated(std::shared_ptr<Entry> e)
{
	nameThread(threadName_);
	std::unique_lock lock(mutex_);
	for (;;) {
		work_.wait(lock, [&] { return stopping_ || e->left || (e->dedicated && e->waiting && !e->running); });
		if (stopping_ || e->left)
			return;
		runStep(lock, e);
	}
}

// Runs one step of `e` with the lock released (the caller's reference keeps `e`
// alive even when the step itself leaves the pool).
void DetectionPool::runStep(std::unique_lock<std::mutex> &lock, const std::shared_ptr<Entry> &e)
{
	const auto now = Clock::now();
	waitTotalMs_ += std::chrono::duration<double, std::milli>(now - e->since).count();
	steps_++;
	e->waiting = false;
	e->running = true;
	e->runner = std::this_thread::get_id();
	busy_++;
	lock.unlock();
	e->step();
	lock.lock();
	e->running = false;
	e->runner = {};
	busy_--;
	stepped_.notify_all();
	if (e->waiting)
		work_.notify_all(); // it may go to another thread than this one
}

void DetectionPool::ready(Entry *e, Clock::time_point since)
{
	{
		std::lock_guard lock(mutex_);
		if (e->left)
			return;
		if (!e->waiting || since < e->since)
			e->since = since;
		e->waiting = true;
	}
	work_.notify_all();
}

void DetectionPool::setDedicated(const std::shared_ptr<Entry> &e, bool dedicated)
{
	std::lock_guard lock(mutex_);
	if (e->left || e->dedicated == dedicated)
		return;
	e->dedicated = dedicated;
	if (dedicated && !e->own.joinable() && !stopping_)
		e->own = std::thread([this, e] { runDedicated(e); });
	work_.notify_all();
}

void DetectionPool::leave(Entry *e)
{
	std::unique_lock lock(mutex_);
	e->left = true;
	work_.notify_all();
	const auto self = std::this_thread::get_id();
	if (e->runner != self)
		stepped_.wait(lock, [&] { return !e->running; });
	std::thread own = std::move(e->own);
	entries_.erase(std::remove_if(entries_.begin(), entries_.end(), [&](const auto &x) { return x.get() == e; }),
		       entries_.end());
	if (!own.joinable())
		return;
	if (own.get_id() == self) {
		retired_.push_back(std::move(own)); // its own thread: joined by the destructor
		return;
	}
	lock.unlock();
	own.join();
}

} // namespace calibd
