#pragma once

#include <cstdint>
#include <string>

namespace calibd {

// The service manager's side channel: sd_notify (READY, STATUS, WATCHDOG,
// STOPPING, RELOADING) and socket activation (sd_listen_fds). Without systemd
// (no NOTIFY_SOCKET) every call is a cheap no-op.
class Notifier {
public:
	Notifier();
	Notifier(const Notifier &) = delete;
	Notifier &operator=(const Notifier &) = delete;

	// Watchdog interval requested by the manager (WATCHDOG_USEC), 0 when none.
	uint64_t watchdogUsec() const { return watchdogUsec_; }

	void ready(const std::string &status);
	void status(const std::string &status);
	void watchdog();
	void stopping();
	void reloading();
	void reloaded(const std::string &status);

	// The listening socket passed by socket activation, if any: returns the fd
	// (>= 0), -ENOENT when nothing was passed, or another -errno (message in *error)
	// when what was passed is not one listening Unix stream socket.
	static int listenFd(std::string *error);

private:
	void send(const std::string &state);

	uint64_t watchdogUsec_ = 0;
	std::string lastStatus_;
};

} // namespace calibd
