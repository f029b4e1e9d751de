// Guest tests of the calibd daemon itself running a rig of two vivid cameras:
// a camera that vanishes mid-session (testRigDaemonDisconnect), and a benchmark.
//
// The benchmark: the calibd daemon itself running a rig of two 1280x720 30 fps
// cameras (vivid instances 0 and 1 on their HDMI inputs at CEA 720p30 timings,
// the default buffers: eight each at 30 fps),
// frames lost at the driver per camera read from the daemon's own status (each
// camera's source counter `sequence_gaps`) over a few seconds of streaming, and
// whose loss they were (`device_gaps`: the driver had an empty buffer all along;
// `starved`: at some moment it had none, calibd's loss — asserted to be none). The
// daemon detects on every frame it can (no board: vivid shows a test pattern), as
// it would on a rig waiting for its board; that work shares the guest's one CPU.

#include <signal.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cstring>
#include <filesystem>
#include <optional>
#include <fstream>
#include <linux/v4l2-dv-timings.h>
#include <thread>

#include <nlohmann/json.hpp>

#include "ktest_util.h"
#include "unique_fd.h"

namespace calibd::ktest {

namespace {

namespace fs = std::filesystem;
using nlohmann::json;

constexpr const char *kCalibd = "/bin/calibd";
constexpr const char *kDir = "/tmp/rig-daemon";

// One request over the control socket; null when the daemon does not answer.
json request(const std::string &socketPath, const json &req)
{
	UniqueFd fd(::socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0));
	sockaddr_un addr {};
	addr.sun_family = AF_UNIX;
	std::strncpy(addr.sun_path, socketPath.c_str(), sizeof(addr.sun_path) - 1);
	if (!fd || ::connect(fd.get(), reinterpret_cast<sockaddr *>(&addr), sizeof(addr)) < 0)
		return nullptr;
	timeval tv { 10, 0 };
	::setsockopt(fd.get(), SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof(tv));
	const std::string line = req.dump() + "\n";
	if (::send(fd.get(), line.data(), line.size(), MSG_NOSIGNAL) != ssize_t(line.size()))
		return nullptr;
	std::string in;
	char buf[4096];
	while (in.find('\n') == std::string::npos) {
		const ssize_t n = ::recv(fd.get(), buf, sizeof(buf), 0);
		if (n < 0 && errno == EINTR)
			continue;
		if (n <= 0)
			return nullptr;
		in.append(buf, size_t(n));
	}
	return json::parse(in.substr(0, in.find('\n')), nullptr, false);
}

// Per camera: delivered frames and sequence gaps from the daemon's status.
struct CameraCounts {
	uint64_t frames = 0, gaps = 0, deviceGaps = 0, starved = 0, emptyMin = 0, skipped = 0, processed = 0;
	bool open = false;
};

bool readCounts(const json &status, CameraCounts out[2])
{
	if (!status.is_object() || !status.value("ok", false) || !status["cameras"].is_array() ||
	    status["cameras"].size() != 2)
		return false;
	for (int c = 0; c < 2; ++c) {
		const json &cam = status["cameras"][c];
		const json &k = cam["source_counters"];
		out[c].open = k.is_object();
		out[c].frames = out[c].open ? k.value("frames", uint64_t(0)) : 0;
		out[c].gaps = out[c].open ? k.value("sequence_gaps", uint64_t(0)) : 0;
		out[c].deviceGaps = out[c].open ? k.value("device_gaps", uint64_t(0)) : 0;
		// Absent counts as lost by calibd: a driver that does not tell cannot pass.
		out[c].starved = out[c].open ? k.value("starved", out[c].gaps) : 0;
		out[c].emptyMin = out[c].open ? k.value("empty_buffers_min", uint64_t(0)) : 0;
		out[c].skipped = cam["frames"].value("skipped", uint64_t(0));
		out[c].processed = cam["frames"].value("processed", uint64_t(0));
	}
	return true;
}

std::string writeConfig(const std::string nodes[2], const std::string &query)
{
	fs::remove_all(kDir);
	fs::create_directories(fs::path(kDir) / "state");
	const std::string cfg = std::string(kDir) + "/calibd.yaml";
	std::ofstream out(cfg);
	out << "socket: " << kDir << "/control.sock\nstate_dir: " << kDir << "/state\nlog: { level: warn }\ncameras:\n";
	const char *names[2] = { "left", "right" };
	for (int c = 0; c < 2; ++c)
		out << "  - name: " << names[c] << "\n    source: \"v4l2:" << nodes[c] << query
		    << "\"\n    pattern: \"chessboard:9x6:0.025\"\n";
	out << "rigs:\n  - name: pair\n    cameras: [left, right]\n    sync_tolerance_ms: 16\n";
	return cfg;
}

pid_t startDaemon(const std::string &cfg)
{
	const pid_t pid = ::fork();
	if (pid == 0) {
		const std::string log = std::string(kDir) + "/calibd.log";
		if (!std::freopen(log.c_str(), "w", stderr))
			::_exit(126);
		::execl(kCalibd, kCalibd, "--config", cfg.c_str(), nullptr);
		::_exit(127);
	}
	return pid;
}

// SIGTERM, then SIGKILL if it has not exited within `seconds`. Its exit status.
int stopDaemon(pid_t pid, double seconds)
{
	::kill(pid, SIGTERM);
	int status = 0;
	const double t0 = monotonicSeconds();
	while (::waitpid(pid, &status, WNOHANG) == 0) {
		if (monotonicSeconds() - t0 > seconds) {
			::kill(pid, SIGKILL);
			::waitpid(pid, &status, 0);
			return -1;
		}
		std::this_thread::sleep_for(std::chrono::milliseconds(50));
	}
	return status;
}

std::string logTail()
{
	std::ifstream in(std::string(kDir) + "/calibd.log");
	std::string all((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
	return all.size() > 300 ? all.substr(all.size() - 300) : all;
}

// Appends each camera's figures to *detail; false when a source restarted or stalled.
bool describeRun(const std::string nodes[2], const CameraCounts before[2], const CameraCounts after[2],
		 double window, std::string *detail, uint64_t *starved)
{
	auto u = [](uint64_t v) { return static_cast<unsigned long long>(v); };
	for (int c = 0; c < 2; ++c) {
		const CameraCounts &a = after[c], &b = before[c];
		const uint64_t frames = a.frames - b.frames, gaps = a.gaps - b.gaps;
		char line[320];
		std::snprintf(line, sizeof(line),
			      " %s: %llu delivered (%.1f fps), %llu lost at the driver (%.1f %%; the device's %llu, "
			      "starved of buffers %llu since start, fewest empty buffers %llu), detector looked at %llu, "
			      "skipped %llu;",
			      nodes[c].c_str(), u(frames), frames / window, u(gaps),
			      frames + gaps ? 100.0 * gaps / (frames + gaps) : 0.0, u(a.deviceGaps - b.deviceGaps),
			      u(a.starved), u(a.emptyMin), u(a.processed - b.processed), u(a.skipped - b.skipped));
		note(line);
		*detail += line;
		if (a.frames < b.frames || frames < 10) {
			*detail = "the source restarted or stalled: " + *detail;
			return false;
		}
		*starved += a.starved;
	}
	return true;
}

bool checkExit(int exitStatus, std::string *detail)
{
	*detail += " daemon exit " + std::to_string(WIFEXITED(exitStatus) ? WEXITSTATUS(exitStatus) : -1) + ";";
	if (exitStatus < 0 || !WIFEXITED(exitStatus) || WEXITSTATUS(exitStatus) != 0) {
		*detail = "the daemon did not stop cleanly on SIGTERM: " + *detail + " " + logTail();
		return false;
	}
	return true;
}

// One setting of the two cameras: the daemon's URI query and vivid's input.
struct Mode {
	const char *label;
	const char *query;
	bool hdmi720p30; // the HDMI input at CEA 720p30 timings, else the webcam input
	double seconds;
};

// Both cameras' figures over `seconds` of a streaming daemon, and whether it passed;
// *starved: the frames calibd lost since the streams started.
bool runDaemon(const std::string nodes[2], const Mode &mode, std::string *detail, uint64_t *starved)
{
	const v4l2_dv_timings hd30 = V4L2_DV_BT_CEA_1280X720P30;
	for (int c = 0; c < 2; ++c) {
		const std::string &node = nodes[c];
		const int r = mode.hdmi720p30 ? selectHdmiInput(node, hd30) : setInput(node, 0);
		if (r < 0) {
			*detail = node + ": " + (mode.hdmi720p30 ? "HDMI input at 1280x720p30: " : "webcam input: ") +
				  std::strerror(-r);
			return false;
		}
	}
	const std::string socketPath = std::string(kDir) + "/control.sock";
	const pid_t pid = startDaemon(writeConfig(nodes, mode.query));
	const json statusReq = { { "v", 1 }, { "cmd", "status" } };
	CameraCounts before[2], after[2];
	// Streaming on both, past their first second (start-up, first detections).
	bool streaming = false;
	const double t0 = monotonicSeconds();
	int early = 0;
	while (!streaming && monotonicSeconds() - t0 < scaled(60.0)) {
		std::this_thread::sleep_for(std::chrono::milliseconds(200));
		if (pid < 0 || ::waitpid(pid, &early, WNOHANG) != 0) {
			*detail = "the daemon exited at start (status " + std::to_string(early) + "): " + logTail();
			return false;
		}
		streaming = readCounts(request(socketPath, statusReq), before) && before[0].frames >= 30 &&
			    before[1].frames >= 30;
	}
	if (!streaming) {
		stopDaemon(pid, scaled(10.0));
		*detail = "the daemon did not stream both cameras within " + std::to_string(scaled(60.0)) + " s: " + logTail();
		return false;
	}
	const double m0 = monotonicSeconds();
	const CpuTimes cpu0 = cpuTimes();
	std::this_thread::sleep_for(std::chrono::duration<double>(mode.seconds));
	const CpuTimes cpu1 = cpuTimes();
	const bool read = readCounts(request(socketPath, statusReq), after);
	const double window = monotonicSeconds() - m0;
	const int exitStatus = stopDaemon(pid, scaled(10.0));
	for (int c = 0; c < 2; ++c)
		setInput(nodes[c], 0);
	if (!read) {
		*detail = "no status from the daemon after " + std::to_string(mode.seconds) + " s: " + logTail();
		return false;
	}
	*detail = std::string("calibd daemon, rig of two cameras at ") + mode.label + ", " +
		  std::to_string(int(mode.seconds)) + " s (guest " + cpuBusy(cpu0, cpu1) + "):";
	return describeRun(nodes, before, after, window, detail, starved) && checkExit(exitStatus, detail);
}

// The events of a `watch` connection, a line at a time.
class Watch {
public:
	explicit Watch(const std::string &socketPath) : fd_(::socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0))
	{
		sockaddr_un addr {};
		addr.sun_family = AF_UNIX;
		std::strncpy(addr.sun_path, socketPath.c_str(), sizeof(addr.sun_path) - 1);
		timeval tv { 1, 0 };
		::setsockopt(fd_.get(), SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof(tv));
		const std::string line = json({ { "v", 1 }, { "cmd", "watch" } }).dump() + "\n";
		ok_ = fd_ && ::connect(fd_.get(), reinterpret_cast<sockaddr *>(&addr), sizeof(addr)) == 0 &&
		      ::send(fd_.get(), line.data(), line.size(), MSG_NOSIGNAL) == ssize_t(line.size());
	}
	bool ok() const { return ok_; }
	// The first event for which `match` holds within `seconds`; null when none came.
	template <typename Match> json waitFor(double seconds, Match match)
	{
		const double t0 = monotonicSeconds();
		while (monotonicSeconds() - t0 < seconds) {
			const size_t nl = in_.find('\n');
			if (nl != std::string::npos) {
				const json e = json::parse(in_.substr(0, nl), nullptr, false);
				in_.erase(0, nl + 1);
				if (e.is_object() && e.contains("event") && match(e))
					return e;
				continue;
			}
			char buf[8192];
			const ssize_t n = ::recv(fd_.get(), buf, sizeof(buf), 0);
			if (n == 0)
				return nullptr;
			if (n > 0)
				in_.append(buf, size_t(n));
		}
		return nullptr;
	}

private:
	UniqueFd fd_;
	bool ok_ = false;
	std::string in_;
};

// One instant both cameras saw, as the rig's journal holds it: a 9x6 board.
std::string seedInstant()
{
	json views = json::array();
	for (const char *camera : { "left", "right" }) {
		std::vector<float> xy;
		for (int y = 0; y < 6; ++y)
			for (int x = 0; x < 9; ++x) {
				xy.push_back(100.f + 40.f * x + (camera[0] == 'r' ? -30.f : 0.f));
				xy.push_back(120.f + 40.f * y);
			}
		views.push_back({ { "camera", camera }, { "frame", "seed" }, { "t", 1000 }, { "size", { 640, 480 } },
				  { "corners", xy }, { "ids", json::array() } });
	}
	return json({ { "id", 0 }, { "t", 1000 }, { "views", views } }).dump() + "\n";
}

std::string readAll(const std::string &path)
{
	std::ifstream in(path);
	return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

json rigCamera(const json &rig, const char *name)
{
	if (rig.is_object() && rig["cameras"].is_array())
		for (const json &c : rig["cameras"])
			if (c.value("name", "") == name)
				return c;
	return nullptr;
}

json rigStatus(const std::string &socketPath)
{
	const json r = request(socketPath, { { "v", 1 }, { "cmd", "rig" }, { "rig", "pair" }, { "action", "status" } });
	return r.is_object() && r.value("ok", false) ? r["rig"] : json();
}

// After the unplug: the rig's event naming right as reconnecting, then right
// capturing again with its frames going on. "" or what failed.
std::string followReconnect(const std::string nodes[2], const std::string &socketPath, Watch *watch,
			    std::string *seen)
{
	CameraCounts before[2];
	if (!readCounts(request(socketPath, { { "v", 1 }, { "cmd", "status" } }), before))
		return "no status before the unplug";
	if (int r = setControlByName(nodes[1], "disconnect", 1); r < 0)
		return "setting vivid's disconnect control on " + nodes[1] + " failed: " + std::strerror(-r);
	const json away = watch->waitFor(scaled(20.0), [](const json &e) {
		return e["event"] == "rig" && rigCamera(e["rig"], "right").value("camera_state", "") == "reconnecting";
	});
	if (away.is_null())
		return "no rig event with right reconnecting within " + std::to_string(scaled(20.0)) + " s of the unplug";
	const std::string attention = away["rig"].value("attention", std::string());
	*seen = "the rig's event: '" + attention + "'";
	if (attention.rfind("right is reconnecting", 0) != 0 || attention.find("left") != std::string::npos)
		return "the rig's attention does not name right alone: " + *seen;
	const double t0 = monotonicSeconds();
	for (;;) {
		std::this_thread::sleep_for(std::chrono::milliseconds(200));
		const json rig = rigStatus(socketPath);
		CameraCounts now[2];
		if (rig.is_object() && rig["attention"].is_null() &&
		    rigCamera(rig, "right").value("camera_state", "") == "capturing" &&
		    readCounts(request(socketPath, { { "v", 1 }, { "cmd", "status" } }), now) && now[1].frames >= 10)
			return "";
		if (monotonicSeconds() - t0 > scaled(30.0))
			return "right did not come back capturing within " + std::to_string(scaled(30.0)) + " s: " +
			       rig.dump().substr(0, 300) + " " + logTail();
	}
}

// The guest's calibd and the rig's two vivid cameras; nullopt, or the result
// to return (skipped without calibd, failed without the cameras).
std::optional<int> findRigCameras(std::string nodes[2])
{
	if (::access(kCalibd, X_OK) != 0)
		return result(kSkip, std::string(kCalibd) + " is not in the guest (run_kernel_tests.sh --calibd BIN)");
	nodes[0] = vividCapture(0);
	nodes[1] = vividCapture(1);
	if (nodes[0].empty() || nodes[1].empty())
		return result(kFail, "two vivid instances expected (n_devs=2)");
	return std::nullopt;
}

} // namespace

// A rig's camera that vanishes mid-session (vivid's `disconnect` control on
// the right camera, as a USB camera unplugged): the rig's event and status name
// it while it reconnects, the rig's journaled instant stays (in `views` and on
// disk), and once it is back both cameras capture and the rig says nothing more.
int testRigDaemonDisconnect()
{
	std::string nodes[2];
	if (const std::optional<int> r = findRigCameras(nodes))
		return *r;
	for (const std::string &node : nodes)
		if (int r = setInput(node, 0); r < 0)
			return result(kFail, node + ": webcam input: " + std::strerror(-r));
	const std::string cfg = writeConfig(nodes, "?width=640&height=480&fps=15&format=YUYV");
	const std::string journal = std::string(kDir) + "/state/rig-pair.jsonl";
	std::ofstream(journal) << seedInstant();
	const std::string journalBefore = readAll(journal);
	const std::string socketPath = std::string(kDir) + "/control.sock";
	const pid_t pid = startDaemon(cfg);
	std::string failure, seen;
	CameraCounts counts[2];
	const double t0 = monotonicSeconds();
	while (!(readCounts(request(socketPath, { { "v", 1 }, { "cmd", "status" } }), counts) && counts[0].frames >= 5 &&
		 counts[1].frames >= 5)) {
		if (monotonicSeconds() - t0 > scaled(60.0)) {
			failure = "the daemon did not stream both cameras: " + logTail();
			break;
		}
		std::this_thread::sleep_for(std::chrono::milliseconds(200));
	}
	Watch watch(socketPath);
	if (failure.empty() && !watch.ok())
		failure = "cannot watch the daemon's events";
	if (failure.empty())
		failure = followReconnect(nodes, socketPath, &watch, &seen);
	const json views = request(socketPath, { { "v", 1 }, { "cmd", "rig" }, { "rig", "pair" }, { "action", "views" } });
	const int exitStatus = stopDaemon(pid, scaled(10.0));
	if (!failure.empty())
		return result(kFail, failure);
	if (!views.is_object() || !views["instants"].is_array() || views["instants"].size() != 1 ||
	    views["instants"][0].value("id", -1) != 0)
		return result(kFail, "the journaled instant is not in the rig's views after the reconnect: " + views.dump());
	if (readAll(journal) != journalBefore)
		return result(kFail, "the rig's journal changed: " + readAll(journal));
	std::string detail = "right unplugged and back; " + seen + "; the instant kept;";
	if (!checkExit(exitStatus, &detail))
		return result(kFail, detail);
	return result(kPass, detail);
}

int benchRigDaemon()
{
	std::string nodes[2];
	if (const std::optional<int> r = findRigCameras(nodes))
		return *r;
	// The buffers calibd asks for by default (defaultBufferCount: 8 at 30 fps). With
	// four, the daemon's capture threads, sharing the guest's one busy CPU with
	// detection, were at times late to dequeue until the driver had no empty buffer
	// left, and lost frames.
	static const Mode modes[] = {
		{ "YUYV 1280x720 @30 fps (default buffers)", "?width=1280&height=720&fps=30&format=YUYV", true, 4.0 },
	};
	std::string all;
	uint64_t starved = 0;
	for (const Mode &mode : modes) {
		std::string detail;
		if (!runDaemon(nodes, mode, &detail, &starved))
			return result(kFail, detail);
		all += (all.empty() ? "" : " ") + detail;
	}
	if (starved > 0)
		return result(kFail, std::to_string(starved) + " frames lost with no empty buffer in the driver: " + all);
	return result(kPass, all);
}

} // namespace calibd::ktest
