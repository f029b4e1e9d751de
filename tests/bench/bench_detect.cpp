// Detection time per 1280x720 frame: our Detector (a live stream's options: search on a
// 640-wide copy, a quick check first, 40 ms deadline) beside plain
// cv::findChessboardCorners (default flags, full resolution) on the same frames:
//   board   — the 13 opencv-left images upscaled to 1280x720;
//   blank   — board-less frames: flat grey, sensor noise, a smooth gradient;
//   clutter — board-less scenes of random rectangles, lines, text and circles,
//             plus blurred boards (sigma 6 px), the frames that make the classic
//             detector slow.
// Prints median and max per class, and how often each found a board / timed out.
// Plain OpenCV is timed on all board frames but only a few cluttered ones (it
// takes seconds each; on noise frames minutes) and none of the blank ones.
//   gopro   — the 24 real GoPro HERO3+ fisheye frames (1000x750, 15x9 board),
//             live options: detection, refinement and the grid check per frame.
// Then the refinement alone (cornerSubPix, the saddle fit and the grid check)
// of the 54 corners of each 1280x720 board frame.
// ChArUco, 1280x720, our Detector (live options: marker search on a copy at
// most maxSearchWidth wide under the frame's deadline, corners interpolated,
// refined and checked at full resolution) beside OpenCV's plain ChArUco
// pipeline (detectMarkers at full resolution + interpolateCornersCharuco):
//   charuco   — a rendered 12x9 board (DICT_5X5_100), whole and partly out of view;
//   caliscope — the 24 real frames of an inverted 4x5 board;
//   c-none    — the blank and cluttered frames above, no board.
// Targets: <= 8 ms median with a board, <= 10 ms median and <= 40 ms max without;
// refinement of 54 corners <= 2 ms; ChArUco <= 10 ms median with a board,
// <= 40 ms max.
//
// --tracking: Google Benchmark rows instead, on a rendered hand-held sequence
// (a 9x6 board moved between three poses, 24 frames a leg, blur and noise,
// played back and forth) at 1280x720 and 1920x1080, each iteration one frame:
// calibd's detection path
// with tracking (BoardTracker, the search when it loses the board), calibd's
// search alone, and plain findChessboardCorners + cornerSubPix 11x11. Counters:
// the median and p95 of the frames' times in ms, the fraction of frames found
// and followed. Targets: tracking <= 2 ms median at 1280x720, <= 3 ms at
// 1920x1080. The ChArUco rows do the same on a hand-held 12x9 ChArUco board
// at 1280x720 (the ChArUco rows' board and camera): calibd with tracking (by
// ids), its search alone, and plain detectMarkers + interpolateCornersCharuco;
// counters also the corners a frame found. Target: tracking <= 3 ms median.
// Take the median over repetitions:
//   bench_detect --tracking --benchmark_repetitions=5 --benchmark_report_aggregates_only=true
//
//   bench_detect [--quick] [--charuco] [--aprilgrid] | --tracking [benchmark flags]
//   (--charuco, --aprilgrid: the ChArUco or AprilGrid rows only)
// --budget-ms=N sets the detector's time budget (default 40 ms, a live
// stream's): under a profiler that slows everything, e.g.
//   valgrind --tool=callgrind --toggle-collect='calibd::BoardTracker::track*'
//     bench_detect --budget-ms=100000 --tracking --benchmark_filter=CharucoTracking
// counts the instructions of the frames followed, the same on every run.

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <dirent.h>
#include <ctime>
#include <functional>
#include <string>
#include <thread>
#include <vector>

#include <benchmark/benchmark.h>
#include <opencv2/aruco/charuco.hpp>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "board_tracker.h"
#include "charuco.h"
#include "corner_integrity.h"
#include "corner_refine.h"
#include "detector.h"
#include "renderer.h"

using namespace calibd;

namespace {

using Clock = std::chrono::steady_clock;

double budgetMs = 0.0; // --budget-ms: 0 keeps a live stream's

// The options of a live stream's detector and tracker in calibd (DetectionWorker).
DetectorOptions live()
{
	DetectorOptions o = liveStreamOptions({});
	if (budgetMs > 0.0)
		o.timeBudgetMs = budgetMs;
	return o;
}

double cpuMs()
{
	timespec ts{};
	clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
	return ts.tv_sec * 1e3 + ts.tv_nsec * 1e-6;
}

struct Stats {
	std::vector<double> ms;
	std::vector<double> cpu; // process CPU time (all threads): what the frame cost, load aside
	int found = 0;
	int timeouts = 0;

	double median() const
	{
		std::vector<double> v = ms;
		std::sort(v.begin(), v.end());
		const size_t n = v.size();
		return n == 0 ? 0.0 : (n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]));
	}
	double max() const { return ms.empty() ? 0.0 : *std::max_element(ms.begin(), ms.end()); }
	double cpuMedian() const
	{
		std::vector<double> v = cpu;
		std::sort(v.begin(), v.end());
		return v.empty() ? 0.0 : v[v.size() / 2];
	}
};

cv::Mat clutter(cv::RNG &rng, cv::Size size)
{
	cv::Mat img(size, CV_8UC1, cv::Scalar(rng.uniform(60, 200)));
	for (int i = 0; i < 60; ++i) {
		const cv::Point a(rng.uniform(0, size.width), rng.uniform(0, size.height));
		const cv::Point b(rng.uniform(0, size.width), rng.uniform(0, size.height));
		const cv::Scalar c(rng.uniform(0, 256));
		switch (rng.uniform(0, 4)) {
		case 0:
			cv::rectangle(img, a, a + cv::Point(rng.uniform(10, 200), rng.uniform(10, 200)), c, cv::FILLED);
			break;
		case 1:
			cv::line(img, a, b, c, rng.uniform(1, 6), cv::LINE_AA);
			break;
		case 2:
			cv::putText(img, "calibd 0123 ABC", a, cv::FONT_HERSHEY_SIMPLEX, rng.uniform(0.5, 3.0), c,
				    rng.uniform(1, 4), cv::LINE_AA);
			break;
		default:
			cv::circle(img, a, rng.uniform(5, 80), c, rng.uniform(-1, 5), cv::LINE_AA);
		}
	}
	// Small checker-like patches: square blobs that pass a quick look.
	for (int i = 0; i < 6; ++i) {
		const cv::Point o(rng.uniform(0, size.width - 120), rng.uniform(0, size.height - 120));
		const int s = rng.uniform(12, 30);
		for (int y = 0; y < 3; ++y)
			for (int x = 0; x < 3; ++x)
				if ((x + y) % 2 == 0)
					cv::rectangle(img, o + cv::Point(x * s, y * s), o + cv::Point((x + 1) * s, (y + 1) * s),
						      cv::Scalar(20), cv::FILLED);
	}
	cv::Mat noise(size, CV_8UC1);
	rng.fill(noise, cv::RNG::NORMAL, 0, 6);
	cv::add(img, noise, img);
	return img;
}

// CPU time of the calling thread: what a single-threaded step costs, however
// busy the machine is.
double threadCpuMs(const std::function<void()> &f)
{
	timespec a{}, b{};
	clock_gettime(CLOCK_THREAD_CPUTIME_ID, &a);
	f();
	clock_gettime(CLOCK_THREAD_CPUTIME_ID, &b);
	return (b.tv_sec - a.tv_sec) * 1e3 + (b.tv_nsec - a.tv_nsec) * 1e-6;
}

double runMs(const std::function<void()> &f)
{
	const auto t0 = Clock::now();
	f();
	return std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
}

void report(const char *what, const Stats &ours, const Stats &plain)
{
	std::printf("%-8s %6zu | %8.2f %8.2f %8.2f %6d %6d | %6zu %8.2f %8.2f %6d\n", what, ours.ms.size(),
		    ours.median(), ours.max(), ours.cpuMedian(), ours.found, ours.timeouts, plain.ms.size(),
		    plain.median(), plain.max(), plain.found);
}

struct CharucoStats {
	Stats rendered, renderedPlain, real, realPlain, none, nonePlain;
};

// Our detector on every frame `reps` times, each from idle (its searches of
// the previous frame ended): wall and CPU time, boards found, timeouts.
void timeIdleDetector(const PatternSpec &p, const std::vector<cv::Mat> &frames, int reps, Stats *ours)
{
	const Detector det(p, live());
	for (int r = 0; r < reps; ++r)
		for (const auto &f : frames) {
			for (int i = 0; i < 20000 && det.searching(); ++i)
				std::this_thread::sleep_for(std::chrono::milliseconds(1));
			Detection d;
			const double c0 = cpuMs();
			ours->ms.push_back(runMs([&] { d = det.detect(f); }));
			ours->cpu.push_back(cpuMs() - c0);
			ours->found += d.found;
			ours->timeouts += d.failure == Detection::Failure::Timeout;
		}
}

// One ChArUco class: ours from an idle detector on every frame `reps` times,
// plain OpenCV once per frame (on the inverted image for an inverted board).
void benchCharucoFrames(const PatternSpec &p, const std::vector<cv::Mat> &frames, int reps, Stats *ours,
			Stats *plain)
{
	timeIdleDetector(p, frames, reps, ours);
	const auto board = makeCharucoBoard(p);
	for (const auto &f : frames) {
		std::vector<std::vector<cv::Point2f>> mc, rejected;
		std::vector<int> mi, ci;
		std::vector<cv::Point2f> cc;
		const double c0 = cpuMs();
		plain->ms.push_back(runMs([&] {
			cv::aruco::detectMarkers(p.inverted ? cv::Mat(255 - f) : f, board->dictionary, mc, mi,
						 cv::aruco::DetectorParameters::create(), rejected);
			if (!mi.empty())
				cv::aruco::interpolateCornersCharuco(mc, mi, f, board, cc, ci);
		}));
		plain->cpu.push_back(cpuMs() - c0);
		plain->found += ci.size() >= 6;
	}
}

// The rendered rows' camera (1280x720, mild barrel distortion) and sensor
// (a little blur and noise).
CameraModel benchCamera()
{
	return CameraModel::fromOpenCv(cv::Matx33d(900.0, 0.0, 642.3, 0.0, 903.5, 358.7, 0.0, 0.0, 1.0),
				       { -0.08, 0.02, 0.0, 0.0, 0.0 }, cv::Size(1280, 720));
}

RenderOptions benchSensor()
{
	RenderOptions ro;
	ro.blurSigma = 0.6;
	ro.noiseSigma = 2.0;
	return ro;
}

// Rendered 1280x720 frames of a 12x9 ChArUco board (whole, and partly out
// of view at the image's edges), the real caliscope frames, and board-less ones.
CharucoStats benchCharuco(const std::vector<cv::Mat> &cluttered, const std::vector<cv::Mat> &blank, int reps)
{
	CharucoStats s;
	std::string err;
	const PatternSpec p = *PatternSpec::parse("charuco:12x9:0.04:0.03:DICT_5X5_100", &err);
	const CameraModel cam = benchCamera();
	const Renderer renderer(cam, benchSensor());
	const BoardImage texture = drawBoard(p, 120);
	std::vector<RtCamBoard> poses = generatePoses(cam, p, 12, 7);
	for (size_t i = 0; i < 6 && i < poses.size(); ++i) {
		RtCamBoard q = poses[i];
		q.tvec[i % 2] += (i % 4 < 2 ? 0.25 : -0.25) * q.tvec[2];
		poses.push_back(q);
	}
	std::vector<cv::Mat> rendered;
	for (size_t i = 0; i < poses.size(); ++i)
		rendered.push_back(renderer.renderTexture(texture, p, poses[i], 100 + i).image);
	benchCharucoFrames(p, rendered, reps, &s.rendered, &s.renderedPlain);

	std::vector<cv::Mat> real;
	for (int i = 0; i <= 46; i += 2) {
		char name[64];
		std::snprintf(name, sizeof(name), "/caliscope-charuco-720p/frame_%03d.png", i);
		const cv::Mat f = cv::imread(std::string(CALIBD_TEST_DATA) + name, cv::IMREAD_GRAYSCALE);
		if (!f.empty())
			real.push_back(f);
	}
	const PatternSpec caliscope = *PatternSpec::parse("charuco:4x5:0.054:0.0405:DICT_4X4_1000:inverted", &err);
	benchCharucoFrames(caliscope, real, reps, &s.real, &s.realPlain);

	std::vector<cv::Mat> none = blank;
	none.insert(none.end(), cluttered.begin(), cluttered.end());
	benchCharucoFrames(p, none, reps, &s.none, &s.nonePlain);
	return s;
}

void reportCharuco(const CharucoStats &cs)
{
	std::printf("ChArUco at 1280x720 (plain: detectMarkers at full resolution + interpolateCornersCharuco, 1 run)\n");
	report("charuco", cs.rendered, cs.renderedPlain);
	report("calisc.", cs.real, cs.realPlain);
	report("c-none", cs.none, cs.nonePlain);
	Stats withBoard = cs.rendered;
	withBoard.ms.insert(withBoard.ms.end(), cs.real.ms.begin(), cs.real.ms.end());
	Stats plainBoard = cs.renderedPlain;
	plainBoard.ms.insert(plainBoard.ms.end(), cs.realPlain.ms.begin(), cs.realPlain.ms.end());
	Stats all = withBoard;
	all.ms.insert(all.ms.end(), cs.none.ms.begin(), cs.none.ms.end());
	plainBoard.cpu.insert(plainBoard.cpu.end(), cs.realPlain.cpu.begin(), cs.realPlain.cpu.end());
	withBoard.cpu.insert(withBoard.cpu.end(), cs.real.cpu.begin(), cs.real.cpu.end());
	std::printf("ChArUco targets: board median %.2f <= 10 ms %s (plain %.2f, ratio %.2f; cpu %.2f vs %.2f, "
		    "ratio %.2f), max %.2f <= 40 ms %s\n",
		    withBoard.median(), withBoard.median() <= 10.0 ? "ok" : "MISSED", plainBoard.median(),
		    withBoard.median() / plainBoard.median(), withBoard.cpuMedian(), plainBoard.cpuMedian(),
		    withBoard.cpuMedian() / plainBoard.cpuMedian(), all.max(), all.max() <= 40.0 ? "ok" : "MISSED");
}

// Plain detectMarkers with the AprilTag dictionary at full resolution, once
// a frame, with OpenCV's parameters or (`gridDetectors`) those AprilgridDetector
// sets (thresholds of 3 and 13 px windows, candidates of 16 px a side and more):
// its times, and in *tags the grid's tags it read.
Stats plainAprilTags(const std::vector<cv::Mat> &frames, bool gridDetectors, int gridTags, int *tags)
{
	const auto dict = cv::aruco::getPredefinedDictionary(cv::aruco::DICT_APRILTAG_36h11);
	auto params = cv::aruco::DetectorParameters::create();
	params->markerBorderBits = PatternSpec::kAprilgridBorderBits;
	if (gridDetectors) {
		params->adaptiveThreshWinSizeMax = 13;
		params->minMarkerPerimeterRate = 0.05;
	}
	Stats st;
	for (const auto &f : frames) {
		std::vector<std::vector<cv::Point2f>> mc;
		std::vector<int> mi;
		st.ms.push_back(runMs([&] { cv::aruco::detectMarkers(f, dict, mc, mi, params); }));
		st.found += mi.size() >= 2;
		*tags += static_cast<int>(std::count_if(mi.begin(), mi.end(), [&](int id) { return id < gridTags; }));
	}
	return st;
}

// Kalibr's 6x6 AprilGrid rendered at 1280x720 in 12 poses (4 cm tags, 45-80 px
// across): ours from an idle detector, beside plain detectMarkers with the AprilTag
// dictionary at full resolution. Target: median <= 10 ms.
void benchAprilgrid(int reps)
{
	std::string err;
	const PatternSpec p = *PatternSpec::parse("aprilgrid:6x6:0.04:0.3", &err);
	const CameraModel cam = benchCamera();
	const Renderer renderer(cam, benchSensor());
	std::vector<cv::Mat> frames;
	const std::vector<RtCamBoard> poses = generatePoses(cam, p, 12, 7);
	for (size_t i = 0; i < poses.size(); ++i)
		frames.push_back(renderer.render(p, poses[i], 100 + i).image);
	Stats ours;
	timeIdleDetector(p, frames, reps, &ours);
	int tagsDefault = 0, tagsNarrow = 0;
	const Stats plain = plainAprilTags(frames, false, p.markerCount(), &tagsDefault);
	const Stats narrow = plainAprilTags(frames, true, p.markerCount(), &tagsNarrow);
	std::printf("AprilGrid 6x6 at 1280x720 (plain: detectMarkers, DICT_APRILTAG_36h11, full resolution, 1 run)\n");
	report("aprilgr", ours, plain);
	std::printf("plain detectMarkers: median %.2f ms, %d of %zu tags read (OpenCV's 3, 13, 23 px thresholds); "
		    "%.2f ms, %d tags (the grid detector's parameters)\n",
		    plain.median(), tagsDefault, frames.size() * p.markerCount(), narrow.median(), tagsNarrow);
	std::printf("AprilGrid target: median %.2f <= 10 ms %s (plain %.2f)\n", ours.median(),
		    ours.median() <= 10.0 ? "ok" : "MISSED", plain.median());
}

} // namespace

namespace {

// A hand-held board at `size` (1280x720 or 1920x1080, the lens scaled with
// it): between three poses, 24 frames a leg, played forwards then backwards so
// that consecutive frames are always neighbours when the iterations wrap.
const std::vector<cv::Mat> &handHeldFrames(int height)
{
	static std::vector<cv::Mat> frames720, frames1080;
	std::vector<cv::Mat> &frames = height == 720 ? frames720 : frames1080;
	if (!frames.empty())
		return frames;
	const double s = height / 720.0;
	const cv::Size size(static_cast<int>(std::lround(1280 * s)), height);
	const CameraModel cam = CameraModel::fromOpenCv(
		cv::Matx33d(900.0 * s, 0.0, 0.5 * size.width + 2.3, 0.0, 903.5 * s, 0.5 * size.height - 1.3, 0.0, 0.0, 1.0),
		{ -0.08, 0.02, 0.0, 0.0, 0.0 }, size);
	std::string err;
	const PatternSpec pattern = *PatternSpec::parse("chessboard:9x6:0.025", &err);
	RenderOptions ro;
	ro.supersample = 2;
	ro.blurSigma = 0.6;
	ro.noiseSigma = 2.0;
	ro.motionSteps = 3;
	const Renderer renderer(cam, ro);
	const std::vector<RtCamBoard> anchors = generatePoses(cam, pattern, 3, 17);
	std::vector<cv::Mat> forwards;
	for (size_t leg = 0; leg + 1 < anchors.size(); ++leg)
		for (int i = 0; i < 24; ++i) {
			const RtCamBoard a = lerpPose(anchors[leg], anchors[leg + 1], i / 24.0);
			const RtCamBoard b = lerpPose(anchors[leg], anchors[leg + 1], (i + 0.5) / 24.0);
			forwards.push_back(renderer.render(pattern, a, 7 + forwards.size(), &b).image);
		}
	frames = forwards;
	for (size_t i = forwards.size() - 1; i-- > 1;)
		frames.push_back(forwards[i]);
	return frames;
}

const PatternSpec &board96()
{
	static const PatternSpec p = [] {
		std::string err;
		return *PatternSpec::parse("chessboard:9x6:0.025", &err);
	}();
	return p;
}

// A frame's detection in a benchmark: (frame, sequence number) -> the corners
// found (0: none) and whether the board was followed.
using DetectFrame = std::function<std::pair<size_t, bool>(const cv::Mat &, uint64_t)>;

// Runs DETECT_FRAME on FRAMES, one frame an iteration, with the frames' time,
// the share found and followed and the corners a found frame as counters.
void runFrames(benchmark::State &state, const std::vector<cv::Mat> &frames, const DetectFrame &detectFrame)
{
	std::vector<double> ms;
	uint64_t sequence = 0;
	int found = 0, tracked = 0;
	size_t corners = 0;
	for (auto _ : state) {
		const cv::Mat &f = frames[sequence % frames.size()];
		std::pair<size_t, bool> r;
		ms.push_back(runMs([&] { r = detectFrame(f, sequence); }));
		found += r.first > 0;
		corners += r.first;
		tracked += r.second;
		++sequence;
	}
	std::sort(ms.begin(), ms.end());
	const double n = static_cast<double>(ms.size());
	state.counters["median_ms"] = ms[ms.size() / 2];
	state.counters["p95_ms"] = ms[std::min(ms.size() - 1, static_cast<size_t>(0.95 * n))];
	state.counters["found"] = found / n;
	state.counters["followed"] = tracked / n;
	state.counters["corners"] = found ? static_cast<double>(corners) / found : 0.0;
}

// The chessboard's hand-held frames at the height of the benchmark's argument.
void runSequence(benchmark::State &state, const DetectFrame &detectFrame)
{
	runFrames(state, handHeldFrames(static_cast<int>(state.range(0))), detectFrame);
}

void BM_CalibdTracking(benchmark::State &state)
{
	const Detector detector(board96(), live());
	BoardTracker tracker(board96(), live());
	runSequence(state, [&](const cv::Mat &f, uint64_t sequence) {
		Detection d = tracker.track(f, sequence);
		if (!d.found)
			d = detector.detect(f);
		d.sequence = sequence;
		tracker.update(f, d);
		return std::make_pair(d.found ? d.corners.size() : 0, d.tracked);
	});
}
BENCHMARK(BM_CalibdTracking)->Arg(720)->Arg(1080)->Unit(benchmark::kMillisecond)->UseRealTime()->MeasureProcessCPUTime()->Iterations(400);

// Following one still frame: what a held board costs a frame (thread CPU).
void BM_CalibdTrackingStill(benchmark::State &state)
{
	const cv::Mat &f = handHeldFrames(static_cast<int>(state.range(0)))[0];
	const Detector detector(board96(), live());
	BoardTracker tracker(board96(), live());
	Detection d = detector.detect(f);
	uint64_t sequence = 0;
	for (auto _ : state) {
		d.sequence = sequence++;
		tracker.update(f, d);
		d = tracker.track(f, sequence);
		if (!d.found)
			state.SkipWithError("lost the still board");
	}
}
BENCHMARK(BM_CalibdTrackingStill)->Arg(720)->Arg(1080)->Unit(benchmark::kMillisecond)->MeasureProcessCPUTime();

// The ChArUco rows' board (bench --charuco's): 12x9 squares, DICT_5X5_100.
const PatternSpec &charuco129()
{
	static const PatternSpec p = [] {
		std::string err;
		return *PatternSpec::parse("charuco:12x9:0.04:0.03:DICT_5X5_100", &err);
	}();
	return p;
}

// A hand-held ChArUco board at 1280x720 (the ChArUco rows' camera and board,
// rendered as a texture): between three poses, 24 frames a leg, each frame
// motion-blurred over half its step, played forwards then backwards.
const std::vector<cv::Mat> &charucoHandHeldFrames()
{
	static std::vector<cv::Mat> frames;
	if (!frames.empty())
		return frames;
	const CameraModel cam = benchCamera();
	RenderOptions ro = benchSensor();
	ro.supersample = 2;
	const Renderer renderer(cam, ro);
	const BoardImage texture = drawBoard(charuco129(), 120);
	const std::vector<RtCamBoard> anchors = generatePoses(cam, charuco129(), 3, 17);
	std::vector<cv::Mat> forwards;
	for (size_t leg = 0; leg + 1 < anchors.size(); ++leg)
		for (int i = 0; i < 24; ++i) {
			const RtCamBoard a = lerpPose(anchors[leg], anchors[leg + 1], i / 24.0);
			const RtCamBoard b = lerpPose(anchors[leg], anchors[leg + 1], (i + 0.5) / 24.0);
			forwards.push_back(renderer.renderTexture(texture, charuco129(), a, 7 + forwards.size(), &b).image);
		}
	frames = forwards;
	for (size_t i = forwards.size() - 1; i-- > 1;)
		frames.push_back(forwards[i]);
	return frames;
}

// The ChArUco board's hand-held frames.
void runCharucoSequence(benchmark::State &state, const DetectFrame &detectFrame)
{
	runFrames(state, charucoHandHeldFrames(), detectFrame);
}

void BM_CalibdCharucoTracking(benchmark::State &state)
{
	const Detector detector(charuco129(), live());
	BoardTracker tracker(charuco129(), live()); // a ChArUco board is followed by default
	runCharucoSequence(state, [&](const cv::Mat &f, uint64_t sequence) {
		Detection d = tracker.track(f, sequence);
		if (!d.found)
			d = detector.detect(f);
		d.sequence = sequence;
		tracker.update(f, d);
		return std::make_pair(d.found ? d.corners.size() : 0, d.tracked);
	});
}
BENCHMARK(BM_CalibdCharucoTracking)->Unit(benchmark::kMillisecond)->UseRealTime()->MeasureProcessCPUTime()->Iterations(400);

void BM_CalibdCharucoSearch(benchmark::State &state)
{
	const Detector detector(charuco129(), live());
	runCharucoSequence(state, [&](const cv::Mat &f, uint64_t) {
		const Detection d = detector.detect(f);
		return std::make_pair(d.found ? d.corners.size() : 0, false);
	});
}
BENCHMARK(BM_CalibdCharucoSearch)->Unit(benchmark::kMillisecond)->UseRealTime()->MeasureProcessCPUTime()->Iterations(200);

// OpenCV's plain ChArUco pipeline: detectMarkers at full resolution, then
// interpolateCornersCharuco (its own cornerSubPix).
void BM_OpenCvCharuco(benchmark::State &state)
{
	const auto board = makeCharucoBoard(charuco129());
	runCharucoSequence(state, [&](const cv::Mat &f, uint64_t) {
		std::vector<std::vector<cv::Point2f>> mc, rejected;
		std::vector<int> mi, ci;
		std::vector<cv::Point2f> cc;
		cv::aruco::detectMarkers(f, board->dictionary, mc, mi, cv::aruco::DetectorParameters::create(), rejected);
		if (!mi.empty())
			cv::aruco::interpolateCornersCharuco(mc, mi, f, board, cc, ci);
		return std::make_pair(ci.size() >= 6 ? ci.size() : 0, false);
	});
}
BENCHMARK(BM_OpenCvCharuco)->Unit(benchmark::kMillisecond)->UseRealTime()->MeasureProcessCPUTime()->Iterations(200);

void BM_CalibdSearch(benchmark::State &state)
{
	const Detector detector(board96(), live());
	runSequence(state, [&](const cv::Mat &f, uint64_t) {
		const Detection d = detector.detect(f);
		return std::make_pair(d.found ? d.corners.size() : 0, false);
	});
}
BENCHMARK(BM_CalibdSearch)->Arg(720)->Arg(1080)->Unit(benchmark::kMillisecond)->UseRealTime()->MeasureProcessCPUTime()->Iterations(200);

void BM_OpenCvFindCornerSubPix(benchmark::State &state)
{
	runSequence(state, [&](const cv::Mat &f, uint64_t) {
		std::vector<cv::Point2f> corners;
		const bool found = cv::findChessboardCorners(f, board96().size(), corners);
		if (found)
			cv::cornerSubPix(f, corners, cv::Size(11, 11), cv::Size(-1, -1),
					 cv::TermCriteria(cv::TermCriteria::EPS | cv::TermCriteria::COUNT, 30, 0.001));
		return std::make_pair(found ? corners.size() : 0, false);
	});
}
BENCHMARK(BM_OpenCvFindCornerSubPix)->Arg(720)->Arg(1080)->Unit(benchmark::kMillisecond)->UseRealTime()->MeasureProcessCPUTime()->Iterations(48);

} // namespace

int main(int argc, char **argv)
{
	bool quick = false, charucoOnly = false, aprilgridOnly = false;
	for (int i = 1; i < argc; ++i)
		if (std::strncmp(argv[i], "--budget-ms=", 12) == 0) {
			budgetMs = std::atof(argv[i] + 12);
			std::rotate(argv + i, argv + i + 1, argv + argc);
			--argc;
			--i;
		}
	for (int i = 1; i < argc; ++i)
		if (std::strcmp(argv[i], "--tracking") == 0) {
			std::swap(argv[i], argv[argc - 1]);
			--argc;
			benchmark::Initialize(&argc, argv);
			benchmark::RunSpecifiedBenchmarks();
			benchmark::Shutdown();
			return 0;
		}
	for (int i = 1; i < argc; ++i) {
		quick = quick || std::strcmp(argv[i], "--quick") == 0;
		charucoOnly = charucoOnly || std::strcmp(argv[i], "--charuco") == 0;
		aprilgridOnly = aprilgridOnly || std::strcmp(argv[i], "--aprilgrid") == 0;
	}
	const int reps = quick ? 1 : 3;
	if (aprilgridOnly) {
		benchAprilgrid(reps);
		return 0;
	}
	const cv::Size size(1280, 720);
	const char *names[] = { "left01.jpg", "left02.jpg", "left03.jpg", "left04.jpg", "left05.jpg",
				"left06.jpg", "left07.jpg", "left08.jpg", "left09.jpg", "left11.jpg",
				"left12.jpg", "left13.jpg", "left14.jpg" };

	std::vector<cv::Mat> board, blank, cluttered;
	for (const char *n : names) {
		const cv::Mat img = cv::imread(std::string(CALIBD_TEST_DATA) + "/opencv-left/" + n, cv::IMREAD_GRAYSCALE);
		if (img.empty()) {
			std::fprintf(stderr, "cannot read %s\n", n);
			return 1;
		}
		cv::Mat up;
		cv::resize(img, up, size, 0, 0, cv::INTER_CUBIC);
		board.push_back(up);
	}
	cv::RNG rng(2024);
	for (int i = 0; i < 4; ++i) {
		blank.emplace_back(size, CV_8UC1, cv::Scalar(40 + 50 * i));
		cv::Mat noise(size, CV_8UC1);
		rng.fill(noise, cv::RNG::NORMAL, 128, 10 + 10 * i);
		blank.push_back(noise);
		cv::Mat grad(size, CV_8UC1);
		for (int y = 0; y < size.height; ++y)
			for (int x = 0; x < size.width; ++x)
				grad.at<uint8_t>(y, x) = static_cast<uint8_t>((x * (i + 1) / 7 + y / 5) & 0xff);
		cv::GaussianBlur(grad, grad, cv::Size(0, 0), 3.0);
		blank.push_back(grad);
	}
	const int nClutter = quick ? 10 : 30;
	for (int i = 0; i < nClutter; ++i)
		cluttered.push_back(clutter(rng, size));
	for (int i = 0; i < 13; i += 2) {
		cv::Mat b;
		cv::GaussianBlur(board[i], b, cv::Size(0, 0), 6.0);
		cluttered.push_back(b);
	}

	if (charucoOnly) {
		reportCharuco(benchCharuco(cluttered, blank, reps));
		return 0;
	}

	std::string err;
	const PatternSpec pattern = *PatternSpec::parse("chessboard:9x6:0.025", &err);
	const Detector det(pattern, live());

	std::vector<double> idleWaitMs;
	auto bench = [&](const std::vector<cv::Mat> &frames, Stats *ours, Stats *plain, size_t plainLimit) {
		for (int r = 0; r < reps; ++r)
			for (const auto &f : frames) {
				// Time each frame from an idle detector: frames that arrive while
				// an abandoned search still runs get Timeout at once (counted in
				// the unit tests), which would hide what a frame costs, and an
				// abandoned fallback search would take CPU from the frame timed.
				idleWaitMs.push_back(runMs([&] {
					for (int i = 0; i < 20000 && (det.searching() || det.fallbackSearching()); ++i)
						std::this_thread::sleep_for(std::chrono::milliseconds(1));
				}));
				Detection d;
				const double c0 = cpuMs();
				ours->ms.push_back(runMs([&] { d = det.detect(f); }));
				ours->cpu.push_back(cpuMs() - c0);
				ours->found += d.found;
				ours->timeouts += d.failure == Detection::Failure::Timeout;
			}
		// Plain OpenCV takes seconds (up to minutes on noise) per board-less
		// frame: time it on a few of them only.
		for (size_t i = 0; i < frames.size() && i < plainLimit; ++i) {
			const cv::Mat &f = frames[i];
			std::vector<cv::Point2f> corners;
			bool found = false;
			plain->ms.push_back(runMs([&] { found = cv::findChessboardCorners(f, pattern.size(), corners); }));
			plain->found += found;
		}
	};

	Stats ob, pb, on, pn, oc, pc;
	bench(board, &ob, &pb, board.size());
	bench(blank, &on, &pn, 0);
	bench(cluttered, &oc, &pc, quick ? 2 : 6);

	// The real fisheye frames, through a detector for their 15x9 board.
	std::vector<cv::Mat> gopro;
	const std::string goproDir = std::string(CALIBD_TEST_DATA) + "/gopro-hero3plus-fisheye";
	if (DIR *dir = opendir(goproDir.c_str())) {
		std::vector<std::string> files;
		while (dirent *e = readdir(dir))
			if (std::strstr(e->d_name, ".JPG"))
				files.push_back(goproDir + "/" + e->d_name);
		closedir(dir);
		std::sort(files.begin(), files.end());
		for (const auto &f : files)
			gopro.push_back(cv::imread(f, cv::IMREAD_GRAYSCALE));
	}
	Stats og, pg;
	{
		const PatternSpec p15 = *PatternSpec::parse("chessboard:15x9:0.026", &err);
		const Detector det15(p15, live());
		for (int r = 0; r < reps; ++r)
			for (const auto &f : gopro) {
				for (int i = 0; i < 20000 && (det15.searching() || det15.fallbackSearching()); ++i)
					std::this_thread::sleep_for(std::chrono::milliseconds(1));
				Detection d;
				const double c0 = cpuMs();
				og.ms.push_back(runMs([&] { d = det15.detect(f); }));
				og.cpu.push_back(cpuMs() - c0);
				og.found += d.found;
				og.timeouts += d.failure == Detection::Failure::Timeout;
			}
		for (const auto &f : gopro) {
			std::vector<cv::Point2f> corners;
			bool found = false;
			pg.ms.push_back(runMs([&] {
				found = cv::findChessboardCorners(f, p15.size(), corners);
				if (found)
					cv::cornerSubPix(f, corners, cv::Size(11, 11), cv::Size(-1, -1),
							 cv::TermCriteria(cv::TermCriteria::EPS | cv::TermCriteria::COUNT, 30, 0.001));
			}));
			pg.found += found;
		}
	}

	// Refinement alone: from the corners found, moved by up to a pixel (an
	// estimate from the downscaled search), with and without the saddle fit.
	Stats refineFit, refineSubPix, gridCheck;
	{
		cv::RNG jitter(5);
		for (const auto &f : board) {
			const Detection d = det.detect(f);
			if (!d.found)
				continue;
			for (int r = 0; r < 5 * reps; ++r) {
				std::vector<cv::Point2f> start = d.corners;
				for (auto &c : start)
					c += cv::Point2f(jitter.uniform(-1.f, 1.f), jitter.uniform(-1.f, 1.f));
				CornerRefineOptions ro;
				std::vector<int> w = fitHalfWindows(start, 9, 6, f.size(), ro);
				std::vector<cv::Point2f> c = start;
				refineFit.ms.push_back(threadCpuMs([&] { refineCorners(f, 9, 6, w, ro, &c); }));
				gridCheck.ms.push_back(threadCpuMs([&] {
					enforceGrid(f, 9, 6, start, ro, GridCheckOptions{}, &w, &c);
				}));
				ro.saddleFit = false;
				c = start;
				refineSubPix.ms.push_back(threadCpuMs([&] { refineCorners(f, 9, 6, w, ro, &c); }));
			}
		}
	}

	std::printf("1280x720 frames, detection time per frame in ms (ours: %d runs per frame; "
		    "plain: cv::findChessboardCorners, default flags, full resolution, 1 run)\n",
		    reps);
	std::printf("%-8s %6s | %8s %8s %8s %6s %6s | %6s %8s %8s %6s\n", "class", "runs", "median", "max",
		    "cpu med", "found", "t/out", "plain", "median", "max", "found");
	report("board", ob, pb);
	report("blank", on, pn);
	report("clutter", oc, pc);
	std::printf("1000x750 real fisheye frames (15x9 board); plain: findChessboardCorners + cornerSubPix 11x11\n");
	report("gopro", og, pg);
	std::printf("refinement of 54 corners at 1280x720 (thread CPU time): cornerSubPix + saddle fit median %.3f ms (max %.3f), "
		    "cornerSubPix alone %.3f ms, grid check %.3f ms (max %.3f); target <= 2 ms %s\n",
		    refineFit.median(), refineFit.max(), refineSubPix.median(), gridCheck.median(), gridCheck.max(),
		    refineFit.median() <= 2.0 ? "ok" : "MISSED");
	const CharucoStats cs = benchCharuco(cluttered, blank, reps);

	Stats none = on;
	none.ms.insert(none.ms.end(), oc.ms.begin(), oc.ms.end());
	std::printf("longest wait for an abandoned search to end before the next frame: %.0f ms\n",
		    *std::max_element(idleWaitMs.begin(), idleWaitMs.end()));
	std::printf("targets: board median %.2f <= 8 ms %s; no board median %.2f <= 10 ms %s, max %.2f <= 40 ms %s\n",
		    ob.median(), ob.median() <= 8.0 ? "ok" : "MISSED", none.median(),
		    none.median() <= 10.0 ? "ok" : "MISSED", none.max(), none.max() <= 40.0 ? "ok" : "MISSED");
	reportCharuco(cs);
	return 0;
}
