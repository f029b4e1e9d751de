#include "component_log.h"

#include <memory>

namespace calibd::logs {

namespace {

// Made on first use, with the default logger's sinks and level until
// setupLogging (daemon/logging.cpp) gives them their own. Registered with
// spdlog, so that spdlog::get() and spdlog::set_level() reach them too.
struct Loggers {
	std::array<std::shared_ptr<spdlog::logger>, kComponents.size()> all;

	Loggers()
	{
		const std::shared_ptr<spdlog::logger> fallback = spdlog::default_logger();
		for (size_t i = 0; i < kComponents.size(); ++i) {
			const std::string name(kComponents[i]);
			all[i] = spdlog::get(name);
			if (all[i])
				continue;
			const auto &sinks = fallback->sinks();
			all[i] = std::make_shared<spdlog::logger>(name, sinks.begin(), sinks.end());
			all[i]->set_level(fallback->level());
			spdlog::register_logger(all[i]);
		}
	}
};

spdlog::logger &at(size_t index)
{
	static const Loggers loggers;
	return *loggers.all[index];
}

} // namespace

spdlog::logger &v4l2() { return at(0); }
spdlog::logger &libcamera() { return at(1); }
spdlog::logger &replay() { return at(2); }
spdlog::logger &pipeline() { return at(3); }
spdlog::logger &daemon() { return at(4); }
spdlog::logger &web() { return at(5); }
spdlog::logger &socket() { return at(6); }

spdlog::logger *find(std::string_view component)
{
	for (size_t i = 0; i < kComponents.size(); ++i)
		if (kComponents[i] == component)
			return &at(i);
	return nullptr;
}

} // namespace calibd::logs
