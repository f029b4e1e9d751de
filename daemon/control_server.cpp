#include "control_server.h"

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <fcntl.h>
#include <fstream>
#include <sstream>
#include <sys/epoll.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/un.h>
#include <unistd.h>

#include "component_log.h"

namespace calibd {

namespace {

constexpr uint64_t kListenerId = 0;
constexpr size_t kReadChunk = 16 * 1024;
constexpr size_t kMaxReadPerDispatch = 256 * 1024;
// A refused client is kept this long (or until it hangs up) so that it can send its
// request and read why it was refused; at most kMaxLingering of them at once.
constexpr auto kLingerTime = std::chrono::seconds(1);
constexpr size_t kMaxLingering = 64;

int fail(std::string *error, const std::string &what, int err)
{
	*error = what + ": " + std::strerror(err);
	return -err;
}

} // namespace

struct ControlServer::Client {
	uint64_t id = 0;
	UniqueFd fd;
	PeerInfo peer;
	protocol::LineReader reader;
	std::string out;
	size_t outStart = 0;
	bool watch = false;
	std::string watchCamera;
	bool deferred = false;
	bool eof = false;      // the peer will send nothing more
	bool closing = false;  // close once `out` is flushed
	bool linger = false;   // refused: kept until it hangs up or kLingerTime passes
	bool wantWrite = false;
	std::chrono::steady_clock::time_point lastActive;

	explicit Client(size_t maxLine) : reader(maxLine) {}
	size_t pendingOut() const { return out.size() - outStart; }
};

ControlServer::ControlServer(Options options, Handler handler)
	: options_(std::move(options)), handler_(std::move(handler))
{
}

ControlServer::~ControlServer()
{
	closeAll();
	listen_.reset();
	if (!boundPath_.empty())
		::unlink(boundPath_.c_str());
}

void ControlServer::setLimits(size_t maxClients, std::chrono::milliseconds idleTimeout)
{
	options_.maxClients = maxClients;
	options_.idleTimeout = idleTimeout;
}

size_t ControlServer::watcherCount() const
{
	size_t n = 0;
	for (const auto &[id, c] : clients_)
		n += c->watch && c->fd.isValid() ? 1 : 0;
	return n;
}

int ControlServer::listen(int inheritedFd, std::string *error)
{
	epoll_.reset(epoll_create1(EPOLL_CLOEXEC));
	if (!epoll_.isValid())
		return fail(error, "epoll_create1", errno);

	if (inheritedFd >= 0) {
		const int flags = fcntl(inheritedFd, F_GETFL);
		if (flags < 0 || fcntl(inheritedFd, F_SETFL, flags | O_NONBLOCK) < 0)
			return fail(error, "socket from socket activation", errno);
		fcntl(inheritedFd, F_SETFD, FD_CLOEXEC);
		listen_.reset(inheritedFd);
	} else {
		const std::string &path = options_.socketPath;
		sockaddr_un addr{};
		addr.sun_family = AF_UNIX;
		if (path.empty() || path.size() >= sizeof(addr.sun_path)) {
			*error = "control socket path '" + path + "' is empty or too long";
			return -EINVAL;
		}
		std::memcpy(addr.sun_path, path.c_str(), path.size() + 1);

		UniqueFd s(::socket(AF_UNIX, SOCK_STREAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0));
		if (!s.isValid())
			return fail(error, "socket", errno);

		// A socket file left by a daemon that died is removed; a live one is not.
		struct stat st {};
		if (::lstat(path.c_str(), &st) == 0) {
			if (!S_ISSOCK(st.st_mode)) {
				*error = "control socket path '" + path + "' exists and is not a socket";
				return -EEXIST;
			}
			UniqueFd probe(::socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0));
			if (probe.isValid() && ::connect(probe.get(), reinterpret_cast<sockaddr *>(&addr), sizeof(addr)) == 0) {
				*error = "another calibd is already listening on '" + path + "'";
				return -EADDRINUSE;
			}
			::unlink(path.c_str());
		}

		const mode_t old = ::umask(0117);
		const int ret = ::bind(s.get(), reinterpret_cast<sockaddr *>(&addr), sizeof(addr));
		const int bindErr = errno;
		::umask(old);
		if (ret < 0)
			return fail(error, "bind '" + path + "'", bindErr);
		boundPath_ = path;
		if (::chmod(path.c_str(), 0660) < 0)
			return fail(error, "chmod '" + path + "'", errno);
		if (options_.group && ::chown(path.c_str(), uid_t(-1), *options_.group) < 0)
			return fail(error, "chown '" + path + "' to the socket group", errno);
		if (::listen(s.get(), 256) < 0)
			return fail(error, "listen '" + path + "'", errno);
		listen_ = std::move(s);
	}

	epoll_event ev{};
	ev.events = EPOLLIN;
	ev.data.u64 = kListenerId;
	if (epoll_ctl(epoll_.get(), EPOLL_CTL_ADD, listen_.get(), &ev) < 0)
		return fail(error, "epoll_ctl", errno);
	return 0;
}

void ControlServer::dispatch()
{
	epoll_event events[64];
	const int n = epoll_wait(epoll_.get(), events, 64, 0);
	for (int i = 0; i < n; ++i) {
		const uint64_t id = events[i].data.u64;
		if (id == kListenerId) {
			acceptClients();
			continue;
		}
		auto it = clients_.find(id);
		if (it == clients_.end())
			continue;
		Client &c = *it->second;
		if (!c.fd.isValid())
			continue;
		if (events[i].events & (EPOLLIN | EPOLLHUP | EPOLLERR | EPOLLRDHUP))
			readClient(c);
		if (clients_.count(id) && (events[i].events & EPOLLOUT))
			flush(c);
	}
	for (uint64_t id : doomed_)
		clients_.erase(id);
	doomed_.clear();
}

bool ControlServer::authorized(int fd, const PeerInfo &peer) const
{
	if (peer.uid == 0 || peer.uid == ::geteuid())
		return true;
	if (!options_.group)
		return false;
	const gid_t g = *options_.group;
	if (peer.gid == g)
		return true;

	// Supplementary groups as they were when the peer connected.
	std::vector<gid_t> groups(64);
	socklen_t len = socklen_t(groups.size() * sizeof(gid_t));
	int ret = getsockopt(fd, SOL_SOCKET, SO_PEERGROUPS, groups.data(), &len);
	if (ret < 0 && errno == ERANGE && len / sizeof(gid_t) <= 65536) {
		groups.resize(len / sizeof(gid_t));
		ret = getsockopt(fd, SOL_SOCKET, SO_PEERGROUPS, groups.data(), &len);
	}
	if (ret == 0) {
		groups.resize(len / sizeof(gid_t));
		for (gid_t x : groups)
			if (x == g)
				return true;
		return false;
	}

	// Older kernels: the peer's current groups from /proc.
	std::ifstream status("/proc/" + std::to_string(peer.pid) + "/status");
	std::string line;
	while (std::getline(status, line)) {
		if (line.rfind("Groups:", 0) != 0)
			continue;
		std::istringstream ss(line.substr(7));
		unsigned long x;
		while (ss >> x)
			if (gid_t(x) == g)
				return true;
	}
	return false;
}

void ControlServer::refuse(UniqueFd fd, const PeerInfo &peer, const char *code, const std::string &message)
{
	counters_[code]++;
	const std::string line = protocol::encodeLine(protocol::errorReply(code, message));
	if (lingering_ >= kMaxLingering) {
		// A fresh socket's buffer takes one short line; the client may miss it if it
		// writes first, but a flood of refused clients costs nothing.
		[[maybe_unused]] ssize_t n = ::send(fd.get(), line.data(), line.size(), MSG_NOSIGNAL | MSG_DONTWAIT);
		return;
	}
	// Keep the connection for a moment, reading and discarding, so that a client
	// that writes its request first does not get EPIPE instead of the reason.
	auto c = std::make_unique<Client>(options_.maxLineBytes);
	c->id = nextId_++;
	c->peer = peer;
	c->closing = true;
	c->linger = true;
	c->lastActive = std::chrono::steady_clock::now();
	epoll_event ev{};
	ev.events = EPOLLIN | EPOLLRDHUP;
	ev.data.u64 = c->id;
	if (epoll_ctl(epoll_.get(), EPOLL_CTL_ADD, fd.get(), &ev) < 0) {
		[[maybe_unused]] ssize_t n = ::send(fd.get(), line.data(), line.size(), MSG_NOSIGNAL | MSG_DONTWAIT);
		return;
	}
	c->fd = std::move(fd);
	lingering_++;
	Client &ref = *c;
	clients_.emplace(c->id, std::move(c));
	sendLine(ref, line);
}

void ControlServer::acceptClients()
{
	for (int i = 0; i < 64; ++i) {
		UniqueFd fd(::accept4(listen_.get(), nullptr, nullptr, SOCK_NONBLOCK | SOCK_CLOEXEC));
		if (!fd.isValid()) {
			if (errno == EINTR || errno == ECONNABORTED)
				continue;
			if (errno != EAGAIN && errno != EWOULDBLOCK)
				logs::socket().warn("accept: {}", std::strerror(errno));
			return;
		}
		ucred cred{};
		socklen_t len = sizeof(cred);
		if (getsockopt(fd.get(), SOL_SOCKET, SO_PEERCRED, &cred, &len) < 0) {
			logs::socket().warn("SO_PEERCRED: {}", std::strerror(errno));
			continue;
		}
		PeerInfo peer{ cred.uid, cred.gid, cred.pid };
		if (!authorized(fd.get(), peer)) {
			logs::socket().warn("refused uid {} gid {} pid {}: not root, not our user, not in the socket group",
				            peer.uid, peer.gid, peer.pid);
			refuse(std::move(fd), peer, protocol::code::kUnauthorized,
			       "uid " + std::to_string(peer.uid) + " may not use this socket");
			continue;
		}
		if (clients_.size() - lingering_ >= options_.maxClients) {
			logs::socket().warn("refused pid {}: {} clients already", peer.pid, clients_.size() - lingering_);
			refuse(std::move(fd), peer, protocol::code::kTooManyClients,
			       "too many clients (" + std::to_string(options_.maxClients) + ")");
			continue;
		}
		auto c = std::make_unique<Client>(options_.maxLineBytes);
		c->id = nextId_++;
		c->peer = peer;
		c->lastActive = std::chrono::steady_clock::now();
		epoll_event ev{};
		ev.events = EPOLLIN | EPOLLRDHUP;
		ev.data.u64 = c->id;
		if (epoll_ctl(epoll_.get(), EPOLL_CTL_ADD, fd.get(), &ev) < 0) {
			logs::socket().warn("epoll_ctl: {}", std::strerror(errno));
			continue;
		}
		c->fd = std::move(fd);
		counters_["accepted"]++;
		clients_.emplace(c->id, std::move(c));
	}
}

void ControlServer::readClient(Client &c)
{
	char buf[kReadChunk];
	size_t total = 0;
	while (!c.eof && total < kMaxReadPerDispatch) {
		const ssize_t n = ::recv(c.fd.get(), buf, sizeof(buf), 0);
		if (n < 0) {
			if (errno == EINTR)
				continue;
			if (errno == EAGAIN || errno == EWOULDBLOCK)
				break;
			drop(c.id, "read error");
			return;
		}
		if (n == 0) {
			c.eof = true;
			break;
		}
		total += size_t(n);
		if (c.watch || c.closing)
			continue; // a watcher's input is ignored; a closing client's is moot
		c.lastActive = std::chrono::steady_clock::now();
		c.reader.append(std::string_view(buf, size_t(n)));
		processLines(c);
		if (!clients_.count(c.id) || std::find(doomed_.begin(), doomed_.end(), c.id) != doomed_.end())
			return;
	}
	if (c.eof) {
		// Stop polling for input; finish what was asked, then close.
		if (c.pendingOut() == 0 && !c.deferred)
			drop(c.id, nullptr);
		else
			updateEvents(c);
	}
}

void ControlServer::processLines(Client &c)
{
	std::string line;
	while (!c.deferred && !c.closing && !c.watch) {
		const auto r = c.reader.next(&line);
		if (r == protocol::LineReader::Result::NeedMore)
			return;
		if (r == protocol::LineReader::Result::TooLong) {
			counters_["line_too_long"]++;
			send(c, protocol::errorReply(protocol::code::kLineTooLong,
						     "request line longer than " + std::to_string(options_.maxLineBytes) +
							     " bytes; closing"));
			c.closing = true;
			flush(c);
			return;
		}
		if (line.empty())
			continue;
		handleLine(c, line);
		if (std::find(doomed_.begin(), doomed_.end(), c.id) != doomed_.end())
			return;
	}
}

void ControlServer::handleLine(Client &c, const std::string &line)
{
	protocol::Request req;
	nlohmann::json reply;
	if (!protocol::parseRequest(line, &req, &reply)) {
		counters_["bad_requests"]++;
		send(c, reply);
		return;
	}
	Outcome out;
	try {
		out = handler_(c.id, c.peer, req);
	} catch (const std::exception &e) {
		logs::socket().error("'{}' failed: {}", req.cmd, e.what());
		out = Outcome{};
		out.reply = protocol::errorReply(protocol::code::kInternal, e.what());
	}
	counters_["requests"]++;
	if (out.deferred) {
		c.deferred = true;
		return;
	}
	protocol::stamp(&out.reply, req.id);
	send(c, out.reply);
	if (out.watch) {
		c.watch = true;
		c.watchCamera = out.watchCamera;
	}
}

bool ControlServer::reply(uint64_t client, nlohmann::json message)
{
	auto it = clients_.find(client);
	if (it == clients_.end())
		return false;
	Client &c = *it->second;
	c.deferred = false;
	c.lastActive = std::chrono::steady_clock::now();
	protocol::stamp(&message);
	send(c, message);
	if (!clients_.count(client) || std::find(doomed_.begin(), doomed_.end(), client) != doomed_.end())
		return true;
	processLines(c); // requests that arrived meanwhile
	if (c.eof && c.pendingOut() == 0 && !c.deferred)
		drop(c.id, nullptr);
	for (uint64_t id : doomed_)
		clients_.erase(id);
	doomed_.clear();
	return true;
}

void ControlServer::send(Client &c, const nlohmann::json &message)
{
	sendLine(c, protocol::encodeLine(message));
}

void ControlServer::sendLine(Client &c, const std::string &line)
{
	if (c.pendingOut() > 0 && c.pendingOut() + line.size() > options_.maxOutputBytes) {
		counters_["slow_readers"]++;
		drop(c.id, "slow reader (output buffer full)");
		return;
	}
	if (c.outStart > 0 && c.outStart >= c.out.size() / 2) {
		c.out.erase(0, c.outStart);
		c.outStart = 0;
	}
	c.out += line;
	flush(c);
}

void ControlServer::flush(Client &c)
{
	while (c.pendingOut() > 0) {
		const ssize_t n = ::send(c.fd.get(), c.out.data() + c.outStart, c.pendingOut(), MSG_NOSIGNAL | MSG_DONTWAIT);
		if (n < 0) {
			if (errno == EINTR)
				continue;
			if (errno == EAGAIN || errno == EWOULDBLOCK)
				break;
			drop(c.id, errno == EPIPE || errno == ECONNRESET ? nullptr : "write error");
			return;
		}
		c.outStart += size_t(n);
	}
	if (c.pendingOut() == 0) {
		c.out.clear();
		c.outStart = 0;
		// A client that has half-closed is done once every request it sent has
		// been answered: requests that queued up behind a deferred one are still
		// to be handled when that one's reply goes out.
		const bool answered = !c.deferred && (c.watch || !c.reader.hasLine());
		if ((c.closing || (c.eof && answered)) && !c.deferred && !c.linger) {
			drop(c.id, nullptr);
			return;
		}
	}
	updateEvents(c);
}

void ControlServer::updateEvents(Client &c)
{
	const bool wantWrite = c.pendingOut() > 0;
	const bool wantRead = !c.eof;
	epoll_event ev{};
	ev.events = (wantRead ? uint32_t(EPOLLIN | EPOLLRDHUP) : 0u) | (wantWrite ? uint32_t(EPOLLOUT) : 0u);
	ev.data.u64 = c.id;
	epoll_ctl(epoll_.get(), EPOLL_CTL_MOD, c.fd.get(), &ev);
	c.wantWrite = wantWrite;
}

void ControlServer::drop(uint64_t id, const char *why)
{
	auto it = clients_.find(id);
	if (it == clients_.end() || !it->second->fd.isValid())
		return;
	if (why) {
		logs::socket().info("dropping client {} (pid {}): {}", id, it->second->peer.pid, why);
		counters_["dropped"]++;
	}
	epoll_ctl(epoll_.get(), EPOLL_CTL_DEL, it->second->fd.get(), nullptr);
	it->second->fd.reset();
	if (it->second->linger)
		lingering_--;
	doomed_.push_back(id);
}

void ControlServer::tick(std::chrono::steady_clock::time_point now)
{
	for (auto &[id, c] : clients_) {
		if (!c->fd.isValid())
			continue;
		if (c->linger && now - c->lastActive > kLingerTime) {
			drop(id, nullptr);
			continue;
		}
		// The grace counts from the last reply; one still being worked on
		// (a deferred calibrate) is not the client's fault.
		if ((c->closing || c->eof) && !c->deferred && now - c->lastActive > options_.closingGrace) {
			drop(id, "did not read its last reply");
			continue;
		}
		if (!c->watch && !c->deferred && now - c->lastActive > options_.idleTimeout)
			drop(id, "idle timeout");
	}
	for (uint64_t id : doomed_)
		clients_.erase(id);
	doomed_.clear();
}

void ControlServer::broadcast(const nlohmann::json &event)
{
	const std::string line = protocol::encodeLine(event);
	const auto cam = event.find("camera");
	for (auto &[id, c] : clients_) {
		if (!c->watch || !c->fd.isValid() || c->closing)
			continue;
		if (!c->watchCamera.empty() && cam != event.end() && *cam != c->watchCamera)
			continue;
		sendLine(*c, line);
	}
	for (uint64_t id : doomed_)
		clients_.erase(id);
	doomed_.clear();
}

void ControlServer::closeAll()
{
	for (auto &[id, c] : clients_)
		if (c->fd.isValid())
			c->fd.reset();
	clients_.clear();
	doomed_.clear();
}

} // namespace calibd
