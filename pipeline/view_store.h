#pragma once

#include <atomic>
#include <cstdint>
#include <functional>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include <opencv2/core/types.hpp>

#include "view.h"

namespace calibd {

class JournalWriter;

// The views one camera has kept, handed out as an immutable snapshot that each
// change replaces (copy-on-write), with the view ids and the journal that makes
// them survive a restart. Changes queue their journal record under the store's
// lock, so records are written in the order of the changes, but the writing is
// the JournalWriter's: no caller waits on the disk. One lock; size() is lock-free.
class ViewStore {
public:
	using Views = std::shared_ptr<const std::vector<View>>;

	// A queued journal record; wait() returns once it is on disk, true, or once
	// its append has failed, false (at once and true when there is no journal:
	// status says so, and views are kept in memory only).
	struct Ticket {
		std::shared_ptr<JournalWriter> writer;
		uint64_t record = 0;
		bool wait() const;
	};

	ViewStore();
	ViewStore(const ViewStore &) = delete;
	ViewStore &operator=(const ViewStore &) = delete;

	Views snapshot() const;
	size_t size() const { return size_.load(); }

	// Replaces everything with views restored from the journal in `dir` (the
	// writer may be null: the journal could not be opened). Ids of discarded
	// views (up to `lastViewId`) are never handed out again. `openError` says why
	// there is no writer.
	void restore(std::string dir, std::shared_ptr<JournalWriter> writer, std::vector<View> views,
		     uint64_t lastViewId, std::string openError);
	// The camera's state directory ("" before restore(), or without persistence).
	std::string directory() const;

	// Adds a view, giving it the next id (written into *view). Returns the
	// journal record to wait for.
	Ticket add(View *view);
	// The averaged corners of a held view replace its own (same id). False when
	// the view is gone (discarded or reset meanwhile).
	bool replaceCorners(uint64_t id, std::vector<cv::Point2f> corners, int frames, Ticket *ticket);
	// False when there is no such view. *ticket is the discard's journal record.
	bool discard(uint64_t id, Ticket *ticket);
	// Returns the reset's journal record.
	Ticket reset();
	// Runs tell() under the store's lock when view `id` is still kept, and says
	// whether it did. The lock is held on purpose: a discard or a reset takes it
	// too, so what tell() sends (the view's event) is ordered before any later
	// discard or reset, and a view reset meanwhile is never announced. So tell()
	// must not block nor call into the store: the pipeline's only hands the event
	// to its EventSink, and the daemon's sink only queues it for its loop (a
	// bounded queue that drops what does not fit, and a non-blocking eventfd).
	bool whileKept(uint64_t id, const std::function<void()> &tell) const;

	// The journal's last append error, "" when it is fine or there is none.
	std::string journalError() const;

private:
	Ticket ticket(uint64_t record) const; // under mutex_
	void publish(std::shared_ptr<const std::vector<View>> next); // under mutex_

	mutable std::mutex mutex_;
	Views views_;
	std::string dir_;
	std::string openError_;
	uint64_t nextId_ = 1;
	std::shared_ptr<JournalWriter> writer_;
	std::atomic<size_t> size_{ 0 };
};

} // namespace calibd
