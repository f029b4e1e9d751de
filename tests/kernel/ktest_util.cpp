#include "ktest_util.h"

#include <fcntl.h>
#include <linux/v4l2-dv-timings.h>
#include <linux/videodev2.h>
#include <sys/ioctl.h>
#include <time.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "unique_fd.h"
#include "v4l2_device.h"
#include "v4l2_options.h"

namespace calibd::ktest {

int result(int code, const std::string &detail)
{
	std::printf("DETAIL: %s\n", detail.c_str());
	std::fflush(stdout);
	return code;
}

void note(const std::string &line)
{
	std::printf("  %s\n", line.c_str());
	std::fflush(stdout);
}

bool findVivid(VividNodes *nodes, int instance)
{
	*nodes = {};
	char bus[32];
	std::snprintf(bus, sizeof(bus), "platform:vivid-%03d", instance);
	for (int i = 0; i < 64; ++i) {
		const std::string node = "/dev/video" + std::to_string(i);
		V4l2Device dev;
		V4l2Caps caps;
		if (dev.open(node) < 0 || dev.queryCaps(&caps) < 0 || caps.driver != "vivid" || caps.busInfo != bus)
			continue;
		if ((caps.deviceCaps & V4L2_CAP_VIDEO_CAPTURE) && nodes->capture.empty())
			nodes->capture = node;
		if ((caps.deviceCaps & V4L2_CAP_VIDEO_OUTPUT) && nodes->output.empty())
			nodes->output = node;
	}
	return !nodes->capture.empty() && (instance > 0 || !nodes->output.empty());
}

std::string vividCapture(int instance)
{
	VividNodes nodes;
	return findVivid(&nodes, instance) ? nodes.capture : std::string();
}

namespace {

int rawIoctl(const std::string &node, unsigned long req, void *arg)
{
	UniqueFd fd(::open(node.c_str(), O_RDWR | O_NONBLOCK | O_CLOEXEC));
	if (!fd)
		return -errno;
	int r;
	do {
		r = ::ioctl(fd.get(), req, arg);
	} while (r < 0 && errno == EINTR);
	return r < 0 ? -errno : 0;
}

} // namespace

int setInput(const std::string &node, unsigned input)
{
	int i = static_cast<int>(input);
	return rawIoctl(node, VIDIOC_S_INPUT, &i);
}

int setOutput(const std::string &node, unsigned output)
{
	int o = static_cast<int>(output);
	return rawIoctl(node, VIDIOC_S_OUTPUT, &o);
}

int setDvTimings640x480(const std::string &node, bool output)
{
	(void)output;
	v4l2_dv_timings t = V4L2_DV_BT_CEA_640X480P59_94;
	return rawIoctl(node, VIDIOC_S_DV_TIMINGS, &t);
}

int selectHdmiInput(const std::string &node, const v4l2_dv_timings &timings)
{
	UniqueFd fd(::open(node.c_str(), O_RDWR | O_NONBLOCK | O_CLOEXEC));
	if (!fd)
		return -errno;
	auto xioctl = [&](unsigned long req, void *arg) {
		int r;
		do {
			r = ::ioctl(fd.get(), req, arg);
		} while (r < 0 && errno == EINTR);
		return r < 0 ? -errno : 0;
	};
	for (int i = 0; i < 16; ++i) {
		v4l2_input in {};
		in.index = static_cast<unsigned>(i);
		if (int r = xioctl(VIDIOC_ENUMINPUT, &in); r < 0)
			return r == -EINVAL ? -ENOENT : r;
		if (in.capabilities & V4L2_IN_CAP_DV_TIMINGS) {
			v4l2_dv_timings t = timings;
			if (int r = xioctl(VIDIOC_S_INPUT, &i); r < 0)
				return r;
			return xioctl(VIDIOC_S_DV_TIMINGS, &t);
		}
	}
	return -ENOENT;
}

int setControlByName(const std::string &node, const std::string &name, int32_t value)
{
	V4l2Device dev;
	if (int r = dev.open(node); r < 0)
		return r;
	std::vector<V4l2Control> controls;
	dev.queryControls(&controls);
	for (const V4l2Control &c : controls)
		if (c.name == name)
			return dev.setControl(c.id, value);
	return -ENOENT;
}

void resetVivid(const VividNodes &nodes)
{
	setControlByName(nodes.capture, "loop_video", 0);
	setInput(nodes.capture, 0);
}

int64_t monotonicNowNs()
{
	timespec ts {};
	clock_gettime(CLOCK_MONOTONIC, &ts);
	return int64_t(ts.tv_sec) * 1000000000 + ts.tv_nsec;
}

CpuTimes cpuTimes()
{
	CpuTimes t;
	t.seconds = monotonicSeconds();
	FILE *f = std::fopen("/proc/stat", "r");
	if (!f)
		return t;
	unsigned long long v[5] = {};
	if (std::fscanf(f, "cpu %llu %llu %llu %llu %llu", &v[0], &v[1], &v[2], &v[3], &v[4]) == 5)
		t.idleTicks = v[3] + v[4];
	std::fclose(f);
	return t;
}

std::string cpuBusy(const CpuTimes &from, const CpuTimes &to)
{
	const double ticks = (to.seconds - from.seconds) * double(::sysconf(_SC_CLK_TCK)) *
			     double(std::max(1L, ::sysconf(_SC_NPROCESSORS_ONLN)));
	if (ticks <= 0 || to.idleTicks < from.idleTicks)
		return "CPU load unknown";
	const double busy = 1.0 - double(to.idleTicks - from.idleTicks) / ticks;
	char out[48];
	std::snprintf(out, sizeof(out), "CPU busy %.0f %%", 100.0 * std::clamp(busy, 0.0, 1.0));
	return out;
}

double monotonicSeconds()
{
	timespec ts {};
	clock_gettime(CLOCK_MONOTONIC, &ts);
	return ts.tv_sec + ts.tv_nsec * 1e-9;
}

namespace {

// A fixed blur-and-sum workload, the kind of work the tests do (image filtering in
// OpenCV, integer loops), and its time in an idle TCG guest on CI's kind of machine.
constexpr double kIdleWorkloadMs = 30.0;

double timeWorkloadOnce(const cv::Mat &src, cv::Mat *dst)
{
	const double t0 = monotonicSeconds();
	uint64_t sum = 0;
	for (int i = 0; i < 8; ++i) {
		cv::GaussianBlur(src, *dst, cv::Size(5, 5), 1.2);
		sum += static_cast<uint64_t>(cv::sum(*dst)[0]);
	}
	volatile uint64_t sink = sum;
	(void)sink;
	return (monotonicSeconds() - t0) * 1e3;
}

// The median of five runs, after a warm-up.
double workloadMs()
{
	cv::Mat src(480, 640, CV_8UC1), dst;
	cv::randu(src, 0, 255);
	timeWorkloadOnce(src, &dst); // OpenCV's first calls set up its tables and threads
	std::vector<double> runs;
	for (int i = 0; i < 5; ++i)
		runs.push_back(timeWorkloadOnce(src, &dst));
	std::sort(runs.begin(), runs.end());
	return runs[runs.size() / 2];
}

} // namespace

double measuredTimeScale(double *workload)
{
	const double ms = workloadMs();
	if (workload)
		*workload = ms;
	return std::max(1.0, ms / kIdleWorkloadMs);
}

double timeScale()
{
	static const double scale = [] {
		if (const char *env = std::getenv("CALIBD_KTEST_TIME_SCALE")) {
			const double v = std::atof(env);
			if (v >= 1.0)
				return v;
		}
		return measuredTimeScale();
	}();
	return scale;
}

} // namespace calibd::ktest
