// calibd_ktest: the driver tests that run inside the qemu guest (see run_kernel_tests.sh).
// Usage: calibd_ktest <test> [data dir]; exit 0 pass, 1 fail, 77 skip; the last
// "DETAIL:" line is the result's detail. `calibd_ktest speed` prints the time of a
// fixed workload (ms) and how many times slower than an idle guest that is.

#include <cstdio>
#include <cstring>
#include <functional>
#include <map>
#include <string>

#include <spdlog/spdlog.h>

#include "ktest_util.h"

namespace calibd::ktest {
int testCapture(const std::string &format, int width, int height);
int testLoopback(const std::string &dataDir);
int testDisconnect();
int testBadInput();
#ifdef CALIBD_KTEST_LIBCAMERA
int testLibcamera();
#endif
int testRigPairing();
int benchLiveCapture();
int benchRigCapture();
int benchRigDaemon();
int testRigDaemonDisconnect();
} // namespace calibd::ktest

int main(int argc, char **argv)
{
	using namespace calibd::ktest;
	const std::string data = argc > 2 ? argv[2] : "/data/opencv-left";
	const std::map<std::string, std::function<int()>> tests = {
		{ "v4l2_capture_yuyv_640x480", [] { return testCapture("YUYV", 640, 480); } },
		{ "v4l2_capture_yuyv_1280x720", [] { return testCapture("YUYV", 1280, 720); } },
		{ "v4l2_capture_nv12_640x480", [] { return testCapture("NV12", 640, 480); } },
		{ "v4l2_capture_grey_1280x720", [] { return testCapture("GREY", 1280, 720); } },
		{ "v4l2_loopback_calibration", [&] { return testLoopback(data); } },
		{ "v4l2_disconnect_reconnect", [] { return testDisconnect(); } },
		{ "v4l2_bad_input", [] { return testBadInput(); } },
#ifdef CALIBD_KTEST_LIBCAMERA
		{ "libcamera_vimc_capture", [] { return testLibcamera(); } },
#endif
		{ "v4l2_rig_pairing", [] { return testRigPairing(); } },
		{ "bench_live_capture", [] { return benchLiveCapture(); } },
		{ "bench_rig_720p30", [] { return benchRigCapture(); } },
		{ "bench_rig_daemon", [] { return benchRigDaemon(); } },
		{ "v4l2_rig_daemon_disconnect", [] { return testRigDaemonDisconnect(); } },
	};
	if (argc >= 2 && std::strcmp(argv[1], "speed") == 0) {
		// "<workload ms> <time scale>": the guest init scales each test's timeout by it.
		double ms = 0.0;
		const double scale = measuredTimeScale(&ms);
		std::printf("%.1f %.2f\n", ms, scale);
		return 0;
	}
	if (argc < 2 || std::strcmp(argv[1], "list") == 0) {
		for (const auto &[name, fn] : tests)
			std::printf("%s\n", name.c_str());
		return argc < 2 ? 2 : 0;
	}
	auto it = tests.find(argv[1]);
	if (it == tests.end()) {
		std::fprintf(stderr, "calibd_ktest: unknown test '%s' (try 'list')\n", argv[1]);
		return 2;
	}
	spdlog::set_level(spdlog::level::info);
	return it->second();
}
