// The simulated operator closes the loop: a virtual camera (virtual_camera.h)
// renders the board where calibd's own guidance asks for it, read from the
// pipeline's status JSON by a simulated operator (simulated_operator.h) who
// moves it there over ~1 s with motion blur and holds it ~1 s with hand
// tremor. calibd must reach done within 25 views and 3 simulated minutes, for
// a 5-coefficient lens and for a fisheye, and its result must be nearer the
// true camera than a calibration on a fixed set of 25 views of the same camera.
//
// The fixed set the result is compared with (asserted): the fixed grid, the
// guidance's own 45 candidate views (9 image regions x facing / tilted 40
// degrees about either axis either way, slid into the image) built through
// the true camera at the opening's distance, 25 of them picked evenly in
// their order: what calibd would ask for, without the feedback. Each pose is
// held as the operator holds one (8 frames with the same tremor, rendered
// the same way, their detected corners averaged as calibd averages a held
// view); a pose the detector does not find is left out; all are calibrated
// at once with the same lens model. Printed beside it, not asserted: the
// varied set generatePoses() makes for the synthetic tests (boards over the
// centre, edges and corners, tilted 15-50 degrees in every direction and
// rolled), with 25 views and with as many as the loop kept.

#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <memory>
#include <thread>
#include <variant>

#include "assessment.h"
#include "calibrator.h"
#include "cross_validation.h"
#include "detector.h"
#include "pipeline.h"
#include "protocol_payloads.h"
#include "renderer.h"
#include "sequence.h"
#include "simulated_operator.h"
#include "synthetic_views.h"
#include "uncertainty.h"
#include "virtual_camera.h"

using namespace calibd;
using namespace calibd::testing;

namespace {

constexpr int kMaxViews = 25;
constexpr double kMaxSimulatedSeconds = 180.0;
constexpr int kFixedHoldFrames = 8; // gate.average's maxFrames: what calibd averages into a held view

double secondsSince(std::chrono::steady_clock::time_point t0)
{
	return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

// A 640x480 camera with noticeable barrel distortion (k1 -0.28, k2 0.09).
CameraModel pinholeCamera()
{
	return trueCamera();
}

// The 640x480 fisheye of gate_fisheye_session: 176 degrees across the diagonal.
CameraModel fisheyeCamera()
{
	return CameraModel::fromOpenCv(LensKind::Fisheye, cv::Matx33d(260, 0, 319.5, 0, 260.5, 239.5, 0, 0, 1),
				       { 0.02, -0.004, 0.0006, -0.00005 }, { 640, 480 });
}

// As the gate's rendered session: sharp still frames, two samples per pixel
// when moving (smeared anyway), optics blur and sensor noise.
VirtualCamera::Options renderOptions()
{
	VirtualCamera::Options o;
	o.still.supersample = 8;
	o.still.blurSigma = 0.5;
	o.still.noiseSigma = 2.0;
	o.still.motionSteps = 8;
	o.moving = o.still;
	o.moving.supersample = 2;
	return o;
}

// The opening's depth: the board half the image wide.
double openingDistance(const CameraModel &m, const PatternSpec &p)
{
	return m.fx() * (p.cols + 1) * p.squareSize / (0.5 * m.imageSize.width);
}

struct LoopRun {
	bool done = false;
	size_t views = 0;
	double doneSeconds = -1.0;  // simulated time when the pipeline reached done
	double seconds = 0.0;       // simulated time of the whole run
	std::optional<Calibration> calib;
	nlohmann::json decisions;
	std::vector<SimulatedOperator::Step> steps;
	double wallSeconds = 0.0, renderSeconds = 0.0;
};

// Waits (on the camera's thread) until the pipeline has gated every frame
// delivered, so what the operator reads does not depend on the machine's
// speed: every frame but the last is then looked at and its solves are done
// (a lossless source's worker waits for them before it takes the next frame).
nlohmann::json readWhenSettled(const Pipeline &pipeline, const VirtualCamera &camera)
{
	const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(300);
	while (!pipeline.done() && std::chrono::steady_clock::now() < deadline) {
		uint64_t gated = 0;
		for (const auto &[reason, n] : pipeline.counters().decisions)
			gated += n;
		if (gated >= camera.delivered())
			break;
		std::this_thread::sleep_for(std::chrono::milliseconds(2));
	}
	nlohmann::json status = protocol::toJson(pipeline.status());
	// CALIBD_OPERATOR_TRACE=1: what the operator reads at each hold's end, as it goes.
	if (getenv("CALIBD_OPERATOR_TRACE")) {
		const nlohmann::json &a = status["assessment"];
		printf("  trace %6.1f s: %d views, decisions %s; %s\n", camera.delivered() / VirtualCamera::kFps,
		       status.value("views", 0), status.value("decisions", nlohmann::json()).dump().c_str(),
		       a.is_object() ? (a.value("missing", nlohmann::json()).dump() + " " +
					(a["guidance"].is_object() ? a["guidance"].value("text", "") : std::string("-")))
						.c_str()
				     : "no assessment");
		fflush(stdout);
	}
	return status;
}

LoopRun runOperatorLoop(const CameraModel &truth, const PatternSpec &pattern)
{
	const auto t0 = std::chrono::steady_clock::now();
	std::unique_ptr<SimulatedOperator> op;
	std::atomic<VirtualCamera *> camera{ nullptr };
	std::atomic<uint64_t> doneFrame{ 0 };
	std::atomic<bool> doneSeen{ false };

	PipelineConfig cfg;
	cfg.name = "operator";
	cfg.sourceUri = "virtual:operator";
	cfg.pattern = pattern;
	cfg.calibrator.lens = truth.kind;
	cfg.oneShot = true; // finishes when the operator stops
	cfg.sourceFactory = [&](std::string *) -> std::unique_ptr<FrameSource> {
		auto c = std::make_unique<VirtualCamera>(truth, pattern, renderOptions(),
							 [&](uint64_t i, Exposure *e) { return op->next(i, e); });
		camera = c.get();
		return c;
	};
	auto sink = [&](const PipelineEvent &event) {
		const auto *state = std::get_if<events::StateChanged>(&event);
		if (state && state->state == PipelineState::Done && !doneSeen.exchange(true))
			doneFrame = camera.load() ? camera.load()->delivered() : 0;
	};
	Pipeline pipeline(cfg, sink);
	op = std::make_unique<SimulatedOperator>(truth, pattern, openingDistance(truth, pattern), OperatorOptions{},
						 [&] { return readWhenSettled(pipeline, *camera.load()); });
	std::string error;
	EXPECT_EQ(pipeline.start(true, &error), 0) << error;
	pipeline.waitFinished();

	LoopRun r;
	r.done = pipeline.done();
	r.views = pipeline.views().size();
	r.calib = pipeline.calibration();
	r.decisions = pipeline.status().decisions;
	if (doneSeen)
		r.doneSeconds = doneFrame / VirtualCamera::kFps;
	// The camera delivers until the operator has seen done (a one-shot
	// pipeline drops the frames after it), and goes with the pipeline.
	const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(120);
	while (!op->ended() && std::chrono::steady_clock::now() < deadline)
		std::this_thread::sleep_for(std::chrono::milliseconds(5));
	EXPECT_TRUE(op->ended());
	if (camera.load()) {
		r.seconds = camera.load()->delivered() / VirtualCamera::kFps;
		r.renderSeconds = camera.load()->renderSeconds();
	}
	pipeline.shutdown();
	r.steps = op->steps();
	r.wallSeconds = secondsSince(t0);
	return r;
}

// The fixed grid (see the top of this file): the guidance's candidate views
// through the true camera, `count` of them picked evenly in its order.
std::vector<RtCamBoard> fixedGridPoses(const CameraModel &truth, const PatternSpec &pattern, int count)
{
	const std::vector<HypotheticalView> all =
		hypotheticalViews(pattern, truth, openingDistance(truth, pattern), StopOptions{}.guidanceTiltDeg);
	std::vector<RtCamBoard> poses;
	for (int i = 0; i < count && !all.empty(); i++)
		poses.push_back(all[static_cast<size_t>(i) * all.size() / count].pose);
	return poses;
}

// The varied set generatePoses() makes for the synthetic tests.
std::vector<RtCamBoard> variedPoses(const CameraModel &truth, const PatternSpec &pattern, int count)
{
	return truth.kind == LensKind::Fisheye ? generatePoses(truth.lens(), pattern, count, 25)
					       : generatePoses(truth, pattern, count, 25);
}

// Each pose held as the operator holds one, all calibrated at once.
std::optional<Calibration> calibrateHeld(const CameraModel &truth, const PatternSpec &pattern,
					 const std::vector<RtCamBoard> &poses, int *views)
{
	const VirtualCamera::Options ro = renderOptions();
	const Renderer renderer =
		truth.kind == LensKind::Fisheye ? Renderer(truth.lens(), ro.still) : Renderer(truth, ro.still);
	DetectorOptions dopt;
	dopt.timeBudgetMs = 10000.0; // as the pipeline gives a lossless source's frames
	Detector detector(pattern, dopt);
	const OperatorOptions oo;
	Tremor tremor(oo.tremorM, oo.tremorDeg, oo.seed + 1);
	std::vector<ViewObservation> obs;
	for (size_t i = 0; i < poses.size(); i++) {
		std::vector<cv::Point2f> sum;
		int found = 0;
		for (int f = 0; f < kFixedHoldFrames; f++) {
			const RenderedView rv = renderer.render(pattern, tremor.apply(poses[i]), 9000 + i * 100 + f);
			const Detection d = detector.detect(rv.image);
			if (!d.found || !d.ids.empty())
				continue;
			if (sum.empty())
				sum.assign(d.corners.size(), cv::Point2f(0, 0));
			for (size_t k = 0; k < sum.size(); k++)
				sum[k] += d.corners[k];
			found++;
		}
		if (!found)
			continue;
		for (auto &q : sum)
			q *= 1.0f / found;
		obs.push_back({ "fixed" + std::to_string(i), sum });
	}
	*views = static_cast<int>(obs.size());
	if (obs.size() < 3)
		return std::nullopt;
	CalibratorOptions copt;
	copt.lens = truth.kind;
	CalibrationError err;
	auto c = Calibrator(copt).calibrate(pattern, truth.imageSize, obs, &err);
	EXPECT_TRUE(c) << err.message;
	return c;
}

void printSteps(const LoopRun &r)
{
	for (const auto &s : r.steps)
		printf("  %6.1f s  %-8s (%.0f, %.0f) tilt x %+.0f y %+.0f at %.2f m%s%s\n", s.frame / VirtualCamera::kFps,
		       s.source == "opening" ? "opening" : "guided", s.target.x, s.target.y, s.tiltAboutXDeg,
		       s.tiltAboutYDeg, s.distance, s.source == "opening" ? "" : ": ",
		       s.source == "opening" ? "" : s.source.c_str());
}

std::string brief(const Calibration &c)
{
	const ProjectionUncertainty u = projectionUncertainty(c);
	char buf[192];
	snprintf(buf, sizeof(buf), "RMS %.4f px (worst view %.4f px), uncertainty mean %.4f / worst %.4f px", c.rms,
		 c.perViewRms.empty() ? 0.0 : *std::max_element(c.perViewRms.begin(), c.perViewRms.end()),
		 u.valid ? u.meanPx : -1.0, u.valid ? u.worstPx : -1.0);
	return buf;
}

// A fixed set of poses calibrated as calibrateHeld() does; its model error.
ModelError fixedSetError(const char *lens, const char *what, const CameraModel &truth, const PatternSpec &pattern,
			 const std::vector<RtCamBoard> &poses)
{
	int views = 0;
	const auto c = calibrateHeld(truth, pattern, poses, &views);
	if (!c)
		return {};
	const ModelError e = modelError(truth, c->model);
	printf("%s: %s: model error %.4f / %.4f px with %d views (%zu poses, the others not detected); %s\n", lens,
	       what, e.mean, e.worst, views, poses.size(), brief(*c).c_str());
	return e;
}

LoopRun runAndPrint(const char *lens, const CameraModel &truth)
{
	LoopRun r = runOperatorLoop(truth, board9x6());
	printf("%s: the operator's moves:\n", lens);
	printSteps(r);
	printf("%s: done=%d with %zu views at %.1f simulated s (run %.1f simulated s, %zu moves); decisions %s; wall "
	       "%.1f s (rendering %.1f s)\n",
	       lens, r.done, r.views, r.doneSeconds, r.seconds, r.steps.size(), r.decisions.dump().c_str(),
	       r.wallSeconds, r.renderSeconds);
	return r;
}

// One loop per lens and process, shared by its tests.
const LoopRun &pinholeLoop()
{
	static const LoopRun r = runAndPrint("opencv5", pinholeCamera());
	return r;
}

const LoopRun &fisheyeLoop()
{
	static const LoopRun r = runAndPrint("fisheye", fisheyeCamera());
	return r;
}

void expectDone(const LoopRun &r, const CameraModel &truth)
{
	EXPECT_TRUE(r.done);
	EXPECT_LE(r.views, static_cast<size_t>(kMaxViews));
	EXPECT_GE(r.doneSeconds, 0.0);
	EXPECT_LE(r.doneSeconds, kMaxSimulatedSeconds);
	ASSERT_TRUE(r.calib);
	EXPECT_EQ(r.calib->model.kind, truth.kind);
}

// The loop's model error and the fixed sets' (printed); the loop's must be
// below the fixed grid's.
void expectBelowTheFixedGrid(const char *lens, const LoopRun &r, const CameraModel &truth)
{
	ASSERT_TRUE(r.calib);
	const PatternSpec pattern = board9x6();
	const ModelError eLoop = modelError(truth, r.calib->model);
	printf("%s: operator loop: model error vs truth (mean / worst over the image) %.4f / %.4f px with %zu views; "
	       "%s\n",
	       lens, eLoop.mean, eLoop.worst, r.calib->viewNames.size(), brief(*r.calib).c_str());
	// The asserted comparison: the same candidate views without the feedback.
	const ModelError eGrid =
		fixedSetError(lens, "fixed grid", truth, pattern, fixedGridPoses(truth, pattern, kMaxViews));
	EXPECT_LT(eLoop.mean, eGrid.mean);
	// A figure: the varied set the synthetic tests calibrate on, 25 views and
	// as many as the loop kept.
	fixedSetError(lens, "varied set", truth, pattern, variedPoses(truth, pattern, kMaxViews));
	fixedSetError(lens, "varied set, as many views", truth, pattern,
		      variedPoses(truth, pattern, static_cast<int>(r.calib->viewNames.size())));
}

} // namespace

TEST(OperatorLoop, FiveCoefficientLensReachesDone)
{
	expectDone(pinholeLoop(), pinholeCamera());
}

TEST(OperatorLoop, FiveCoefficientLensBeatsAFixedGrid)
{
	expectBelowTheFixedGrid("opencv5", pinholeLoop(), pinholeCamera());
}

TEST(OperatorLoop, FisheyeReachesDone)
{
	expectDone(fisheyeLoop(), fisheyeCamera());
}

TEST(OperatorLoop, FisheyeBeatsAFixedGrid)
{
	expectBelowTheFixedGrid("fisheye", fisheyeLoop(), fisheyeCamera());
}
