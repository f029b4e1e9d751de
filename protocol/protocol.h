#pragma once

// The calibd control protocol: the one place that defines what goes over the
// control socket — transport, requests, replies, error codes, commands and events.
// The payloads' builders (status, views, calibration, events) are in
// protocol_payloads.h, next to this. Used by the daemon and by calibctl (which links
// this part, calibd_protocol, and nothing else of calibd but the atomic file writer).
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
// Commands (kCommands below) are append-only: a command keeps its meaning forever;
// a changed meaning gets a new name. Arguments and results:
//   status                      -> "cameras": [ {name, state, views, frames, calibration|null, ...} ],
//                                  "daemon": {version, pid, uptime_s, config, clients, watchers, control}
//   start, stop                 -> "state": capture on/off
//   capture                     -> "armed": accept the next good detection regardless of gain
//   calibrate ["wait": bool]    -> solve now; reply carries "calibration" ("queued" with wait false);
//                                  a failure is "not_ready" with "error":{"reason": ...}
//   save     ["path": abs path] -> "written": path
//   reset                       -> drop all views
//   views    ["corners": bool]  -> "views": [ {id, frame, reason, gain, ...} ] (with "points" when corners)
//   discard  "view": id         -> "discarded": id, drop one view ("view_id" is accepted too)
//   snapshot ["path": abs path] -> PNG written by the daemon to path, or "png": base64
//   report   ["path": abs path] -> the report picture (heat maps, residuals, figures) as a
//                                  PNG, returned like snapshot's; not_ready before any view
//   watch                       -> "watching", "cameras"; then the connection carries events only
//   web                         -> "url" (with the token), "listen"; not_ready when the page is off
//   rig "rig": name, "action": status|views|discard|save|reset|check|report ("instant": id
//                                  for discard, "path" for save, check and report) -> "rig":
//                                  {name, state, instants, cameras: [{name, rt_cam_ref,
//                                  sigma_rotation_deg, ..., kept_outlines_px, target_outline_px}],
//                                  target, ...}, with "instants" for views, "discarded",
//                                  "written"; report: the rig from above as a PNG, returned
//                                  like snapshot's (not_ready before the first joint solve);
//                                  unknown_rig for a rig not configured (status lists every
//                                  rig in "rigs")
//
// Events (event:: below; "camera" is on every one), append-only like the commands:
//   state          "state", "message"
//   source         "kind" ("stall", "error"), "message"
//   view_accepted  "id", "frame", "reason", "gain", "views" (how many are kept now)
//   view_averaged  "id", "frames" (still frames averaged into the view)
//   frames         "frames": {delivered, skipped, processed, detected, kept}, at most 1/s
//   calibration    "views", "rms", "fx", "fy", "cx", "cy", "usable", "solve_ms"
//   assessment     "assessment": {done, stop_reason, missing, warnings, views, ...}
//   guidance       "guidance": {region, target_px, tilt_deg, distance_m, ..., text}
//   saved          "path"
//   warning        "message": something the operator should know (a view that could not be
//                  written to the journal, ...)
//   rig            "rig": the rig's status as `rig` returns it ("camera" is its reference)
//
// History: v1 is the only version. Calibd 0.2 renamed the counters of "frames"
// (total -> delivered, accepted -> kept) and added the warning event; calibctl and the
// web page of the same release read the new names.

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
inline constexpr const char *kUnknownRig = "unknown_rig";
} // namespace code

// Event names (the "event" of an event message).
namespace event {
inline constexpr const char *kState = "state";
inline constexpr const char *kSource = "source";
inline constexpr const char *kViewAccepted = "view_accepted";
inline constexpr const char *kViewAveraged = "view_averaged";
inline constexpr const char *kFrames = "frames";
inline constexpr const char *kCalibration = "calibration";
inline constexpr const char *kAssessment = "assessment";
inline constexpr const char *kGuidance = "guidance";
inline constexpr const char *kSaved = "saved";
inline constexpr const char *kWarning = "warning";
inline constexpr const char *kRig = "rig";
} // namespace event

enum class Command {
	Status,
	Start,
	Stop,
	Capture,
	Calibrate,
	Save,
	Reset,
	Views,
	Discard,
	Snapshot,
	Watch,
	Report,
	Web,
	Rig,
	Check,
};

// One command: its name on the wire, whether it acts on one camera (selected by
// "camera", or the only one), and the one-line help calibctl shows. The daemon binds
// a handler to each entry, in this order (daemon.cpp checks it at compile time).
struct CommandSpec {
	Command command;
	const char *name;
	bool needsCamera;
	const char *help;
};

inline constexpr std::array<CommandSpec, 15> kCommands = { {
	{ Command::Status, "status", false, "State, counters, coverage and calibration of the cameras" },
	{ Command::Start, "start", true, "Start capturing" },
	{ Command::Stop, "stop", true, "Stop capturing (views and calibration stay)" },
	{ Command::Capture, "capture", true, "Accept the next good board detection regardless of gain" },
	{ Command::Calibrate, "calibrate", true, "Solve now and show the result" },
	{ Command::Save, "save", true, "Write the calibration (to the configured output, or PATH)" },
	{ Command::Reset, "reset", true, "Drop all views and the calibration" },
	{ Command::Views, "views", true, "List the kept views" },
	{ Command::Discard, "discard", true, "Drop one view" },
	{ Command::Snapshot, "snapshot", true, "Save a PNG of the latest frame: detection, decision, coverage, guidance" },
	{ Command::Watch, "watch", false, "Follow live progress: frames, accepted views, calibrations" },
	{ Command::Report, "report", true, "Save a PNG report: coverage, uncertainty, residuals, progress" },
	{ Command::Web, "web", false, "The web page's address, with the token other machines need" },
	{ Command::Rig, "rig", false, "A rig's cameras calibrated together: status, views, discard, save, reset" },
	{ Command::Check, "check", true,
	  "Check a saved calibration (PATH, or the camera's output) against the kept views: holds or moved" },
} };

// The entry of a command name; nullptr when there is none.
const CommandSpec *findCommand(std::string_view name);
// The entry of a command.
const CommandSpec &commandSpec(Command command);
bool isKnownCommand(std::string_view cmd);

struct Request {
	Command command = Command::Status;
	std::string cmd;      // its name
	std::string camera;   // "" when not given
	nlohmann::json id;    // null when not given
	nlohmann::json body;  // the whole request object
};

// Parses and validates one request line (without the '\n'). On failure returns
// false and fills *reply with the reply to send.
bool parseRequest(std::string_view line, Request *request, nlohmann::json *reply);

// Stamps a message with the protocol's version ("v") and, when not null, the
// request's "id": the one place "v" is written. Every builder below calls it; the
// daemon calls it on a reply or event built elsewhere before it goes out.
void stamp(nlohmann::json *message, const nlohmann::json &id = nullptr);

nlohmann::json makeRequest(const std::string &cmd, const std::string &camera = {});
nlohmann::json makeRequest(Command command, const std::string &camera = {});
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
