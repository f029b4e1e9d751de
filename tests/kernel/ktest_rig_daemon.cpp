// Guest benchmark: the calibd daemon itself running a rig of two 1280x720 30 fps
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

} // namespace

int benchRigDaemon()
{
	if (::access(kCalibd, X_OK) != 0)
		return result(kSkip, std::string(kCalibd) + " is not in the guest (run_kernel_tests.sh --calibd BIN)");
	const std::string nodes[2] = { vividCapture(0), vividCapture(1) };
	if (nodes[0].empty() || nodes[1].empty())
		return result(kFail, "two vivid instances expected (n_devs=2)");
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
