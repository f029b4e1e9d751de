// Full calibration solve vs. cv::calibrateCamera on the same synthetic corners
// (9x6 board, 1280x720, 0.3 px noise), and the warm-started re-solve after one
// more view, at several view counts. Prints medians of several runs.
//
//   bench_solve [--quick]

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <functional>
#include <vector>

#include <opencv2/calib3d.hpp>

#include "calibrator.h"
#include "renderer.h"

using namespace calibd;

namespace {

double median(std::vector<double> v)
{
	std::sort(v.begin(), v.end());
	const size_t n = v.size();
	return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

double timeMs(const std::function<void()> &f)
{
	const auto t0 = std::chrono::steady_clock::now();
	f();
	return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

} // namespace

int main(int argc, char **argv)
{
	const bool quick = argc > 1 && std::strcmp(argv[1], "--quick") == 0;
	const CameraModel cam = CameraModel::fromOpenCv(cv::Matx33d(900.0, 0.0, 642.3, 0.0, 903.5, 358.7, 0.0, 0.0, 1.0),
							{ -0.25, 0.08, 0.0012, -0.0007, -0.01 }, { 1280, 720 });
	PatternSpec pattern;
	pattern.cols = 9;
	pattern.rows = 6;
	pattern.squareSize = 0.025;

	std::vector<cv::Point3f> board;
	for (const auto &p : pattern.boardPoints())
		board.emplace_back(p.x, p.y, p.z);

	std::printf("%6s %12s %12s %8s %10s %10s %14s\n", "views", "ours ms", "opencv ms", "ratio", "ours rms",
		    "opencv rms", "incremental ms");
	for (int n : { 10, 40, 200 }) {
		const auto poses = generatePoses(cam, pattern, n + 1, 1234 + n);
		if (static_cast<int>(poses.size()) != n + 1) {
			std::fprintf(stderr, "pose generator gave %zu poses\n", poses.size());
			return 1;
		}
		const auto all = syntheticObservations(cam, pattern, poses, 0.3, 99);
		const std::vector<ViewObservation> views(all.begin(), all.begin() + n);

		const int runsOurs = quick ? 3 : 9;
		const int runsCv = quick ? 1 : (n >= 200 ? 3 : 5);
		Calibrator calibrator;
		CalibrationError err;
		std::optional<Calibration> ours;
		std::vector<double> tOurs;
		for (int r = 0; r < runsOurs; ++r)
			tOurs.push_back(timeMs([&] { ours = calibrator.calibrate(pattern, cam.imageSize, views, &err); }));
		if (!ours) {
			std::fprintf(stderr, "calibration failed: %s\n", err.message.c_str());
			return 1;
		}

		std::vector<std::vector<cv::Point3f>> obj(n, board);
		std::vector<std::vector<cv::Point2f>> img;
		for (const auto &v : views)
			img.push_back(v.imagePoints);
		double cvRms = 0.0;
		std::vector<double> tCv;
		for (int r = 0; r < runsCv; ++r) {
			tCv.push_back(timeMs([&] {
				cv::Mat K, dist;
				std::vector<cv::Mat> rv, tv;
				cvRms = cv::calibrateCamera(obj, img, cam.imageSize, K, dist, rv, tv);
			}));
		}

		// Incremental: the previous result on n views, re-solved with one more.
		std::vector<double> tInc;
		if (n >= 40) {
			std::optional<Calibration> next;
			for (int r = 0; r < runsOurs; ++r)
				tInc.push_back(timeMs([&] {
					next = calibrator.calibrate(pattern, cam.imageSize, all, &err, &*ours);
				}));
			if (!next || !next->summary.warmStarted) {
				std::fprintf(stderr, "warm re-solve failed: %s\n", err.message.c_str());
				return 1;
			}
		}
		const double mo = median(tOurs), mc = median(tCv);
		char inc[32] = "-";
		if (!tInc.empty())
			std::snprintf(inc, sizeof(inc), "%.2f", median(tInc));
		std::printf("%6d %12.2f %12.2f %8.4f %10.6f %10.6f %14s   (%s)\n", n, mo, mc, mo / mc, ours->rms, cvRms, inc,
			    ours->summary.brief().c_str());
		std::fflush(stdout);
	}
	return 0;
}
