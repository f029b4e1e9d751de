#include "logging.h"

#include <cstdlib>
#include <optional>

#include <glog/logging.h>
#include <spdlog/pattern_formatter.h>
#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/sinks/systemd_sink.h>
#include <spdlog/spdlog.h>

#include "component_log.h"

namespace calibd {

namespace {

// The journal adds time, unit and priority; the line keeps the component.
constexpr const char *kJournalPattern = "[%n] %v";
constexpr const char *kStderrPattern = "%Y-%m-%d %H:%M:%S.%e %^%l%$ [%n] %v";

std::optional<spdlog::level::level_enum> parseLevel(const std::string &level)
{
	const auto l = spdlog::level::from_str(level);
	// from_str maps anything unknown to "off": only accept "off" when asked for.
	if (l == spdlog::level::off && level != "off")
		return std::nullopt;
	return l;
}

std::shared_ptr<spdlog::sinks::sink> defaultSink()
{
	if (runningUnderSystemd()) {
		auto sink = std::make_shared<spdlog::sinks::systemd_sink_mt>("calibd", true);
		// No line end: the journal keeps a message as it is sent.
		sink->set_formatter(std::make_unique<spdlog::pattern_formatter>(
			kJournalPattern, spdlog::pattern_time_type::local, std::string()));
		return sink;
	}
	auto sink = std::make_shared<spdlog::sinks::stderr_color_sink_mt>();
	sink->set_pattern(kStderrPattern);
	return sink;
}

} // namespace

bool runningUnderSystemd()
{
	return std::getenv("JOURNAL_STREAM") || std::getenv("INVOCATION_ID");
}

bool setLogLevels(const std::string &level, const ComponentLogLevels &components)
{
	const auto all = parseLevel(level);
	if (!all)
		return false;
	for (const auto &[name, l] : components)
		if (!logs::find(name) || !parseLevel(l))
			return false;
	spdlog::set_level(*all); // the default logger and every component's
	for (const auto &[name, l] : components)
		logs::find(name)->set_level(*parseLevel(l));
	return true;
}

bool setupLogging(const std::string &level, const ComponentLogLevels &components,
		  std::shared_ptr<spdlog::sinks::sink> sink)
{
	if (sink)
		sink->set_pattern(kStderrPattern);
	else
		sink = defaultSink();
	// Ceres writes through glog, to stderr: its warnings are of steps it
	// retries itself (a rational fit of a few views: "Linear solver failure
	// ... Cholesky", then more damping), and a solve that fails is returned
	// and logged where it is handled. Its errors still show.
	FLAGS_minloglevel = google::GLOG_ERROR;
	auto fallback = std::make_shared<spdlog::logger>("calibd", sink);
	fallback->flush_on(spdlog::level::info);
	spdlog::set_default_logger(fallback);
	for (std::string_view name : logs::kComponents) {
		spdlog::logger &l = *logs::find(name);
		l.sinks() = { sink };
		l.flush_on(spdlog::level::info);
	}
	return setLogLevels(level, components);
}

} // namespace calibd
