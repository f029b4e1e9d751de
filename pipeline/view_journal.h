#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "unique_fd.h"
#include "view.h"

namespace calibd {

// Append-only journal of one camera's accepted views, in the state directory.
// Each record carries a length and a CRC32; records are flushed (fdatasync) on
// append. Replaying applies "add view", "discard view id" and "reset" records in
// order. A torn or corrupt last record (a crash mid-append) is detected, dropped
// and truncated away; corruption before the last record is reported and the
// records up to it are kept.
//
// No lock: one thread at a time uses a journal (the one that opens it, then
// the camera's JournalWriter, whose thread makes every append).
class ViewJournal {
public:
	ViewJournal(const ViewJournal &) = delete;
	ViewJournal &operator=(const ViewJournal &) = delete;
	~ViewJournal();

	struct LoadReport {
		size_t records = 0;     // good records read
		bool tornTail = false;  // a partial/corrupt last record was dropped
		std::string warning;    // what was dropped and where, if anything
		bool corrupt = false;   // a bad record before the last one stopped the replay
		size_t goodBytes = 0;   // length of the valid prefix (header + good records)
		uint64_t lastViewId = 0; // highest view id ever recorded (ids are never reused)
	};

	// Records larger than this are treated as corrupt.
	static constexpr size_t kMaxRecordBytes = 1 << 20;

	// Opens (creating if needed) the journal at `path`, replays it into *views.
	static std::unique_ptr<ViewJournal> open(const std::string &path, std::vector<View> *views,
						 LoadReport *report, std::string *error);
	// Parses a journal image without touching files (used by open() and the fuzzer).
	static std::vector<View> replay(std::string_view data, LoadReport *report);

	int appendView(const View &view, std::string *error);
	int appendDiscard(uint64_t viewId, std::string *error);
	int appendReset(std::string *error);

	const std::string &path() const { return path_; }

	// How an append is made durable: fdatasync(fd) unless a test slows it down or
	// makes it fail (the function returns 0, or -1 with errno set). Set it before
	// the first append.
	using SyncFunction = std::function<int(int fd)>;
	void setSyncFunction(SyncFunction sync) { sync_ = std::move(sync); }

private:
	struct Key {
		explicit Key() = default;
	};

public:
	// Use open(); public only so that open() can use std::make_unique.
	ViewJournal(Key, std::string path, int fd);

private:
	int appendRecord(const std::string &payload, std::string *error);

	std::string path_;
	UniqueFd fd_;
	SyncFunction sync_;
};

} // namespace calibd
