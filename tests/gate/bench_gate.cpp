// Cost of the gate per frame (PoseGate::evaluate), of the assessment after a
// solve, and of the warm-started re-solve after one more kept view, at a given
// number of kept views.

#include <random>

#include <benchmark/benchmark.h>

#include "assessment.h"
#include "calibrator.h"
#include "pose_gate.h"
#include "synthetic_views.h"

using namespace calibd;
using namespace calibd::testing;

namespace {

struct State {
	CameraModel m = trueCamera();
	PatternSpec p = board9x6();
	std::vector<View> kept;
	Calibration calib;
	std::vector<Detection> candidates;

	explicit State(int views)
	{
		std::vector<RtCamBoard> poses;
		for (int i = 0; i < views; i++) {
			const int sx = i % 3 - 1, sy = (i / 3) % 3 - 1;
			const double tx = ((i * 7) % 9 - 4) * 10.0, ty = ((i * 5) % 9 - 4) * 10.0;
			poses.push_back(poseReaching(m, p, sx, sy, 0.35 + 0.02 * (i % 5), tx, ty, (i % 4) * 5.0, 20.0));
			kept.push_back(viewOf(cornersAt(m, p, poses.back()), m.imageSize, i, "v" + std::to_string(i)));
		}
		calib = calibrationFrom(m, p, poses, 0.1);
		for (int i = 0; i < 16; i++)
			candidates.push_back(detectionOf(
				cornersAt(m, p, poseReaching(m, p, i % 3 - 1, i % 2 ? 1 : -1, 0.4, 25.0 - 3 * i, 3 * i - 20, 0, 20)),
				m.imageSize, 1000 + i));
	}
};

void BM_GateEvaluate(benchmark::State &state)
{
	State s(static_cast<int>(state.range(0)));
	const PoseGate gate(s.p, GateOptions{});
	Detection previous = s.candidates[0];
	size_t i = 0;
	for (auto _ : state) {
		const Detection &d = s.candidates[i++ % s.candidates.size()];
		previous.corners = d.corners;
		previous.sequence = d.sequence - 1;
		benchmark::DoNotOptimize(gate.evaluate(d, &previous, s.kept, &s.calib, false));
	}
}
BENCHMARK(BM_GateEvaluate)->Arg(10)->Arg(40)->Arg(100)->Unit(benchmark::kMicrosecond);

// Before an estimate: coverage novelty.
void BM_GateEvaluateNoEstimate(benchmark::State &state)
{
	State s(3);
	const PoseGate gate(s.p, GateOptions{});
	size_t i = 0;
	for (auto _ : state)
		benchmark::DoNotOptimize(gate.evaluate(s.candidates[i++ % s.candidates.size()], nullptr, s.kept, nullptr, false));
}
BENCHMARK(BM_GateEvaluateNoEstimate)->Unit(benchmark::kMicrosecond);

void BM_Assessment(benchmark::State &state)
{
	State s(static_cast<int>(state.range(0)));
	StopOptions o;
	o.targetUncertaintyPx = 0.001; // never done: the guidance runs too
	for (auto _ : state)
		benchmark::DoNotOptimize(assessCalibration(s.p, s.calib, s.kept, o));
}
BENCHMARK(BM_Assessment)->Arg(40)->Unit(benchmark::kMillisecond);

// The pipeline's incremental solve: the previous result on n views (covariance
// included, as the pipeline asks for it), warm-starting the solve on n + 1.
// Corners carry 0.2 px of noise so the solver has a real optimum to find.
void BM_IncrementalResolve(benchmark::State &state)
{
	const int n = static_cast<int>(state.range(0));
	const CameraModel m = trueCamera();
	const PatternSpec p = board9x6();
	std::mt19937 rng(7);
	std::vector<ViewObservation> views;
	for (int i = 0; i <= n; i++) {
		const int sx = i % 3 - 1, sy = (i / 3) % 3 - 1;
		const double tx = ((i * 7) % 9 - 4) * 10.0, ty = ((i * 5) % 9 - 4) * 10.0;
		const RtCamBoard pose = poseReaching(m, p, sx, sy, 0.35 + 0.02 * (i % 5), tx, ty, (i % 4) * 5.0, 20.0);
		views.push_back({ "v" + std::to_string(i), cornersAt(m, p, pose, 0.2, &rng) });
	}
	const std::vector<ViewObservation> previousViews(views.begin(), views.end() - 1);
	const Calibrator calibrator;
	CalibrationError err;
	const auto previous = calibrator.calibrate(p, m.imageSize, previousViews, &err);
	if (!previous) {
		state.SkipWithError(("previous solve failed: " + err.message).c_str());
		return;
	}
	int iterations = 0;
	for (auto _ : state) {
		auto next = calibrator.calibrate(p, m.imageSize, views, &err, &*previous);
		if (!next || !next->summary.warmStarted || !next->summary.usable) {
			state.SkipWithError("warm re-solve failed or was not usable");
			return;
		}
		iterations = next->summary.iterations;
		benchmark::DoNotOptimize(next);
	}
	state.counters["iterations"] = iterations;
}
BENCHMARK(BM_IncrementalResolve)
	->Arg(40)
	->Arg(200)
	->Unit(benchmark::kMillisecond)
	->Repetitions(5)
	->ReportAggregatesOnly(true);

} // namespace

BENCHMARK_MAIN();
