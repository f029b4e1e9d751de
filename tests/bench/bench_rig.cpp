// The rig's joint solve (2 cameras, 40 instants, 9x6 board, 640x480, 0.2 px noise)
// beside cv::stereoCalibrate on the same corners (intrinsics free, from
// calibrateCamera's), and a re-solve after one more instant warm-started from
// the last result. The joint solve starts from each camera's own calibration
// and its board poses, as the CLI's --once --rig gives them.
// Thread CPU time, medians of several runs, in one run; and the joint solve's
// minor page faults (fresh memory mapped in: part of its CPU time). calibd's
// solves run on a thread of their own, as the daemon's rig session does (and so
// from the allocator's arena of that thread); `--same-thread` runs them on the
// main thread beside stereoCalibrate, whose freed memory the allocator gives back
// to the kernel and the next solve maps in again (about 290 pages, 3 ms).
// The process keeps freed memory as calibd does (keepFreedMemory()); with
// `--allocator-defaults` it does not, and each solve maps its Jacobian in again.
//
//   bench_rig [--quick] [--same-thread] [--allocator-defaults]

#include <algorithm>
#include <condition_variable>
#include <functional>
#include <mutex>
#include <thread>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <sys/resource.h>
#include <random>
#include <string>
#include <vector>

#include <opencv2/calib3d.hpp>

#include "calibrator.h"
#include "memory_policy.h"
#include "renderer.h"
#include "rig_calibration.h"

using namespace calibd;

namespace {

double threadCpuMs()
{
	timespec ts{};
	clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
	return ts.tv_sec * 1e3 + ts.tv_nsec * 1e-6;
}

// Minor page faults of this thread so far: fresh memory the kernel maps in.
double minorFaults()
{
	rusage ru{};
	getrusage(RUSAGE_THREAD, &ru);
	return double(ru.ru_minflt);
}

double median(std::vector<double> v)
{
	std::sort(v.begin(), v.end());
	return v[v.size() / 2];
}

// One thread that runs what it is given, one job at a time, as the daemon's
// rig session thread runs its solves; run() returns once the job has.
class SolveThread {
public:
	SolveThread() : thread_([this] { loop(); }) {}
	~SolveThread()
	{
		{
			std::lock_guard lock(mutex_);
			stop_ = true;
		}
		cv_.notify_all();
		thread_.join();
	}
	void run(const std::function<void()> &job)
	{
		std::unique_lock lock(mutex_);
		job_ = &job;
		cv_.notify_all();
		cv_.wait(lock, [this] { return job_ == nullptr; });
	}

private:
	void loop()
	{
		std::unique_lock lock(mutex_);
		for (;;) {
			cv_.wait(lock, [this] { return stop_ || job_ != nullptr; });
			if (stop_)
				return;
			(*job_)();
			job_ = nullptr;
			cv_.notify_all();
		}
	}
	std::mutex mutex_;
	std::condition_variable cv_;
	const std::function<void()> *job_ = nullptr;
	bool stop_ = false;
	std::thread thread_;
};

struct Scene {
	PatternSpec pattern;
	std::vector<CameraModel> truth;
	std::vector<std::vector<cv::Point2f>> left, right; // per instant, both see the board
};

Scene scene(int instants)
{
	Scene s;
	std::string error;
	s.pattern = *PatternSpec::parse("chessboard:9x6:0.03", &error);
	s.truth = { CameraModel::fromOpenCv(cv::Matx33d(610.0, 0, 322.0, 0, 608.0, 241.0, 0, 0, 1),
					    { -0.21, 0.05, 0.0004, -0.0003, 0.0 }, { 640, 480 }),
		    CameraModel::fromOpenCv(cv::Matx33d(596.0, 0, 316.5, 0, 597.5, 244.0, 0, 0, 1),
					    { -0.18, 0.03, -0.0002, 0.0005, 0.0 }, { 640, 480 }) };
	const RtCamBoard rightFromLeft{ cv::Vec3d(0.010, -0.035, 0.006), cv::Vec3d(-0.12, 0.002, 0.003) };
	std::mt19937 rng(5);
	std::normal_distribution<float> noise(0.0f, 0.2f);
	PoseSetOptions po;
	po.maxCoverage = 0.3;
	for (const RtCamBoard &pose : generatePoses(s.truth[0], s.pattern, 3 * instants, 3, po)) {
		auto l = projectBoard(s.truth[0], s.pattern, pose);
		auto r = projectBoard(s.truth[1], s.pattern, composePoses(rightFromLeft, pose));
		const auto inside = [](const std::vector<cv::Point2f> &v) {
			return std::all_of(v.begin(), v.end(), [](const cv::Point2f &p) {
				return p.x > 5 && p.y > 5 && p.x < 634 && p.y < 474;
			});
		};
		if (!inside(l) || !inside(r))
			continue;
		for (auto *v : { &l, &r })
			for (cv::Point2f &p : *v)
				p += cv::Point2f(noise(rng), noise(rng));
		s.left.push_back(l);
		s.right.push_back(r);
		if (int(s.left.size()) == instants)
			break;
	}
	return s;
}

// The first `count` instants' views; each with its board pose from its camera's
// own calibration where that calibration used it (as the CLI's --once --rig
// passes them), so the start solves PnP only for the others.
std::vector<RigView> views(const Scene &s, size_t count, const std::vector<Calibration> &own)
{
	std::vector<RigView> v;
	for (size_t i = 0; i < count; ++i)
		for (int c = 0; c < 2; ++c) {
			RigView rv{ c, int(i), { std::to_string(i), c ? s.right[i] : s.left[i], {} } };
			const auto &names = own[c].viewNames;
			const auto at = std::find(names.begin(), names.end(), rv.view.name) - names.begin();
			if (at < long(names.size()))
				rv.rtCamBoard = own[c].poses[at];
			v.push_back(std::move(rv));
		}
	return v;
}

Calibration alone(const Scene &s, const std::vector<std::vector<cv::Point2f>> &corners)
{
	std::vector<ViewObservation> obs;
	for (size_t i = 0; i < corners.size(); ++i)
		obs.push_back({ std::to_string(i), corners[i], {} });
	CalibrationError err;
	return *Calibrator().calibrate(s.pattern, { 640, 480 }, obs, &err);
}

double stereoCalibrateMs(const Scene &s)
{
	std::vector<cv::Point3f> pts;
	for (const cv::Point3d &p : s.pattern.boardPoints())
		pts.emplace_back(float(p.x), float(p.y), 0.0f);
	const std::vector<std::vector<cv::Point3f>> obj(s.left.size(), pts);
	cv::Mat K1, D1, K2, D2, R, T, E, F, rv, tv;
	cv::calibrateCamera(obj, s.left, { 640, 480 }, K1, D1, rv, tv);
	cv::calibrateCamera(obj, s.right, { 640, 480 }, K2, D2, rv, tv);
	const double t0 = threadCpuMs();
	cv::stereoCalibrate(obj, s.left, s.right, K1, D1, K2, D2, { 640, 480 }, R, T, E, F, cv::CALIB_USE_INTRINSIC_GUESS);
	return threadCpuMs() - t0;
}

} // namespace

int main(int argc, char **argv)
{
	bool quick = false, sameThread = false, defaults = false;
	for (int i = 1; i < argc; ++i) {
		quick |= std::strcmp(argv[i], "--quick") == 0;
		sameThread |= std::strcmp(argv[i], "--same-thread") == 0;
		defaults |= std::strcmp(argv[i], "--allocator-defaults") == 0;
	}
	if (!defaults)
		keepFreedMemory();
	const int runs = quick ? 3 : 9;
	const Scene s = scene(41);
	if (s.left.size() < 41) {
		fprintf(stderr, "bench_rig: only %zu instants\n", s.left.size());
		return 1;
	}
	std::vector<std::vector<cv::Point2f>> left40(s.left.begin(), s.left.begin() + 40),
		right40(s.right.begin(), s.right.begin() + 40);
	const std::vector<Calibration> own = { alone(s, left40), alone(s, right40) };
	const std::vector<CameraModel> start = { own[0].model, own[1].model };
	std::vector<double> ours, incremental, opencv, faults;
	SolveThread solver;
	auto onSolver = [&](const std::function<void()> &job) { sameThread ? job() : solver.run(job); };
	for (int r = 0; r < runs; ++r) {
		bool ok = true;
		onSolver([&] {
			CalibrationError err;
			RigCalibratorOptions o;
			o.computeCovariance = getenv("NOCOV") == nullptr;
			const double f0 = minorFaults();
			double t0 = threadCpuMs();
			const auto rig = calibrateRig(s.pattern, start, views(s, 40, own), o, &err);
			ours.push_back(threadCpuMs() - t0);
			faults.push_back(minorFaults() - f0);
			if (!rig) {
				ok = false;
				return;
			}
			// One more instant, warm-started from the last result (as the
			// daemon's rig session re-solves).
			RigWarmStart warm{ rig->cameras, rig->rtCamRef, {} };
			for (const RtCamBoard &b : rig->rtRefBoard)
				warm.rtRefBoard.push_back(b);
			t0 = threadCpuMs();
			ok = calibrateRig(s.pattern, start, views(s, 41, own), o, &err, &warm).has_value();
			incremental.push_back(threadCpuMs() - t0);
		});
		if (!ok)
			return 1;
		opencv.push_back(stereoCalibrateMs(s));
	}
	const double a = median(ours), b = median(opencv), c = median(incremental);
	printf("rig solve, 2 cameras x 40 instants: calibd %.2f ms, cv::stereoCalibrate %.2f ms (ratio %.3f); "
	       "re-solve at 41: %.2f ms (CPU, medians of %d); the solve's minor page faults: %.0f (%s, %s)\n",
	       a, b, a / b, c, runs, median(faults), sameThread ? "the main thread" : "a solver thread",
	       defaults ? "the allocator's defaults" : "freed memory kept");
	return 0;
}
