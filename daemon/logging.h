#pragma once

#include <string>

namespace calibd {

// True when stderr goes to the journal or we run as a systemd unit
// (JOURNAL_STREAM or INVOCATION_ID set).
bool runningUnderSystemd();

// Installs the default spdlog logger: the journal (with priorities) when run by
// systemd, coloured stderr otherwise. `level` is trace|debug|info|warn|error|critical|off.
// Returns false (and keeps the current level) when the level is unknown.
bool setupLogging(const std::string &level);
bool setLogLevel(const std::string &level);

} // namespace calibd
