// The detection worker (detection_worker.h): takes the latest frame, detects, asks
// the gate, keeps views, and averages the frames of a held board into its view.
#include "detection_worker.h"

#include <chrono>
#include <utility>

#include "view_quality.h"

namespace calibd {

namespace {

int64_t unixMs()
{
	using namespace std::chrono;
	return duration_cast<milliseconds>(system_clock::now().time_since_epoch()).count();
}

} // namespace

DetectionWorker::DetectionWorker(PipelineParts parts)
	: p_(std::move(parts)), logger_(logs::pipeline(), p_.cfg.name), gate_(p_.cfg.pattern, p_.cfg.gate),
	  detector_(std::make_unique<Detector>(p_.cfg.pattern, liveStreamOptions(p_.cfg.detector))),
	  tracker_(p_.cfg.pattern, liveStreamOptions(p_.cfg.detector), p_.cfg.tracking), average_(p_.cfg.gate.average)
{
	frameName_.reserve(256);
}

void DetectionWorker::run()
{
	while (step(std::chrono::milliseconds(500))) {
	}
}

bool DetectionWorker::step(std::chrono::milliseconds wait)
{
	FrameSlot::FrameContext ctx;
	switch (p_.slot.take(wait, &workImage_, &frameName_, &ctx)) {
	case FrameSlot::Take::Stopped:
		return false;
	case FrameSlot::Take::Idle:
		return true;
	case FrameSlot::Take::Drained:
		onSourceDrained();
		return true;
	case FrameSlot::Take::Frame:
		break;
	}
	if (ctx.newSource)
		onNewSource();
	if (ctx.isLossless)
		useStillsBudget(ctx.isVideo);
	if (finishedEarly_)
		return true; // a one-shot run that is done drops the rest
	processFrame(workImage_, ctx, frameName_);
	if (p_.cfg.oneShot && p_.results.done()) {
		finishedEarly_ = true;
		onSourceDrained();
	}
	return true;
}

// A new source: the previous frame and a hold in progress belong to the old one.
void DetectionWorker::onNewSource()
{
	previousDetection_.reset();
	tracker_.reset();
	finishAverage();
}

// Recorded stills are each looked at: their search gets seconds, not the live
// budget (a live stream must keep up; a directory of images must not lose a
// view to a busy machine). A lossless video replay gets the time but is still
// searched as a video (the quick check ends board-less frames): its frames are
// a live session's, and the exhaustive search of stills would spend seconds on
// each frame with the board partly out of view. The worker replaces its own
// detector, between frames.
void DetectionWorker::useStillsBudget(bool video)
{
	if (stillsBudget_)
		return;
	stillsBudget_ = true;
	DetectorOptions opts = p_.cfg.detector;
	opts.timeBudgetMs = std::max(opts.timeBudgetMs, kStillsBudgetMs);
	opts.exhaustive = !video;
	if (video) // a video's frames are searched as a live stream's
		opts = liveStreamOptions(opts);
	detector_ = std::make_unique<Detector>(p_.cfg.pattern, opts);
}

void DetectionWorker::processFrame(const cv::Mat &grey, const FrameSlot::FrameContext &ctx, const std::string &name)
{
	Detection det = detect(grey, ctx, name);
	const bool force = forceNext_.load();
	GateDecision decision = decide(det, ctx, force);
	if (p_.cfg.onStillDetection && stillAndSharp(det, ctx))
		p_.cfg.onStillDetection(det);
	uint64_t solveTarget = followHold(det, &decision);
	// The frame and its decision for the live picture: a copy, no drawing.
	if (p_.cfg.oneShot)
		p_.latest.note(det, decision.reason);
	else
		p_.latest.update(grey, det, decision.reason);
	p_.stats.recordDecision(decision.reason);
	if (decision.accept) {
		if (force)
			forceNext_ = false;
		solveTarget = acceptView(det, decision, ctx);
	}
	// An offline replay waits for each solve, so the gate always sees the
	// calibration of every view before it: the run is reproducible.
	if (solveTarget && ctx.isLossless)
		p_.scheduler.wait(solveTarget);
	// The previous frame, found or not: a board right after a frame where it
	// could not be found (motion blur) has not been shown to be still.
	if (ctx.isVideo)
		previousDetection_ = std::move(det);
	maybeEmitCounters();
}

// On a video, the board followed from the frames before; where it cannot be
// (nothing to follow, lost), the search, in the same frame. Stills are each
// searched: they are no sequence.
Detection DetectionWorker::detect(const cv::Mat &grey, const FrameSlot::FrameContext &ctx, const std::string &name)
{
	Detection det;
	if (ctx.isVideo && tracker_.following())
		det = tracker_.track(grey, ctx.sequence);
	if (!det.found) {
		const double followMs = det.timeMs;
		det = detector_->detect(grey);
		det.timeMs += followMs;
	}
	det.sequence = ctx.sequence;
	det.timestampNs = ctx.timestampNs;
	det.frameName = name;
	if (ctx.isVideo)
		tracker_.update(grey, det);
	p_.stats.recordDetection(det.found, det.timeMs);
	return det;
}

bool DetectionWorker::stillAndSharp(const Detection &det, const FrameSlot::FrameContext &ctx) const
{
	const QualityOptions &q = p_.cfg.gate.quality;
	if (!det.found || !cornersInsideImage(det.corners, det.imageSize, q.borderPx))
		return false;
	if (q.minSharpness > 0.0 && det.sharpness < q.minSharpness)
		return false;
	if (!ctx.isVideo)
		return true;
	if (!previousDetection_)
		return false;
	const double motion = cornerMotionPxPerFrame(det, *previousDetection_);
	return motion >= 0.0 && motion <= q.maxMotionPxPerFrame;
}

GateDecision DetectionWorker::decide(const Detection &det, const FrameSlot::FrameContext &ctx, bool force)
{
	GateDecision decision;
	if (!det.found) {
		decision.reason = gateReasonName(gateReasonForFailure(det.failure));
		return decision;
	}
	if (p_.results.done() && !force) {
		// Collecting is over; the operator's `capture` still adds a view.
		decision.reason = gateReasonName(GateReason::Done);
		return decision;
	}
	// A video's first frame has no frame before it to show the board still:
	// it counts as one after a frame without the board.
	static const Detection kNoFrameBefore;
	const Detection *prev = !ctx.isVideo ? nullptr : previousDetection_ ? &*previousDetection_ : &kNoFrameBefore;
	const auto kept = p_.store.snapshot();
	const auto current = p_.results.calibration();
	return gate_.evaluate(det, prev, *kept, current.get(), force);
}

// The frames after an accepted one in a video, while the board is held still,
// are averaged into it (see HoldAverager). Returns the solve to wait for, or 0.
uint64_t DetectionWorker::followHold(const Detection &det, GateDecision *decision)
{
	if (average_.active() && !decision->accept) {
		if (!average_.offer(det))
			return finishAverage();
		decision->reason = gateReasonName(GateReason::Averaged);
		return average_.complete() ? finishAverage() : 0;
	}
	return decision->accept ? finishAverage() : 0;
}

uint64_t DetectionWorker::acceptView(const Detection &det, const GateDecision &decision,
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
	v.cornerCovariance = det.cornerCovariance;
	v.reason = decision.reason;
	v.gain = decision.gain;
	const ViewStore::Ticket journaled = p_.store.add(&v);
	const uint64_t target = p_.scheduler.request(false);
	if (ctx.isVideo)
		average_.begin(v.id, v.corners, v.ids);
	// A view the operator is told about is on disk first (no lock is held
	// here), and still kept: one reset while it was written is never announced.
	// One the journal could not take is kept in memory only and not announced;
	// status has the journal's error (persist_error), the operator a warning.
	if (!journaled.wait()) {
		notOnDisk("view " + std::to_string(v.id));
		return target;
	}
	p_.store.whileKept(v.id, [&] {
		p_.emit(events::ViewAccepted{ v.id, v.frameName, v.reason, v.gain, p_.store.size() });
	});
	return target;
}

void DetectionWorker::notOnDisk(const std::string &what)
{
	const std::string message = what + " is not on disk, so not announced: " + p_.store.journalError();
	logger_.warn("{}", message);
	p_.emit(events::Warning{ message });
}

uint64_t DetectionWorker::finishAverage()
{
	if (average_.frames() < 2) {
		average_.end();
		return 0;
	}
	const uint64_t id = average_.viewId();
	const int frames = average_.frames();
	std::vector<cv::Point2f> mean = average_.mean();
	average_.end();
	ViewStore::Ticket journaled;
	// The operator may have discarded the view, or reset them all, meanwhile.
	if (!p_.store.replaceCorners(id, std::move(mean), frames, &journaled))
		return 0;
	const uint64_t target = p_.scheduler.request(false);
	if (!journaled.wait()) {
		notOnDisk("view " + std::to_string(id) + "'s averaged corners");
		return target;
	}
	p_.store.whileKept(id, [&] { p_.emit(events::ViewAveraged{ id, frames }); });
	return target;
}

void DetectionWorker::onSourceDrained()
{
	const uint64_t target = finishAverage();
	if (target)
		p_.scheduler.wait(target);
	logger_.info("source ended after {} frames", p_.slot.counts().delivered);
	const bool wasDone = p_.results.state() == PipelineState::Done;
	p_.scheduler.waitIdle();
	if (!wasDone && p_.results.state() != PipelineState::Done)
		p_.setState(PipelineState::Finished, "source ended");
	p_.results.markFinished();
}

void DetectionWorker::maybeEmitCounters()
{
	const auto now = Clock::now();
	if (now - lastCountersEvent_ < std::chrono::seconds(1))
		return;
	lastCountersEvent_ = now;
	p_.emit(events::FramesCounted{ p_.counters().frames });
}

} // namespace calibd
