// Full calibration solve vs. cv::calibrateCamera on the same synthetic corners
// (9x6 board, 1280x720, 0.3 px noise), and the warm-started re-solve after one
// more view, at several view counts. Prints medians of several runs.
//
//   bench_solve [--quick] [views] [lens] [auto]    (the parts named, or all)

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <ctime>
#include <functional>
#include <string>
#include <vector>

#include <opencv2/calib3d.hpp>

#include "calibrator.h"
#include "model_selection.h"
#include "renderer.h"

using namespace calibd;

namespace {

double median(std::vector<double> v)
{
	std::sort(v.begin(), v.end());
	const size_t n = v.size();
	return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

double threadCpuMs()
{
	timespec ts{};
	clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
	return ts.tv_sec * 1e3 + ts.tv_nsec * 1e-6;
}

// Wall-clock ms; the calling thread's CPU ms go to *cpu (on a shared, busy
// machine CPU time is the steadier figure; everything here is single-threaded).
double timeMs(const std::function<void()> &f, std::vector<double> *cpu)
{
	const double c0 = threadCpuMs();
	const auto t0 = std::chrono::steady_clock::now();
	f();
	const double wall = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
	cpu->push_back(threadCpuMs() - c0);
	return wall;
}

// How far a warm re-solve stopped from the full solve of the same views: the
// worst intrinsic's difference in its standard deviations, and the worst
// difference over the image of where the two models put the same ray, px.
void printDifference(const Calibrator &calibrator, const PatternSpec &pattern, cv::Size size,
		     const std::vector<ViewObservation> &views, const Calibration &incremental)
{
	CalibrationError err;
	const std::optional<Calibration> full = calibrator.calibrate(pattern, size, views, &err);
	if (!full) {
		std::fprintf(stderr, "full solve failed: %s\n", err.message.c_str());
		return;
	}
	double worstSigma = 0.0;
	for (int i = 0; i < CameraModel::parameterCount(full->model.kind); ++i)
		if (full->stddev[i] > 0.0)
			worstSigma = std::max(worstSigma, std::abs(incremental.model.params[i] - full->model.params[i]) /
								  full->stddev[i]);
	double worstPx = 0.0;
	for (int y = 0; y <= size.height; y += size.height / 8)
		for (int x = 0; x <= size.width; x += size.width / 8) {
			cv::Vec3d ray;
			if (!full->model.unprojectRay({ double(x), double(y) }, &ray))
				continue;
			const cv::Point2d p = incremental.model.project({ ray[0], ray[1], ray[2] });
			worstPx = std::max(worstPx, std::hypot(p.x - x, p.y - y));
		}
	std::printf("       incremental vs full solve: worst %.4f sigma, worst %.5f px\n", worstSigma, worstPx);
}

// The camera of the lens rows (1280x720, fx 700) with `dist`, and their board.
CameraModel benchCamera(LensKind kind, const std::vector<double> &dist)
{
	return CameraModel::fromOpenCv(kind, cv::Matx33d(700.0, 0.0, 641.5, 0.0, 702.0, 359.0, 0.0, 0.0, 1.0), dist,
				       { 1280, 720 });
}

PatternSpec board96()
{
	PatternSpec pattern;
	pattern.cols = 9;
	pattern.rows = 6;
	pattern.squareSize = 0.025;
	return pattern;
}

// The other lens models at 40 views: the full solve beside OpenCV's own fit
// of the model (calibrateCamera with CALIB_RATIONAL_MODEL, fisheye::calibrate
// with RECOMPUTE_EXTRINSIC), and the warm re-solve after one more view.
void benchLens(LensKind kind, const std::vector<double> &dist, bool quick)
{
	const CameraModel cam = benchCamera(kind, dist);
	const PatternSpec pattern = board96();
	const int n = 40;
	const auto poses = generatePoses(cam.lens(), pattern, n + 1, 77);
	if (static_cast<int>(poses.size()) != n + 1) {
		std::fprintf(stderr, "%s: pose generator gave %zu poses\n", lensKindName(kind), poses.size());
		return;
	}
	const auto all = syntheticObservations(cam, pattern, poses, 0.3, 99);
	const std::vector<ViewObservation> views(all.begin(), all.begin() + n);
	CalibratorOptions o;
	o.lens = kind;
	const Calibrator calibrator(o);
	CalibrationError err;
	std::optional<Calibration> ours, next;
	std::vector<double> tOurs, cOurs, tInc, cInc, tCv, cCv;
	const int runs = quick ? 3 : 9;
	for (int r = 0; r < runs; ++r)
		tOurs.push_back(timeMs([&] { ours = calibrator.calibrate(pattern, cam.imageSize, views, &err); }, &cOurs));
	if (!ours) {
		std::fprintf(stderr, "%s: calibration failed: %s\n", lensKindName(kind), err.message.c_str());
		return;
	}
	for (int r = 0; r < runs; ++r)
		tInc.push_back(timeMs([&] { next = calibrator.calibrate(pattern, cam.imageSize, all, &err, &*ours); }, &cInc));
	const std::vector<cv::Point3d> b = pattern.boardPoints();
	for (int r = 0; r < (quick ? 1 : 3); ++r)
		tCv.push_back(timeMs(
			[&] {
				if (kind == LensKind::Fisheye) {
					std::vector<std::vector<cv::Point3d>> obj(n, b);
					std::vector<std::vector<cv::Point2d>> img;
					for (const auto &v : views)
						img.emplace_back(v.imagePoints.begin(), v.imagePoints.end());
					cv::Matx33d K;
					cv::Vec4d D;
					std::vector<cv::Vec3d> rv, tv;
					cv::fisheye::calibrate(obj, img, cam.imageSize, K, D, rv, tv,
							       cv::fisheye::CALIB_RECOMPUTE_EXTRINSIC | cv::fisheye::CALIB_FIX_SKEW);
				} else {
					std::vector<std::vector<cv::Point3f>> obj(n, std::vector<cv::Point3f>(b.begin(), b.end()));
					std::vector<std::vector<cv::Point2f>> img;
					for (const auto &v : views)
						img.push_back(v.imagePoints);
					cv::Mat K, D;
					std::vector<cv::Mat> rv, tv;
					cv::calibrateCamera(obj, img, cam.imageSize, K, D, rv, tv, cv::CALIB_RATIONAL_MODEL);
				}
			},
			&cCv));
	std::printf("%-8s 40 views: ours %.2f (%.2f) ms, OpenCV %.1f (%.1f) ms, ratio %.4f; incremental %.2f (%.2f) ms%s\n",
		    lensKindName(kind), median(tOurs), median(cOurs), median(tCv), median(cCv),
		    median(cOurs) / median(cCv), median(tInc), median(cInc),
		    next && next->summary.warmStarted ? "" : " (not warm)");
	std::printf("       full: %s\n", ours->summary.brief().c_str());
	if (next)
		std::printf("       incremental: %s\n", next->summary.brief().c_str());
	if (next)
		printDifference(calibrator, pattern, cam.imageSize, all, *next);
	std::fflush(stdout);
}

// model: auto at 40 views of a lens of each kind: the selection (each
// candidate fitted on both halves and scored on the other) from cold starts,
// and from the fits of a selection at 32 views (as the pipeline runs it, at
// full solves every 8 views), beside one full solve of the model it chose;
// then the next selection, at 48 views (a candidate carried over at 40 is
// fitted again there), beside one solve at 48.
void benchAuto(LensKind kind, const std::vector<double> &dist, bool quick)
{
	const CameraModel cam = benchCamera(kind, dist);
	const PatternSpec pattern = board96();
	const auto later = syntheticObservations(cam, pattern, generatePoses(cam.lens(), pattern, 48, 77), 0.3, 99);
	const std::vector<ViewObservation> views(later.begin(), later.begin() + 40);
	const std::vector<ViewObservation> earlier(later.begin(), later.begin() + 32);
	ModelSelectionMemory before;
	(void)selectLensModel(CalibratorOptions{}, pattern, cam.imageSize, earlier, nullptr, {}, &before);
	ModelSelection sel, warmSel, nextSel;
	std::vector<double> tSel, cSel, tWarm, cWarm, tOne, cOne, tNext, cNext, tOne48, cOne48;
	const int runs = quick ? 3 : 9;
	for (int r = 0; r < runs; ++r) {
		tSel.push_back(timeMs([&] { sel = selectLensModel(CalibratorOptions{}, pattern, cam.imageSize, views); },
				      &cSel));
		ModelSelectionMemory memory = before;
		tWarm.push_back(timeMs(
			[&] { warmSel = selectLensModel(CalibratorOptions{}, pattern, cam.imageSize, views, nullptr, {}, &memory); },
			&cWarm));
		tNext.push_back(timeMs(
			[&] { nextSel = selectLensModel(CalibratorOptions{}, pattern, cam.imageSize, later, nullptr, {}, &memory); },
			&cNext));
	}
	if (!sel.ran || !warmSel.ran || !nextSel.ran) {
		std::fprintf(stderr, "%s: model selection did not run: %s\n", lensKindName(kind), sel.reason.c_str());
		return;
	}
	CalibratorOptions o;
	o.lens = sel.chosen;
	CalibrationError err;
	for (int r = 0; r < runs; ++r) {
		tOne.push_back(timeMs([&] { (void)Calibrator(o).calibrate(pattern, cam.imageSize, views, &err); }, &cOne));
		tOne48.push_back(
			timeMs([&] { (void)Calibrator(o).calibrate(pattern, cam.imageSize, later, &err); }, &cOne48));
	}
	std::printf("auto on %-8s 40 views: chose %s (from the 32-view fits: %s); one %s solve %.2f (%.2f) ms; "
		    "selection %.2f (%.2f) ms, ratio %.2f; from the 32-view fits %.2f (%.2f) ms, ratio %.2f\n",
		    lensKindName(kind), lensKindName(sel.chosen), lensKindName(warmSel.chosen), lensKindName(sel.chosen),
		    median(tOne), median(cOne), median(tSel), median(cSel), median(cSel) / median(cOne), median(tWarm),
		    median(cWarm), median(cWarm) / median(cOne));
	std::printf("       next, at 48 views: chose %s; selection %.2f (%.2f) ms beside one solve %.2f (%.2f) ms, "
		    "ratio %.2f; the two selections' mean ratio %.2f\n",
		    lensKindName(nextSel.chosen), median(tNext), median(cNext), median(tOne48), median(cOne48),
		    median(cNext) / median(cOne48), 0.5 * (median(cWarm) / median(cOne) + median(cNext) / median(cOne48)));
	for (size_t i = 0; i < sel.candidates.size() && i < warmSel.candidates.size(); ++i)
		std::printf("       %-8s held-out %.4f px cold, %.4f px from the 32-view fits (scored on %d views)\n",
			    lensKindName(sel.candidates[i].kind), sel.candidates[i].heldOutRms,
			    warmSel.candidates[i].heldOutRms, warmSel.candidates[i].views);
	std::fflush(stdout);
}

// The 5-coefficient lens at 10, 40 and 200 views beside calibrateCamera.
int benchViews(bool quick)
{
	const CameraModel cam = CameraModel::fromOpenCv(cv::Matx33d(900.0, 0.0, 642.3, 0.0, 903.5, 358.7, 0.0, 0.0, 1.0),
							{ -0.25, 0.08, 0.0012, -0.0007, -0.01 }, { 1280, 720 });
	const PatternSpec pattern = board96();

	std::vector<cv::Point3f> board;
	for (const auto &p : pattern.boardPoints())
		board.emplace_back(p.x, p.y, p.z);

	std::printf("medians; wall ms (thread CPU ms)\n");
	std::printf("%6s %20s %22s %8s %10s %10s %20s\n", "views", "ours", "calibrateCamera", "ratio", "ours rms",
		    "opencv rms", "incremental");
	for (int n : { 10, 40, 200 }) {
		const auto poses = generatePoses(cam, pattern, n + 1, 1234 + n);
		if (static_cast<int>(poses.size()) != n + 1) {
			std::fprintf(stderr, "pose generator gave %zu poses\n", poses.size());
			return 1;
		}
		const auto all = syntheticObservations(cam, pattern, poses, 0.3, 99);
		const std::vector<ViewObservation> views(all.begin(), all.begin() + n);

		const int runsOurs = quick ? 3 : 9;
		const int runsCv = quick || n >= 200 ? 1 : 5; // calibrateCamera takes ~1.5 min at 200 views
		Calibrator calibrator;
		CalibrationError err;
		std::optional<Calibration> ours;
		std::vector<double> tOurs, cOurs;
		for (int r = 0; r < runsOurs; ++r)
			tOurs.push_back(timeMs([&] { ours = calibrator.calibrate(pattern, cam.imageSize, views, &err); },
					       &cOurs));
		if (!ours) {
			std::fprintf(stderr, "calibration failed: %s\n", err.message.c_str());
			return 1;
		}

		std::vector<std::vector<cv::Point3f>> obj(n, board);
		std::vector<std::vector<cv::Point2f>> img;
		for (const auto &v : views)
			img.push_back(v.imagePoints);
		double cvRms = 0.0;
		std::vector<double> tCv, cCv;
		for (int r = 0; r < runsCv; ++r) {
			tCv.push_back(timeMs(
				[&] {
					cv::Mat K, dist;
					std::vector<cv::Mat> rv, tv;
					cvRms = cv::calibrateCamera(obj, img, cam.imageSize, K, dist, rv, tv);
				},
				&cCv));
		}

		// Incremental: the previous result on n views, re-solved with one more.
		std::vector<double> tInc, cInc;
		std::optional<Calibration> next;
		if (n >= 40) {
			for (int r = 0; r < runsOurs; ++r)
				tInc.push_back(timeMs(
					[&] { next = calibrator.calibrate(pattern, cam.imageSize, all, &err, &*ours); }, &cInc));
			if (!next || !next->summary.warmStarted) {
				std::fprintf(stderr, "warm re-solve failed: %s\n", err.message.c_str());
				return 1;
			}
		}
		const double mo = median(tOurs), mc = median(tCv);
		char inc[48] = "-";
		if (!tInc.empty())
			std::snprintf(inc, sizeof(inc), "%.2f (%.2f)", median(tInc), median(cInc));
		char a[48], b[48];
		std::snprintf(a, sizeof(a), "%.2f (%.2f)", mo, median(cOurs));
		std::snprintf(b, sizeof(b), "%.1f (%.1f)", mc, median(cCv));
		std::printf("%6d %20s %22s %8.4f %10.6f %10.6f %20s\n", n, a, b, median(cOurs) / median(cCv), ours->rms,
			    cvRms, inc);
		std::printf("       full: %s\n", ours->summary.brief().c_str());
		if (next) {
			std::printf("       incremental: %s\n", next->summary.brief().c_str());
			printDifference(calibrator, pattern, cam.imageSize, all, *next);
		}
		std::fflush(stdout);
	}
	return 0;
}

} // namespace

int main(int argc, char **argv)
{
	bool quick = false;
	std::vector<std::string> only;
	for (int i = 1; i < argc; ++i) {
		if (std::strcmp(argv[i], "--quick") == 0)
			quick = true;
		else
			only.emplace_back(argv[i]);
	}
	const auto wanted = [&](const char *part) {
		return only.empty() || std::find(only.begin(), only.end(), part) != only.end();
	};
	const std::vector<double> opencv8 = { 0.3, -0.1, 0.0008, -0.0004, 0.01, 0.55, -0.05, 0.02 };
	const std::vector<double> fisheye = { 0.05, -0.01, 0.002, -0.0005 };
	if (wanted("views") && benchViews(quick) != 0)
		return 1;
	if (wanted("lens")) {
		benchLens(LensKind::OpenCv8, opencv8, quick);
		benchLens(LensKind::Fisheye, fisheye, quick);
	}
	if (wanted("auto")) {
		benchAuto(LensKind::OpenCv5, { -0.25, 0.08, 0.0012, -0.0007, -0.01 }, quick);
		benchAuto(LensKind::OpenCv8, opencv8, quick);
		benchAuto(LensKind::Fisheye, fisheye, quick);
	}
	return 0;
}
