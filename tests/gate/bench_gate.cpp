// Cost of the gate per frame (PoseGate::evaluate) and of the assessment after a
// solve, at a given number of kept views.

#include <benchmark/benchmark.h>

#include "assessment.h"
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
		std::vector<BoardPose> poses;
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

} // namespace

BENCHMARK_MAIN();
