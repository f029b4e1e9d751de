#pragma once

#include <condition_variable>
#include <cstdint>
#include <deque>
#include <memory>
#include <mutex>
#include <set>
#include <string>
#include <thread>

#include "component_log.h"
#include "view.h"

namespace calibd {

class ViewJournal;

// Writes one camera's view journal on a thread of its own, in the order the
// records were queued. Queuing takes a short lock and never waits on the disk:
// a change to the views, made under the ViewStore's lock, never waits for an
// fdatasync. What is then told waits for its record with waitWritten(), holding
// no other lock: the detection worker before it announces a view it kept or
// averaged, and the operator's reset and discard before they are answered, so
// each of these waits for an fdatasync (its own and those queued before it).
// One lock.
class JournalWriter {
public:
	// `logName` is the camera its log lines name.
	JournalWriter(std::unique_ptr<ViewJournal> journal, std::string logName);
	JournalWriter(const JournalWriter &) = delete;
	JournalWriter &operator=(const JournalWriter &) = delete;
	// Writes what is still queued, then stops the thread.
	~JournalWriter();

	// Each returns the record's ticket, for waitWritten().
	uint64_t appendView(const View &view);
	uint64_t appendDiscard(uint64_t viewId);
	uint64_t appendReset();

	// Blocks until record `ticket` has been written or has failed to be; true
	// when it is on disk. A failure is told to the first wait for its ticket
	// (each record has one waiter, or none).
	bool waitWritten(uint64_t ticket);
	// The last append's error; empty when it succeeded.
	std::string error() const;
	const std::string &path() const { return path_; }

private:
	struct Record {
		enum class Kind { View, Discard, Reset } kind = Kind::View;
		View view;          // Kind::View
		uint64_t viewId = 0; // Kind::Discard
	};
	uint64_t enqueue(Record r);
	void run();
	int write(const Record &r, std::string *error);

	std::unique_ptr<ViewJournal> journal_; // used by the writer thread only
	const std::string path_;
	const logs::CameraLog log_;
	mutable std::mutex mutex_;
	std::condition_variable cv_;
	std::deque<Record> queue_;
	uint64_t queued_ = 0;  // tickets handed out
	uint64_t written_ = 0; // tickets done, written or not
	std::set<uint64_t> failed_; // tickets done but not written, until waited for
	bool stop_ = false;
	std::string error_;
	std::thread thread_;
};

} // namespace calibd
