#pragma once

// One named spdlog logger per component, as libcamera has log categories: the
// output pattern (daemon/logging.cpp) shows the logger's name, so a message
// never spells its component out, and each component has a level of its own
// (`log:` in the config). The drivers are the lowest layer that logs; core/
// never does and does not include this header.

#include <array>
#include <string>
#include <string_view>
#include <utility>

#include <spdlog/spdlog.h>

namespace calibd::logs {

// Every component's name, as the config and the output spell it.
inline constexpr std::array<std::string_view, 7> kComponents = { "v4l2",     "libcamera", "replay", "pipeline",
								  "daemon",   "web",       "socket" };

spdlog::logger &v4l2();
spdlog::logger &libcamera();
spdlog::logger &replay();
spdlog::logger &pipeline();
spdlog::logger &daemon();
spdlog::logger &web();   // the web page's server and live pictures
spdlog::logger &socket(); // the control socket's server

// The logger of a component named in kComponents; nullptr for any other name.
spdlog::logger *find(std::string_view component);

// A component's logger and one camera's name: each message reads
// "camera: message", the camera put in here rather than in every call.
class CameraLog {
public:
	CameraLog(spdlog::logger &logger, std::string camera) : logger_(&logger), camera_(std::move(camera)) {}

	template <typename... Args>
	void log(spdlog::level::level_enum level, spdlog::format_string_t<Args...> format, Args &&...args) const
	{
		if (logger_->should_log(level))
			logger_->log(level, "{}: {}", camera_, fmt::format(format, std::forward<Args>(args)...));
	}
	template <typename... Args>
	void debug(spdlog::format_string_t<Args...> format, Args &&...args) const
	{
		log(spdlog::level::debug, format, std::forward<Args>(args)...);
	}
	template <typename... Args>
	void info(spdlog::format_string_t<Args...> format, Args &&...args) const
	{
		log(spdlog::level::info, format, std::forward<Args>(args)...);
	}
	template <typename... Args>
	void warn(spdlog::format_string_t<Args...> format, Args &&...args) const
	{
		log(spdlog::level::warn, format, std::forward<Args>(args)...);
	}
	template <typename... Args>
	void error(spdlog::format_string_t<Args...> format, Args &&...args) const
	{
		log(spdlog::level::err, format, std::forward<Args>(args)...);
	}

	const std::string &camera() const { return camera_; }
	spdlog::logger &logger() const { return *logger_; }

private:
	spdlog::logger *logger_;
	std::string camera_;
};

} // namespace calibd::logs
