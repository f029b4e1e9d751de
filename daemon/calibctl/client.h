#pragma once

#include <chrono>
#include <optional>
#include <string>

#include <nlohmann/json.hpp>

#include "protocol.h"

namespace calibd {

// A blocking connection to calibd's control socket, for calibctl.
class Client {
public:
	Client() = default;
	Client(const Client &) = delete;
	Client &operator=(const Client &) = delete;
	~Client();

	// Returns 0 or -errno (message in *error).
	int connect(const std::string &path, std::string *error);
	int send(const nlohmann::json &request, std::string *error);
	// Reads the next message. nullopt on timeout, hang-up or garbage (*error says which).
	// A negative timeout waits forever.
	std::optional<nlohmann::json> receive(std::chrono::milliseconds timeout, std::string *error);
	// True when the last receive() gave up because the timeout passed.
	bool timedOut() const { return timedOut_; }

private:
	int fd_ = -1;
	bool timedOut_ = false;
	protocol::LineReader reader_{ size_t(64) << 20 }; // snapshots come as one long line
};

} // namespace calibd
