#pragma once

// The calibd control protocol: the one place that defines what goes over the
// control socket. Used by the daemon and by calibctl (which links nothing else of
// calibd).
//
// Transport: a Unix stream socket; one JSON object per line ('\n'-terminated,
// UTF-8), at most kMaxLineBytes per line. Every message carries "v": 1.
//
// Request:  {"v":1, "cmd":"status", "camera":"left", "id":7, ...arguments}
//   "camera" names the camera; it may be left out when the daemon runs one camera.
//   "id" is optional, any JSON scalar, and is echoed in the reply.
// Reply:    {"v":1, "ok":true, "id":7, ...results}
//           {"v":1, "ok":false, "id":7, "error":{"code":"unknown_camera","message":"..."}}
// Event:    {"v":1, "event":"view_accepted", "camera":"left", ...}  (only after `watch`)
//
// Commands are append-only: a command keeps its meaning forever; a changed meaning
// gets a new name. Arguments:
//   status                      -> "cameras": [ {name, state, views, frames, calibration|null, ...} ]
//   start, stop                 -> capture on/off
//   capture                     -> accept the next good detection regardless of gain
//   calibrate                   -> solve now; reply carries "calibration"
//   save     ["path": abs path] -> "written": path
//   reset                       -> drop all views
//   views    ["corners": bool]  -> "views": [ {id, frame, reason, gain, ...} ] (with "points" when corners)
//   discard  "view": id         -> drop one view ("view_id" is accepted too)
//   snapshot ["path": abs path] -> PNG written by the daemon to path, or "png": base64
//   watch                       -> reply, then the connection carries events only

#include <array>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include <nlohmann/json.hpp>

namespace calibd::protocol {

inline constexpr int kVersion = 1;
inline constexpr const char *kDefaultSocketPath = "/run/calibd/control.sock";
inline constexpr size_t kMaxLineBytes = 64 * 1024;

// Error codes (the "code" of an error reply). Append-only, like the commands.
namespace code {
inline constexpr const char *kBadJson = "bad_json";           // the line is not a JSON object
inline constexpr const char *kBadRequest = "bad_request";     // wrong/missing field, bad argument
inline constexpr const char *kBadVersion = "bad_version";     // "v" missing or not 1
inline constexpr const char *kUnknownCommand = "unknown_command";
inline constexpr const char *kUnknownCamera = "unknown_camera";
inline constexpr const char *kLineTooLong = "line_too_long";  // then the connection is closed
inline constexpr const char *kUnauthorized = "unauthorized";  // then the connection is closed
inline constexpr const char *kTooManyClients = "too_many_clients"; // then the connection is closed
inline constexpr const char *kNotReady = "not_ready";         // e.g. no calibration yet, too few views
inline constexpr const char *kIoError = "io_error";           // a file could not be written
inline constexpr const char *kInternal = "internal";          // a bug; the daemon carries on
inline constexpr const char *kShuttingDown = "shutting_down";
} // namespace code

inline constexpr std::array<const char *, 11> kCommands = {
	"status", "start", "stop", "capture", "calibrate", "save", "reset", "views", "discard", "snapshot", "watch",
};
bool isKnownCommand(std::string_view cmd);

struct Request {
	std::string cmd;
	std::string camera;   // "" when not given
	nlohmann::json id;    // null when not given
	nlohmann::json body;  // the whole request object
};

// Parses and validates one request line (without the '\n'). On failure returns
// false and fills *reply with the reply to send.
bool parseRequest(std::string_view line, Request *request, nlohmann::json *reply);

nlohmann::json makeRequest(const std::string &cmd, const std::string &camera = {});
nlohmann::json okReply(const nlohmann::json &id = nullptr);
nlohmann::json errorReply(const char *code, const std::string &message, const nlohmann::json &id = nullptr);
nlohmann::json makeEvent(const std::string &event);

// One message as a line: compact JSON (invalid UTF-8 replaced) plus '\n'.
std::string encodeLine(const nlohmann::json &message);

// Checks an incoming reply or event: an object with "v": 1. Says why not in *error.
bool validMessage(const nlohmann::json &message, std::string *error);

// Splits a byte stream into lines, enforcing the maximum line length.
class LineReader {
public:
	enum class Result { Line, NeedMore, TooLong };

	explicit LineReader(size_t maxLineBytes = kMaxLineBytes) : max_(maxLineBytes) {}

	void append(std::string_view data) { buffer_.append(data.data(), data.size()); }
	// Takes the next complete line (without '\n' or a trailing '\r') into *line.
	Result next(std::string *line);
	size_t pending() const { return buffer_.size() - start_; }
	// True when a complete line is waiting to be taken.
	bool hasLine() const { return buffer_.find('\n', start_) != std::string::npos; }

private:
	std::string buffer_;
	size_t start_ = 0;
	size_t max_;
};

std::string base64Encode(const uint8_t *data, size_t size);
std::optional<std::vector<uint8_t>> base64Decode(std::string_view text);

} // namespace calibd::protocol
