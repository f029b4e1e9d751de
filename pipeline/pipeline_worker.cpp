// Pipeline: the detection worker — takes the latest frame, detects, asks the
// gate, keeps views, and averages the frames of a held board into its view.
#include <chrono>
#include <utility>

#include <spdlog/spdlog.h>

#include "pipeline_impl.h"
#include "protocol_payloads.h"

namespace calibd {

namespace {

int64_t unixMs()
{
	using namespace std::chrono;
	return duration_cast<milliseconds>(system_clock::now().time_since_epoch()).count();
}

} // namespace

void Pipeline::Impl::workerLoop()
{
	std::string name;
	name.reserve(256);
	for (;;) {
		FrameSlot::FrameContext ctx;
		switch (slot.take(std::chrono::milliseconds(500), &workImage, &name, &ctx)) {
		case FrameSlot::Take::Stopped:
			return;
		case FrameSlot::Take::Idle:
			continue;
		case FrameSlot::Take::Drained:
			onSourceDrained();
			continue;
		case FrameSlot::Take::Frame:
			break;
		}
		if (ctx.newSource)
			onNewSource();
		if (ctx.isLossless)
			useStillsBudget(ctx.isVideo);
		if (finishedEarly)
			continue; // a one-shot run that is done drops the rest
		processFrame(workImage, ctx, name);
		if (cfg.oneShot && results.done()) {
			finishedEarly = true;
			onSourceDrained();
		}
	}
}

// A new source: the previous frame and a hold in progress belong to the old one.
void Pipeline::Impl::onNewSource()
{
	previousDetection.reset();
	finishAverage();
}

// Recorded stills are each looked at: their search gets seconds, not the live
// budget (a live stream must keep up; a directory of images must not lose a
// view to a busy machine). A lossless video replay gets the time but is still
// searched as a video (the quick check ends board-less frames): its frames are
// a live session's, and the exhaustive search of stills would spend seconds on
// each frame with the board partly out of view. The worker replaces its own
// detector, between frames.
void Pipeline::Impl::useStillsBudget(bool video)
{
	if (stillsBudget)
		return;
	stillsBudget = true;
	DetectorOptions opts = cfg.detector;
	opts.timeBudgetMs = std::max(opts.timeBudgetMs, kStillsBudgetMs);
	opts.exhaustive = !video;
	detector = std::make_unique<Detector>(cfg.pattern, opts);
}

void Pipeline::Impl::processFrame(const cv::Mat &grey, const FrameSlot::FrameContext &ctx, const std::string &name)
{
	Detection det = detect(grey, ctx, name);
	const bool force = forceNext.load();
	GateDecision decision = decide(det, ctx, force);
	uint64_t solveTarget = followHold(det, &decision);
	// The frame and its decision for the live picture: a copy, no drawing.
	if (cfg.oneShot)
		latest.note(det, decision.reason);
	else
		latest.update(grey, det, decision.reason);
	stats.recordDecision(decision.reason);
	if (decision.accept) {
		if (force)
			forceNext = false;
		solveTarget = acceptView(det, decision, ctx);
	}
	// An offline replay waits for each solve, so the gate always sees the
	// calibration of every view before it: the run is reproducible.
	if (solveTarget && ctx.isLossless)
		scheduler.wait(solveTarget);
	// The previous frame, found or not: a board right after a frame where it
	// could not be found (motion blur) has not been shown to be still.
	if (ctx.isVideo)
		previousDetection = std::move(det);
	maybeEmitCounters();
}

Detection Pipeline::Impl::detect(const cv::Mat &grey, const FrameSlot::FrameContext &ctx, const std::string &name)
{
	Detection det = detector->detect(grey);
	det.sequence = ctx.sequence;
	det.timestampNs = ctx.timestampNs;
	det.frameName = name;
	stats.recordDetection(det.found, det.timeMs);
	return det;
}

GateDecision Pipeline::Impl::decide(const Detection &det, const FrameSlot::FrameContext &ctx, bool force)
{
	GateDecision decision;
	if (!det.found) {
		decision.reason = gateReasonName(gateReasonForFailure(det.failure));
		return decision;
	}
	if (results.done() && !force) {
		// Collecting is over; the operator's `capture` still adds a view.
		decision.reason = "done";
		return decision;
	}
	// A video's first frame has no frame before it to show the board still:
	// it counts as one after a frame without the board.
	static const Detection kNoFrameBefore;
	const Detection *prev = !ctx.isVideo ? nullptr : previousDetection ? &*previousDetection : &kNoFrameBefore;
	const auto kept = store.snapshot();
	const auto current = results.calibration();
	return gate.evaluate(det, prev, *kept, current.get(), force);
}

// The frames after an accepted one in a video, while the board is held still,
// are averaged into it (see HoldAverager). Returns the solve to wait for, or 0.
uint64_t Pipeline::Impl::followHold(const Detection &det, GateDecision *decision)
{
	if (average.active() && !decision->accept) {
		if (!average.offer(det))
			return finishAverage();
		decision->reason = "averaged";
		return average.complete() ? finishAverage() : 0;
	}
	return decision->accept ? finishAverage() : 0;
}

uint64_t Pipeline::Impl::acceptView(const Detection &det, const GateDecision &decision,
				    const FrameSlot::FrameContext &ctx)
{
	View v;
	v.frameName = det.frameName;
	v.sequence = det.sequence;
	v.timestampNs = det.timestampNs;
	v.acceptedUnixMs = unixMs();
	v.imageSize = det.imageSize;
	v.corners = det.corners;
	v.ids = det.ids;
	v.reason = decision.reason;
	v.gain = decision.gain;
	const ViewStore::Ticket journaled = store.add(&v);
	const uint64_t target = scheduler.request(false);
	if (ctx.isVideo)
		average.begin(v.id, v.corners, v.ids);
	// A view the operator is told about is on disk first (no lock is held
	// here), and still kept: one reset while it was written is never announced.
	// One the journal could not take is kept in memory only and not announced;
	// status has the journal's error (persist_error).
	if (!journaled.wait()) {
		spdlog::warn("[{}] view {} is not on disk, so not announced: {}", cfg.name, v.id, store.journalError());
		return target;
	}
	store.whileKept(v.id, [&] { emit(protocol::viewAcceptedEvent(v, store.size())); });
	return target;
}

uint64_t Pipeline::Impl::finishAverage()
{
	if (average.frames() < 2) {
		average.end();
		return 0;
	}
	const uint64_t id = average.viewId();
	const int frames = average.frames();
	std::vector<cv::Point2f> mean = average.mean();
	average.end();
	ViewStore::Ticket journaled;
	// The operator may have discarded the view, or reset them all, meanwhile.
	if (!store.replaceCorners(id, std::move(mean), frames, &journaled))
		return 0;
	const uint64_t target = scheduler.request(false);
	if (!journaled.wait()) {
		spdlog::warn("[{}] view {}'s averaged corners are not on disk, so not announced: {}", cfg.name, id,
			     store.journalError());
		return target;
	}
	store.whileKept(id, [&] { emit(protocol::viewAveragedEvent(id, frames)); });
	return target;
}

void Pipeline::Impl::onSourceDrained()
{
	const uint64_t target = finishAverage();
	if (target)
		scheduler.wait(target);
	spdlog::info("[{}] source ended after {} frames", cfg.name, slot.counts().delivered);
	const bool wasDone = results.state() == State::Done;
	scheduler.waitIdle();
	if (!wasDone && results.state() != State::Done)
		setState(State::Finished, "source ended");
	results.markFinished();
}

void Pipeline::Impl::maybeEmitCounters()
{
	const auto now = Clock::now();
	if (now - lastCountersEvent < std::chrono::seconds(1))
		return;
	lastCountersEvent = now;
	if (!sink)
		return;
	emit(protocol::framesEvent(frameCounts(counters())));
}

} // namespace calibd
