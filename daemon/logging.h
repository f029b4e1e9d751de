#pragma once

#include <map>
#include <memory>
#include <string>

namespace spdlog::sinks {
class sink;
}

namespace calibd {

// True when stderr goes to the journal or we run as a systemd unit
// (JOURNAL_STREAM or INVOCATION_ID set).
bool runningUnderSystemd();

// Per component (drivers/common/component_log.h: v4l2, libcamera, replay, pipeline,
// daemon, web, socket) its level; the others have `level`.
using ComponentLogLevels = std::map<std::string, std::string>;

// Sets up every component's logger and the default one: to the journal (with
// priorities) when run by systemd, coloured stderr otherwise, or to `sink` when
// one is given (with stderr's pattern). Each line names its component:
// "2026-12-23 10:00:00.123 warn [v4l2] ..." on stderr, "[v4l2] ..." in the
// journal. Levels are trace|debug|info|warn|error|critical|off. Returns false
// (and keeps the current levels) when a level or a component is unknown.
// Called before any other thread logs (it replaces the loggers' sinks).
bool setupLogging(const std::string &level, const ComponentLogLevels &components = {},
		  std::shared_ptr<spdlog::sinks::sink> sink = nullptr);
// The levels alone (a reload), as setupLogging sets them.
bool setLogLevels(const std::string &level, const ComponentLogLevels &components = {});

} // namespace calibd
