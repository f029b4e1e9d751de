#include "client.h"

#include <cerrno>
#include <cstring>
#include <poll.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <unistd.h>

namespace calibd {

Client::~Client()
{
	if (fd_ >= 0)
		::close(fd_);
}

int Client::connect(const std::string &path, std::string *error)
{
	sockaddr_un addr{};
	addr.sun_family = AF_UNIX;
	if (path.size() >= sizeof(addr.sun_path)) {
		*error = "socket path too long: " + path;
		return -ENAMETOOLONG;
	}
	std::memcpy(addr.sun_path, path.c_str(), path.size() + 1);
	fd_ = ::socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0);
	if (fd_ < 0) {
		*error = std::string("socket: ") + std::strerror(errno);
		return -errno;
	}
	if (::connect(fd_, reinterpret_cast<sockaddr *>(&addr), sizeof(addr)) < 0) {
		const int err = errno;
		*error = "cannot connect to " + path + ": " + std::strerror(err);
		if (err == ENOENT || err == ECONNREFUSED)
			*error += " (is calibd running?)";
		else if (err == EACCES)
			*error += " (are you in the socket's group?)";
		return -err;
	}
	return 0;
}

int Client::send(const nlohmann::json &request, std::string *error)
{
	const std::string line = protocol::encodeLine(request);
	size_t off = 0;
	while (off < line.size()) {
		const ssize_t n = ::send(fd_, line.data() + off, line.size() - off, MSG_NOSIGNAL);
		if (n < 0 && errno == EINTR)
			continue;
		if (n < 0) {
			*error = std::string("cannot send the request: ") + std::strerror(errno);
			return -errno;
		}
		off += size_t(n);
	}
	return 0;
}

std::optional<nlohmann::json> Client::receive(std::chrono::milliseconds timeout, std::string *error)
{
	// Replies may be large (a snapshot), so the client accepts long lines.
	const auto deadline = std::chrono::steady_clock::now() + timeout;
	timedOut_ = false;
	for (;;) {
		std::string line;
		const auto r = reader_.next(&line);
		if (r == protocol::LineReader::Result::Line) {
			if (line.empty())
				continue;
			nlohmann::json j = nlohmann::json::parse(line, nullptr, false);
			if (j.is_discarded()) {
				*error = "the daemon sent a line that is not JSON";
				return std::nullopt;
			}
			if (!protocol::validMessage(j, error))
				return std::nullopt;
			return j;
		}
		if (r == protocol::LineReader::Result::TooLong) {
			*error = "the daemon sent an over-long line";
			return std::nullopt;
		}
		int wait = -1;
		if (timeout.count() >= 0) {
			const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(
				deadline - std::chrono::steady_clock::now());
			if (left.count() <= 0) {
				timedOut_ = true;
				*error = "no reply from the daemon within " + std::to_string(timeout.count() / 1000) + " s";
				return std::nullopt;
			}
			wait = int(left.count());
		}
		pollfd p{ fd_, POLLIN, 0 };
		const int pr = ::poll(&p, 1, wait);
		if (pr < 0 && errno == EINTR)
			continue;
		if (pr < 0) {
			*error = std::string("poll: ") + std::strerror(errno);
			return std::nullopt;
		}
		if (pr == 0)
			continue; // the deadline check above reports it
		char buf[65536];
		const ssize_t n = ::recv(fd_, buf, sizeof(buf), 0);
		if (n < 0 && errno == EINTR)
			continue;
		if (n < 0) {
			*error = std::string("cannot read from the daemon: ") + std::strerror(errno);
			return std::nullopt;
		}
		if (n == 0) {
			*error = "the daemon closed the connection";
			return std::nullopt;
		}
		reader_.append(std::string_view(buf, size_t(n)));
	}
}

} // namespace calibd
