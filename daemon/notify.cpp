#include "notify.h"

#include <cerrno>
#include <cstring>
#include <sys/socket.h>

#include <systemd/sd-daemon.h>

#include "component_log.h"

namespace calibd {

Notifier::Notifier()
{
	uint64_t usec = 0;
	if (sd_watchdog_enabled(0, &usec) > 0)
		watchdogUsec_ = usec;
}

void Notifier::send(const std::string &state)
{
	const int ret = sd_notify(0, state.c_str());
	if (ret < 0)
		logs::daemon().debug("sd_notify: {}", std::strerror(-ret));
}

void Notifier::ready(const std::string &status)
{
	lastStatus_ = status;
	send("READY=1\nSTATUS=" + status);
}

void Notifier::status(const std::string &status)
{
	if (status == lastStatus_)
		return;
	lastStatus_ = status;
	send("STATUS=" + status);
}

void Notifier::watchdog()
{
	send("WATCHDOG=1");
}

void Notifier::stopping()
{
	send("STOPPING=1\nSTATUS=stopping");
}

void Notifier::reloading()
{
	send("RELOADING=1\nSTATUS=reloading configuration");
}

void Notifier::reloaded(const std::string &status)
{
	lastStatus_ = status;
	send("READY=1\nSTATUS=" + status);
}

int Notifier::listenFd(std::string *error)
{
	const int n = sd_listen_fds(1);
	if (n < 0) {
		*error = std::string("sd_listen_fds: ") + std::strerror(-n);
		return n;
	}
	if (n == 0)
		return -ENOENT;
	if (n > 1) {
		*error = "socket activation passed " + std::to_string(n) + " sockets; calibd.socket declares one";
		return -EINVAL;
	}
	const int fd = SD_LISTEN_FDS_START;
	if (sd_is_socket_unix(fd, SOCK_STREAM, 1, nullptr, 0) <= 0) {
		*error = "the socket passed by socket activation is not a listening Unix stream socket";
		return -EINVAL;
	}
	return fd;
}

} // namespace calibd
