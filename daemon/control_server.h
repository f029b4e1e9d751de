#pragma once

#include <chrono>
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <sys/types.h>

#include <nlohmann/json.hpp>

#include "protocol.h"
#include "unique_fd.h"

namespace calibd {

// Who is on the other end of a control connection (SO_PEERCRED).
struct PeerInfo {
	uid_t uid = 0;
	gid_t gid = 0;
	pid_t pid = 0;
};

// The control socket: a non-blocking Unix stream listener and its clients, driven
// by one epoll instance whose fd (fd()) the daemon's loop watches. Everything runs
// on the caller's thread; nothing here blocks. A client that misbehaves (no
// newline within maxLineBytes, too slow to read its replies, idle, not allowed) is
// answered with an error line where that makes sense and dropped; other clients
// are not affected.
class ControlServer {
public:
	struct Options {
		std::string socketPath;           // where to bind (unused with an inherited socket)
		std::optional<gid_t> group;       // members may connect, besides root and our own uid
		size_t maxClients = 32;           // one more gets "too_many_clients" and is closed
		size_t maxLineBytes = protocol::kMaxLineBytes;
		std::chrono::milliseconds idleTimeout{ 60000 }; // watchers and clients awaiting a reply are exempt
		size_t maxOutputBytes = 8u << 20; // unsent bytes per client before it is dropped as a slow reader
		// How long a client that has hung up or is being closed may take to read
		// its last reply (counted from that reply; not while one is deferred).
		std::chrono::milliseconds closingGrace{ 5000 };
	};

	// What the handler decided for one request.
	struct Outcome {
		nlohmann::json reply;     // sent unless deferred ("v" and "id" are filled in)
		bool watch = false;       // the client becomes an event stream
		std::string watchCamera;  // ...of this camera's events only ("" = all)
		bool deferred = false;    // the reply comes later through reply(); the client's
					  // further requests wait for it
	};
	using Handler = std::function<Outcome(uint64_t client, const PeerInfo &peer, const protocol::Request &req)>;

	ControlServer(Options options, Handler handler);
	ControlServer(const ControlServer &) = delete;
	ControlServer &operator=(const ControlServer &) = delete;
	~ControlServer();

	// Binds options.socketPath (mode 0660, group set when configured), or adopts
	// `inheritedFd` (>= 0) from socket activation. Returns 0 or -errno.
	int listen(int inheritedFd, std::string *error);
	int fd() const { return epoll_.get(); }
	void dispatch();                      // handles whatever is ready; never blocks
	void tick(std::chrono::steady_clock::time_point now); // idle and stuck clients
	void broadcast(const nlohmann::json &event);           // to every watcher
	// Delivers a deferred reply; false when the client has gone meanwhile.
	bool reply(uint64_t client, nlohmann::json reply);
	void closeAll();

	void setGroup(std::optional<gid_t> group) { options_.group = group; }
	void setLimits(size_t maxClients, std::chrono::milliseconds idleTimeout);
	size_t clientCount() const { return clients_.size() - lingering_; }
	size_t watcherCount() const;
	const std::string &boundPath() const { return boundPath_; }
	// Counters for status: accepted, refused (unauthorized, too many), dropped.
	const std::map<std::string, uint64_t> &counters() const { return counters_; }

private:
	struct Client;

	void acceptClients();
	bool authorized(int fd, const PeerInfo &peer) const;
	void refuse(UniqueFd fd, const PeerInfo &peer, const char *code, const std::string &message);
	void readClient(Client &c);
	void processLines(Client &c);
	void handleLine(Client &c, const std::string &line);
	void send(Client &c, const nlohmann::json &message);
	void sendLine(Client &c, const std::string &line);
	void flush(Client &c);
	void updateEvents(Client &c);
	void drop(uint64_t id, const char *why);

	Options options_;
	Handler handler_;
	UniqueFd epoll_;
	UniqueFd listen_;
	std::string boundPath_;               // unlinked on destruction when we bound it
	std::map<uint64_t, std::unique_ptr<Client>> clients_;
	std::vector<uint64_t> doomed_;        // dropped during dispatch, erased after it
	uint64_t nextId_ = 1;
	size_t lingering_ = 0;                // refused clients kept briefly (see refuse())
	std::map<std::string, uint64_t> counters_;
};

} // namespace calibd
