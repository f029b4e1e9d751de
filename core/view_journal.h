#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "view.h"

namespace calibd {

// Append-only journal of one camera's accepted views, in the state directory.
// Each record carries a length and a CRC32; records are flushed (fdatasync) on
// append. Replaying applies "add view", "discard view id" and "reset" records in
// order. A torn or corrupt last record (a crash mid-append) is detected, dropped
// and truncated away; corruption before the last record is reported and the
// records up to it are kept.
class ViewJournal {
public:
	ViewJournal(const ViewJournal &) = delete;
	ViewJournal &operator=(const ViewJournal &) = delete;
	~ViewJournal();

	struct LoadReport {
		size_t records = 0;     // good records read
		bool tornTail = false;  // a partial/corrupt last record was dropped
		std::string warning;    // what was dropped and where, if anything
	};

	// Opens (creating if needed) the journal at `path`, replays it into *views.
	static std::unique_ptr<ViewJournal> open(const std::string &path, std::vector<View> *views,
						 LoadReport *report, std::string *error);
	// Parses a journal image without touching files (used by open() and the fuzzer).
	static std::vector<View> replay(std::string_view data, LoadReport *report);

	int appendView(const View &view, std::string *error);
	int appendDiscard(uint64_t viewId, std::string *error);
	int appendReset(std::string *error);

	const std::string &path() const { return path_; }

private:
	ViewJournal(std::string path, int fd);
	int appendRecord(const std::string &payload, std::string *error);

	std::string path_;
	int fd_ = -1;
};

} // namespace calibd
