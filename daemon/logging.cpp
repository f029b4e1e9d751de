#include "logging.h"

#include <cstdlib>

#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/sinks/systemd_sink.h>
#include <spdlog/spdlog.h>

namespace calibd {

bool runningUnderSystemd()
{
	return std::getenv("JOURNAL_STREAM") || std::getenv("INVOCATION_ID");
}

bool setLogLevel(const std::string &level)
{
	const auto l = spdlog::level::from_str(level);
	// from_str maps anything unknown to "off": only accept "off" when asked for.
	if (l == spdlog::level::off && level != "off")
		return false;
	spdlog::set_level(l);
	return true;
}

bool setupLogging(const std::string &level)
{
	std::shared_ptr<spdlog::logger> logger;
	if (runningUnderSystemd()) {
		// The journal adds time and unit; keep the message alone.
		auto sink = std::make_shared<spdlog::sinks::systemd_sink_mt>("calibd");
		sink->set_pattern("%v");
		logger = std::make_shared<spdlog::logger>("calibd", sink);
	} else {
		auto sink = std::make_shared<spdlog::sinks::stderr_color_sink_mt>();
		sink->set_pattern("%Y-%m-%d %H:%M:%S.%e %^%l%$ %v");
		logger = std::make_shared<spdlog::logger>("calibd", sink);
	}
	logger->flush_on(spdlog::level::info);
	spdlog::set_default_logger(logger);
	return setLogLevel(level);
}

} // namespace calibd
