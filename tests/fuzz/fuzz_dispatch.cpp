// The control-socket dispatch path end to end: arbitrary bytes sent as requests to a
// real Daemon (ControlServer, command handlers, two Pipelines) over its Unix socket.
//
// One daemon serves every input of a run, as a long-lived daemon serves a stream of
// operators: camera "left" replays the bundled images (so there are views, a
// calibration, a snapshot to work on), camera "right" has a source that cannot be
// opened (a pipeline that is failing and retrying). State carries over from input to
// input, as it does for a real daemon.
//
// Checked for each input: the daemon neither crashes nor hangs, it answers every
// request line exactly once and in order, each answer is a JSON object with "v": 1
// and a boolean "ok" (an error carries a string "code" and "message", and never
// "internal", which the protocol reserves for bugs), an "id" given is echoed, and after
// a `watch` the connection carries events only.
#include <atomic>
#include <chrono>
#include <csignal>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <pthread.h>
#include <string>
#include <string_view>
#include <sys/socket.h>
#include <sys/time.h>
#include <sys/un.h>
#include <thread>
#include <unistd.h>
#include <vector>

#include <nlohmann/json.hpp>
#include <spdlog/sinks/null_sink.h>

#include "config.h"
#include "daemon.h"
#include "logging.h"
#include "protocol.h"

#ifndef CALIBD_TEST_DATA
#error "CALIBD_TEST_DATA must name the bundled test images"
#endif

namespace {

namespace fs = std::filesystem;
using nlohmann::json;

// Requests per input: a snapshot reply is about a megabyte, and the server drops a
// client whose unsent replies exceed 8 MiB (maxOutputBytes); a solve takes a good
// part of a second instrumented. Lines after these are not sent.
constexpr size_t kMaxRequests = 6;
constexpr auto kReplyTimeout = std::chrono::seconds(60);

[[noreturn]] void fail(const std::string &why, std::string_view line = {})
{
	fprintf(stderr, "fuzz_dispatch: %s\n", why.c_str());
	if (!line.empty())
		fprintf(stderr, "fuzz_dispatch: line: %.*s\n", int(std::min<size_t>(line.size(), 2000)), line.data());
	__builtin_trap();
}

struct Harness {
	fs::path work;
	fs::path sandbox;  // every "path" argument is moved under here
	std::string socketPath;
	std::unique_ptr<calibd::Daemon> daemon;
	std::thread thread;
	std::atomic<int> exitCode{ -1 };

	void start();
	void stop();
};

Harness *harness = nullptr;

int connectTo(const std::string &path)
{
	const int fd = ::socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0);
	if (fd < 0)
		fail(std::string("socket: ") + strerror(errno));
	sockaddr_un addr{};
	addr.sun_family = AF_UNIX;
	std::memcpy(addr.sun_path, path.c_str(), path.size() + 1);
	if (::connect(fd, reinterpret_cast<sockaddr *>(&addr), sizeof(addr)) < 0) {
		::close(fd);
		return -1;
	}
	timeval tv{};
	tv.tv_sec = std::chrono::duration_cast<std::chrono::seconds>(kReplyTimeout).count();
	setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof(tv));
	setsockopt(fd, SOL_SOCKET, SO_SNDTIMEO, &tv, sizeof(tv));
	return fd;
}

// Sends `data`, half-closes, returns everything the daemon sent until it closed.
std::string exchange(const std::string &data)
{
	const int fd = connectTo(harness->socketPath);
	if (fd < 0)
		fail(std::string("cannot connect to the daemon: ") + strerror(errno));
	for (size_t off = 0; off < data.size();) {
		const ssize_t n = ::send(fd, data.data() + off, data.size() - off, MSG_NOSIGNAL);
		if (n < 0) {
			if (errno == EINTR)
				continue;
			// The daemon may close on a line too long while we still write.
			if (errno == EPIPE || errno == ECONNRESET)
				break;
			fail(std::string("send: ") + strerror(errno));
		}
		off += size_t(n);
	}
	::shutdown(fd, SHUT_WR);
	std::string out;
	char buf[65536];
	for (;;) {
		const ssize_t n = ::recv(fd, buf, sizeof(buf), 0);
		if (n == 0)
			break;
		if (n < 0) {
			if (errno == EINTR)
				continue;
			if (errno == ECONNRESET)
				break;
			fail(errno == EAGAIN ? "no answer from the daemon within the timeout (hung?)"
					     : std::string("recv: ") + strerror(errno));
		}
		out.append(buf, size_t(n));
	}
	::close(fd);
	return out;
}

std::vector<std::string> splitLines(std::string_view s)
{
	std::vector<std::string> lines;
	size_t start = 0;
	while (start < s.size()) {
		size_t nl = s.find('\n', start);
		if (nl == std::string_view::npos)
			nl = s.size();
		lines.emplace_back(s.substr(start, nl - start));
		start = nl + 1;
	}
	return lines;
}

json request(const json &req)
{
	const std::string reply = exchange(calibd::protocol::encodeLine(req));
	json j = json::parse(reply, nullptr, false);
	if (j.is_discarded())
		fail("the daemon's reply to a well-formed request is not JSON", reply);
	return j;
}

void Harness::start()
{
	char tmpl[] = "/tmp/fuzz-dispatch-XXXXXX";
	if (!mkdtemp(tmpl))
		fail(std::string("mkdtemp: ") + strerror(errno));
	work = tmpl;
	sandbox = work / "sandbox";
	fs::create_directories(sandbox);
	fs::create_directories(work / "state");
	// A private copy of the images: the replay camera's identity is its directory.
	fs::create_directories(work / "images");
	for (const auto &e : fs::directory_iterator(CALIBD_TEST_DATA "/opencv-left"))
		if (e.path().extension() == ".jpg")
			fs::copy_file(e.path(), work / "images" / e.path().filename());
	socketPath = (work / "control.sock").string();
	// Not a systemd service: no inherited socket, no notifications, no watchdog.
	for (const char *v : { "LISTEN_FDS", "LISTEN_PID", "LISTEN_FDNAMES", "NOTIFY_SOCKET", "WATCHDOG_USEC", "WATCHDOG_PID" })
		unsetenv(v);

	// Everything is logged (formatting runs on the fuzzed values) into nowhere.
	calibd::setupLogging("trace", {}, std::make_shared<spdlog::sinks::null_sink_mt>());

	const std::string yaml = "socket: " + socketPath + "\n" +
				 "state_dir: " + (work / "state").string() + "\n" +
				 "idle_timeout_s: 60\n"
				 "max_clients: 8\n"
				 "cameras:\n"
				 "  - name: left\n"
				 "    source: \"replay:" + (work / "images").string() + "\"\n"
				 "    pattern: \"chessboard:9x6:0.025\"\n"
				 "    output: " + (work / "left.yaml").string() + "\n"
				 "    detector: { time_budget_ms: 5000 }\n"
				 "  - name: right\n"
				 "    source: \"replay:" + (work / "no-such-dir").string() + "\"\n"
				 "    pattern: \"chessboard:9x6:0.025\"\n";
	calibd::DaemonConfig config;
	std::string error;
	if (calibd::parseConfig(yaml, "fuzz.yaml", &config, &error) < 0)
		fail("the harness's config is invalid: " + error);
	daemon = std::make_unique<calibd::Daemon>(std::move(config));
	// run() blocks SIGTERM/SIGINT/SIGHUP in its own thread and reads them from a
	// signalfd; stop() sends SIGTERM to that thread only.
	thread = std::thread([this] { exitCode = daemon->run(); });

	const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(300);
	for (;;) {
		if (exitCode >= 0)
			fail("the daemon exited at start with " + std::to_string(exitCode.load()));
		const int fd = connectTo(socketPath);
		if (fd >= 0) {
			::close(fd);
			break;
		}
		if (std::chrono::steady_clock::now() > deadline)
			fail("the daemon's socket never appeared");
		std::this_thread::sleep_for(std::chrono::milliseconds(20));
	}
	// Start from a camera that has its views and a calibration.
	for (;;) {
		const json status = request({ { "v", 1 }, { "cmd", "status" }, { "camera", "left" } });
		const json &cam = status.at("cameras").at(0);
		const std::string state = cam.value("state", "");
		if ((state == "finished" || state == "done") && !cam.at("calibration").is_null())
			break;
		if (state == "failed")
			fail("the replay camera failed: " + cam.value("state_message", ""));
		if (std::chrono::steady_clock::now() > deadline)
			fail("the replay camera did not finish with a calibration");
		std::this_thread::sleep_for(std::chrono::milliseconds(100));
	}
}

void Harness::stop()
{
	if (thread.joinable()) {
		pthread_kill(thread.native_handle(), SIGTERM);
		thread.join();
	}
	daemon.reset();
	std::error_code ec;
	fs::remove_all(work, ec);
}

// A "path" argument names a file the daemon writes. Keep every one inside the
// sandbox: absolute paths elsewhere are re-rooted there, ".." is defused. Returns
// the line to send (re-encoded when changed).
std::string confine(const std::string &line)
{
	json j = json::parse(line, nullptr, false);
	if (j.is_discarded() || !j.is_object())
		return line;
	auto p = j.find("path");
	if (p == j.end() || !p->is_string())
		return line;
	std::string path = p->get<std::string>();
	const std::string root = harness->sandbox.string() + "/";
	if (path.empty() || path[0] != '/')
		return line; // refused by the daemon: not absolute
	if (path.rfind(root, 0) == 0 && path.find("..") == std::string::npos)
		return line;
	for (size_t at; (at = path.find("..")) != std::string::npos;)
		path.replace(at, 2, "__");
	*p = harness->sandbox.string() + path;
	return j.dump();
}

void checkEvent(const json &m, const std::string &line)
{
	if (!m.is_object() || m.value("v", 0) != 1 || !m.contains("event") || !m.at("event").is_string() ||
	    m.contains("ok"))
		fail("after `watch`, a line that is not an event", line);
}

// Checks one reply to `requestLine`; returns true when it turned the connection
// into an event stream.
bool checkReply(const std::string &requestLine, const std::string &replyLine)
{
	const json r = json::parse(replyLine, nullptr, false);
	if (r.is_discarded() || !r.is_object())
		fail("a reply that is not a JSON object", replyLine);
	const auto v = r.find("v");
	if (v == r.end() || !v->is_number_integer() || v->get<int64_t>() != calibd::protocol::kVersion)
		fail("a reply without \"v\": 1", replyLine);
	const auto ok = r.find("ok");
	if (ok == r.end() || !ok->is_boolean())
		fail("a reply without a boolean \"ok\"", replyLine);
	if (!ok->get<bool>()) {
		const auto e = r.find("error");
		if (e == r.end() || !e->is_object() || !e->contains("code") || !e->at("code").is_string() ||
		    !e->contains("message") || !e->at("message").is_string())
			fail("an error reply without error.code and error.message", replyLine);
		if (e->at("code") == calibd::protocol::code::kInternal)
			fail("an \"internal\" error (a bug by the protocol's definition)", requestLine + " -> " + replyLine);
	}
	const json req = json::parse(requestLine, nullptr, false);
	if (req.is_object()) {
		const auto id = req.find("id");
		if (id != req.end() && id->is_primitive() && !id->is_null() && (!r.contains("id") || r.at("id") != *id))
			fail("the reply does not echo the request's id", requestLine + " -> " + replyLine);
	}
	return ok->get<bool>() && r.value("watching", false) == true;
}

} // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
	if (!harness) {
		harness = new Harness;
		harness->start();
		std::atexit([] {
			harness->stop();
			delete harness;
			harness = nullptr;
		});
	}

	// The request lines as the server splits them: '\n'-terminated (a last line
	// without one is completed), a trailing '\r' removed, empty lines skipped.
	const std::string_view input(reinterpret_cast<const char *>(data), size);
	std::vector<std::string> requests;
	bool tooLong = false;
	std::string sent;
	for (std::string line : splitLines(input)) {
		if (requests.size() == kMaxRequests)
			break;
		if (line.size() > calibd::protocol::kMaxLineBytes) {
			// Answered with line_too_long, then the connection is closed.
			sent += line + "\n";
			tooLong = true;
			break;
		}
		std::string bare = line;
		if (!bare.empty() && bare.back() == '\r')
			bare.pop_back();
		if (bare.empty()) {
			sent += line + "\n";
			continue;
		}
		const std::string confined = confine(bare);
		requests.push_back(confined);
		sent += (confined == bare ? line : confined) + "\n";
	}

	const std::vector<std::string> replies = splitLines(exchange(sent));
	size_t r = 0;
	bool watching = false;
	for (const std::string &req : requests) {
		if (r == replies.size())
			fail("request " + std::to_string(r + 1) + " of " + std::to_string(requests.size()) +
				     " got no reply",
			     req);
		watching = checkReply(req, replies[r++]);
		if (watching)
			break;
	}
	if (watching) {
		for (; r < replies.size(); ++r)
			checkEvent(json::parse(replies[r], nullptr, false), replies[r]);
	} else if (tooLong) {
		if (r == replies.size())
			fail("an over-long line got no reply");
		const json e = json::parse(replies[r++], nullptr, false);
		if (!e.is_object() || e.value("ok", true) || !e.contains("error") || !e.at("error").is_object() ||
		    e.at("error").value("code", "") != calibd::protocol::code::kLineTooLong)
			fail("an over-long line was not answered with line_too_long", replies[r - 1]);
	}
	if (r != replies.size())
		fail(std::to_string(replies.size() - r) + " more line(s) than requests", replies[r]);

	// Files the daemon wrote for this input go; the next input starts from an empty sandbox.
	std::error_code ec;
	for (const auto &e : fs::directory_iterator(harness->sandbox, ec))
		fs::remove_all(e.path(), ec);
	return 0;
}
