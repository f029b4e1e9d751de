#include "pipeline.h"

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cstring>
#include <utility>

#include <spdlog/spdlog.h>

#include "calibd_version.h"
#include "frame_source.h"
#include "pipeline_impl.h"
#include "protocol_payloads.h"

namespace calibd {

namespace {

int64_t unixMs()
{
	using namespace std::chrono;
	return duration_cast<milliseconds>(system_clock::now().time_since_epoch()).count();
}

const char *rejectionReason(Detection::Failure f)
{
	switch (f) {
	case Detection::Failure::Partial:
		return "partial";
	case Detection::Failure::Timeout:
		return "timeout";
	case Detection::Failure::None:
	case Detection::Failure::NoBoard:
		break;
	}
	return "no_board";
}

} // namespace

const char *pipelineStateName(Pipeline::State s)
{
	switch (s) {
	case Pipeline::State::Idle:
		return "idle";
	case Pipeline::State::Opening:
		return "opening";
	case Pipeline::State::Capturing:
		return "capturing";
	case Pipeline::State::Reconnecting:
		return "reconnecting";
	case Pipeline::State::Finished:
		return "finished";
	case Pipeline::State::Done:
		return "done";
	case Pipeline::State::Failed:
		return "failed";
	}
	return "unknown";
}

Pipeline::Impl::Impl(const PipelineConfig &c, EventSink s)
	: cfg(c), sink(std::move(s)), detector(c.pattern, c.detector), gate(c.pattern, c.gate),
	  calibrator(c.calibrator), views(std::make_shared<const std::vector<View>>()), average(c.gate.average)
{
}

void Pipeline::Impl::emit(nlohmann::json event)
{
	if (!sink)
		return;
	event["camera"] = cfg.name;
	event["v"] = 1;
	sink(std::move(event));
}

void Pipeline::Impl::setState(State s, const std::string &message)
{
	{
		std::lock_guard lock(mutex);
		if (state == s && stateMessage == message)
			return;
		state = s;
		stateMessage = message;
	}
	if (s == State::Failed) {
		spdlog::error("[{}] {}", cfg.name, message);
		std::lock_guard lock(finishMutex); // wakes waitFinished()
		finishCv.notify_all();
	}
	else
		spdlog::info("[{}] state {}{}{}", cfg.name, pipelineStateName(s), message.empty() ? "" : ": ", message);
	emit({ { "event", "state" }, { "state", pipelineStateName(s) }, { "message", message } });
}

/* -------------------------------------------------------------------------- */
/* Source: open, start, reconnect                                              */

int Pipeline::Impl::openSource(std::string *error)
{
	std::lock_guard openLock(openMutex);
	{
		// The operator's stop may have come between the caller's decision to
		// open and here; stop wins.
		std::lock_guard lock(supervisorMutex);
		if (!captureWanted)
			return 0;
	}
	{
		std::lock_guard lock(sourceMutex);
		if (source)
			return 0; // opened meanwhile (by the supervisor, or the operator's start)
	}
	setState(State::Opening, cfg.sourceUri);
	std::string err;
	auto src = createFrameSource(cfg.sourceUri, &err);
	if (!src) {
		*error = err;
		return -EINVAL;
	}
	int rc = src->open();
	if (rc < 0) {
		*error = src->lastError().empty() ? cfg.sourceUri + ": " + std::strerror(-rc) : src->lastError();
		return rc;
	}

	// Only this function writes the identity, under openMutex: it reads it unlocked.
	const SourceIdentity id = src->identity();
	if (haveIdentity && !identity.sameCamera(id)) {
		*error = "source " + cfg.sourceUri + " is now another camera (" + id.key() + ", expected " +
			 identity.key() + "); not resuming on it";
		src->close();
		return -ENODEV;
	}
	if (!haveIdentity) {
		{
			std::lock_guard lock(mutex);
			identity = id;
			haveIdentity = true;
		}
		loadJournal();
	}

	const bool firstOpen = !sourceDescriptionSet;
	const bool lossless = src->isLossless();
	{
		std::lock_guard lock(slotMutex);
		sourceEnded = false;
		drained = false;
		isVideo = src->isVideo();
		isLossless = lossless;
		// The worker owns previousDetection; it drops it with the next frame.
		forgetPrevious = true;
	}
	// Recorded stills are each looked at: their search gets seconds, not the
	// live budget (a live stream must keep up; a directory of images must not
	// lose a view to a busy machine). Set before the first frame flows.
	if (firstOpen && lossless && cfg.detector.timeBudgetMs < kStillsBudgetMs) {
		DetectorOptions opts = cfg.detector;
		opts.timeBudgetMs = kStillsBudgetMs;
		detector = Detector(cfg.pattern, opts);
	}
	sourceDescriptionSet = true;
	const std::string description = src->describe();
	{
		// The solver reads these for a calibration's provenance.
		std::lock_guard lock(mutex);
		sourceProvenance = src->provenance();
		sourceDescription = description;
	}

	rc = src->start([this](const Frame &f) { onFrame(f); },
			[this](FrameSource::Event e, const std::string &m) { onSourceEvent(e, m); });
	if (rc < 0) {
		*error = src->lastError().empty() ? cfg.sourceUri + ": cannot start: " + std::strerror(-rc)
						  : src->lastError();
		src->close();
		return rc;
	}
	{
		std::lock_guard lock(sourceMutex);
		source = std::move(src);
	}
	setState(State::Capturing, description);
	return 0;
}

void Pipeline::Impl::closeSource()
{
	// Waits for an open in progress, so that a `stop` cannot miss the source it makes.
	std::lock_guard openLock(openMutex);
	std::unique_ptr<FrameSource> src;
	{
		std::lock_guard lock(sourceMutex);
		src = std::move(source);
	}
	if (src) {
		src->stop();
		src->close();
	}
}

void Pipeline::Impl::onSourceEvent(FrameSource::Event e, const std::string &message)
{
	switch (e) {
	case FrameSource::Event::EndOfStream: {
		std::lock_guard lock(slotMutex);
		sourceEnded = true;
		slotCv.notify_all();
		break;
	}
	case FrameSource::Event::Disconnected: {
		spdlog::warn("[{}] source disconnected: {}", cfg.name, message);
		std::lock_guard lock(supervisorMutex);
		disconnected = true;
		supervisorCv.notify_all();
		break;
	}
	case FrameSource::Event::Stall:
		spdlog::warn("[{}] source stalled: {}", cfg.name, message);
		emit({ { "event", "source" }, { "kind", "stall" }, { "message", message } });
		break;
	case FrameSource::Event::Error:
		spdlog::warn("[{}] source error: {}", cfg.name, message);
		emit({ { "event", "source" }, { "kind", "error" }, { "message", message } });
		break;
	}
}

// The supervisor keeps the source open while capture is wanted: retries a
// source that cannot be opened and reconnects one that went away, with
// back-off. Never runs in one-shot mode.
void Pipeline::Impl::supervisorLoop()
{
	using namespace std::chrono;
	auto backoff = milliseconds(500);
	std::unique_lock lock(supervisorMutex);
	while (!supervisorStop) {
		if (disconnected) {
			disconnected = false;
			lock.unlock();
			closeSource();
			setState(State::Reconnecting, "device went away; waiting for it to come back");
			lock.lock();
			backoff = milliseconds(200);
		}
		bool needOpen = false;
		{
			std::lock_guard sl(sourceMutex);
			needOpen = captureWanted && !source;
		}
		if (needOpen) {
			lock.unlock();
			std::string err;
			int rc = openSource(&err);
			lock.lock();
			if (rc < 0) {
				bool known;
				{
					std::lock_guard l(mutex);
					known = haveIdentity;
				}
				setState(known ? State::Reconnecting : State::Failed,
					 err + " (retrying in " + std::to_string(backoff.count()) + " ms)");
				supervisorCv.wait_for(lock, backoff, [this] { return supervisorStop; });
				backoff = std::min(backoff * 2, milliseconds(10000));
				continue;
			}
			backoff = milliseconds(500);
		}
		supervisorCv.wait_for(lock, seconds(1), [this] { return supervisorStop || disconnected; });
	}
}

/* -------------------------------------------------------------------------- */
/* Capture side: the latest-frame slot                                         */

// Runs on the driver's thread. Copies into a preallocated slot (no allocation
// once the size is known) and wakes the detection worker. A frame that arrives
// while the previous one still waits replaces it and is counted as skipped —
// except for lossless sources, which wait (back-pressure).
void Pipeline::Impl::onFrame(const Frame &f)
{
	std::unique_lock lock(slotMutex);
	framesDelivered++;
	lastFrameAt = std::chrono::steady_clock::now();
	if (isLossless)
		slotCv.wait(lock, [this] { return !slotFull || stopping; });
	if (stopping)
		return;
	if (slotFull)
		framesSkipped++;
	f.grey.copyTo(slotImage);
	slotSequence = f.sequence;
	slotTimestampNs = f.timestampNs;
	slotName.assign(f.name);
	slotFull = true;
	slotCv.notify_all();
}

/* -------------------------------------------------------------------------- */
/* Detection worker                                                            */

void Pipeline::Impl::workerLoop()
{
	std::string name;
	name.reserve(256);
	for (;;) {
		FrameContext ctx;
		bool forget = false;
		{
			std::unique_lock lock(slotMutex);
			workerHeartbeat = std::chrono::steady_clock::now();
			slotCv.wait_for(lock, std::chrono::milliseconds(500),
					[this] { return slotFull || stopping || (sourceEnded && !drained); });
			workerHeartbeat = std::chrono::steady_clock::now();
			if (stopping)
				return;
			if (!slotFull) {
				if (sourceEnded && !drained) {
					drained = true;
					lock.unlock();
					onSourceDrained();
				}
				continue;
			}
			std::swap(slotImage, workImage);
			ctx.sequence = slotSequence;
			ctx.timestampNs = slotTimestampNs;
			ctx.isVideo = isVideo;
			ctx.isLossless = isLossless;
			forget = std::exchange(forgetPrevious, false);
			name.assign(slotName);
			slotFull = false;
			slotCv.notify_all();
		}
		if (forget) {
			previousDetection.reset();
			nlohmann::json ev;
			if (finishAverage(&ev))
				emit(std::move(ev));
		}
		if (finishedEarly)
			continue; // a one-shot run that is done drops the rest
		processFrame(workImage, ctx, name);
		if (cfg.oneShot) {
			std::unique_lock lock(mutex);
			if (doneReached) {
				lock.unlock();
				finishedEarly = true;
				onSourceDrained();
			}
		}
	}
}

void Pipeline::Impl::processFrame(const cv::Mat &grey, const FrameContext &ctx, const std::string &name)
{
	Detection det = detector.detect(grey);
	det.sequence = ctx.sequence;
	det.timestampNs = ctx.timestampNs;
	det.frameName = name;

	std::shared_ptr<const std::vector<View>> kept;
	std::shared_ptr<const Calibration> current;
	bool force = false;
	{
		std::lock_guard lock(mutex);
		framesProcessed++;
		if (det.found)
			framesDetected++;
		detectTimes.push_back(static_cast<float>(det.timeMs));
		if (detectTimes.size() > kMaxTimes)
			detectTimes.erase(detectTimes.begin(), detectTimes.begin() + kMaxTimes / 2);
		kept = views;
		current = calibration;
		force = forceNext;
	}

	bool done = false;
	{
		std::lock_guard lock(mutex);
		done = doneReached;
	}
	GateDecision decision;
	if (!det.found) {
		decision.reason = rejectionReason(det.failure);
	} else if (done && !force) {
		// Collecting is over; the operator's `capture` still adds a view.
		decision.reason = "done";
	} else {
		// A video's first frame has no frame before it to show the board still:
		// it counts as one after a frame without the board.
		static const Detection kNoFrameBefore;
		const Detection *prev =
			!ctx.isVideo ? nullptr : previousDetection ? &*previousDetection : &kNoFrameBefore;
		decision = gate.evaluate(det, prev, *kept, current.get(), force);
	}

	if (!cfg.oneShot)
		updateSnapshot(grey, det);

	uint64_t solveTarget = 0;
	nlohmann::json acceptedEvent, averagedEvent;
	// The frames after an accepted one in a video, while the board is held
	// still, are averaged into it (see HoldAverager).
	if (average.active() && !decision.accept) {
		if (average.offer(det)) {
			decision.reason = "averaged";
			if (average.complete())
				solveTarget = finishAverage(&averagedEvent);
		} else {
			solveTarget = finishAverage(&averagedEvent);
		}
	} else if (decision.accept) {
		solveTarget = finishAverage(&averagedEvent);
	}
	if (!averagedEvent.is_null())
		emit(std::move(averagedEvent));
	{
		std::lock_guard lock(mutex);
		decisions[decision.reason]++;
		if (decision.accept) {
			if (force)
				forceNext = false;
			View v;
			v.id = nextViewId++;
			v.frameName = det.frameName;
			v.sequence = det.sequence;
			v.timestampNs = det.timestampNs;
			v.acceptedUnixMs = unixMs();
			v.imageSize = det.imageSize;
			v.corners = det.corners;
			v.reason = decision.reason;
			v.gain = decision.gain;
			journalView(v);
			auto next = std::make_shared<std::vector<View>>(*views);
			next->push_back(v);
			views = std::move(next);
			solveTarget = requestSolveLocked(false);
			if (ctx.isVideo)
				average.begin(v.id, v.corners);
			acceptedEvent = { { "event", "view_accepted" }, { "id", v.id }, { "frame", v.frameName },
					  { "reason", v.reason }, { "gain", v.gain }, { "views", views->size() } };
		}
	}
	if (!acceptedEvent.is_null())
		emit(std::move(acceptedEvent));
	if (solveTarget) {
		// An offline replay waits for each solve, so the gate always sees the
		// calibration of every view before it: the run is reproducible.
		if (ctx.isLossless)
			waitSolve(solveTarget);
	}
	// The previous frame, found or not: a board right after a frame where it
	// could not be found (motion blur) has not been shown to be still.
	if (ctx.isVideo)
		previousDetection = std::move(det);
	maybeEmitCounters();
}

void Pipeline::Impl::onSourceDrained()
{
	{
		nlohmann::json ev;
		const uint64_t target = finishAverage(&ev);
		if (target) {
			emit(std::move(ev));
			waitSolve(target);
		}
	}
	spdlog::info("[{}] source ended after {} frames", cfg.name, framesDeliveredSnapshot());
	{
		std::lock_guard lock(mutex);
		if (state != State::Done)
			finishedPending = true;
	}
	std::unique_lock lock(solveMutex);
	solveCv.wait(lock, [this] { return solveCompleted >= solveRequested || solverStop; });
	lock.unlock();
	bool finished = false;
	{
		std::lock_guard l(mutex);
		finished = finishedPending;
		finishedPending = false;
	}
	if (finished && state_() != State::Done)
		setState(State::Finished, "source ended");
	std::lock_guard l(finishMutex);
	sourceFinished = true;
	finishCv.notify_all();
}

uint64_t Pipeline::Impl::framesDeliveredSnapshot()
{
	std::lock_guard lock(slotMutex);
	return framesDelivered;
}

Pipeline::State Pipeline::Impl::state_()
{
	std::lock_guard lock(mutex);
	return state;
}

void Pipeline::Impl::maybeEmitCounters()
{
	const auto now = std::chrono::steady_clock::now();
	if (now - lastCountersEvent < std::chrono::seconds(1))
		return;
	lastCountersEvent = now;
	if (!sink)
		return;
	nlohmann::json frames = countersJson();
	emit({ { "event", "frames" }, { "frames", frames } });
}

uint64_t Pipeline::Impl::requestSolveLocked(bool full)
{
	std::lock_guard lock(solveMutex);
	solveRequested++;
	if (full)
		fullSolveRequested = true;
	// A newer request makes a running incremental solve stale; cancel it unless
	// that has happened several times in a row (views arriving faster than we
	// solve must not starve the solver).
	if (solveStarted > solveCompleted && !currentSolveFull && consecutiveCancels < 3)
		cancelSolve = true;
	solveCv.notify_all();
	return solveRequested;
}

void Pipeline::Impl::waitSolve(uint64_t target)
{
	std::unique_lock lock(solveMutex);
	solveCv.wait(lock, [&] { return solveCompleted >= target || solverStop; });
}

void Pipeline::Impl::solverLoop()
{
	for (;;) {
		uint64_t target;
		bool full;
		{
			std::unique_lock lock(solveMutex);
			solveCv.wait(lock, [this] { return solveRequested > solveStarted || solverStop; });
			if (solverStop)
				return;
			target = solveRequested;
			full = fullSolveRequested;
			fullSolveRequested = false;
			solveStarted = target;
			cancelSolve = false;
		}

		std::shared_ptr<const std::vector<View>> snapshot;
		std::shared_ptr<const Calibration> warm;
		{
			std::lock_guard lock(mutex);
			snapshot = views;
			warm = calibration;
		}
		full = full || !warm || solvesSinceFull + 1 >= cfg.fullSolveEvery;
		{
			std::lock_guard lock(solveMutex);
			currentSolveFull = full;
			solveStartedAt = std::chrono::steady_clock::now();
		}

		const auto result = solve(*snapshot, full ? nullptr : warm.get());

		std::lock_guard lock(solveMutex);
		currentSolveFull = false;
		if (result == SolveResult::Cancelled) {
			consecutiveCancels++;
			// A newer request is pending; it also covers this one.
			solveCompleted = std::max(solveCompleted, target - 1);
		} else {
			consecutiveCancels = 0;
			solveCompleted = std::max(solveCompleted, target);
		}
		solveCv.notify_all();
	}
}

// Solves on `views` (held-out ones excluded). Publishes the result.
Pipeline::Impl::SolveResult Pipeline::Impl::solve(const std::vector<View> &all, const Calibration *warm)
{
	std::vector<ViewObservation> obs;
	obs.reserve(all.size());
	cv::Size size;
	for (const View &v : all) {
		if (v.heldOut)
			continue;
		if (size.empty())
			size = v.imageSize;
		if (v.imageSize != size) {
			spdlog::warn("[{}] view {} is {}x{}, others {}x{}: left out of the solve", cfg.name, v.id,
				     v.imageSize.width, v.imageSize.height, size.width, size.height);
			continue;
		}
		obs.push_back(v.observation());
	}

	CalibrationError err;
	if (static_cast<int>(obs.size()) < cfg.calibrator.minViews) {
		err.code = CalibrationError::Code::TooFewViews;
		err.message = std::to_string(obs.size()) + " usable view(s), at least " +
			      std::to_string(cfg.calibrator.minViews) + " needed";
		std::lock_guard lock(mutex);
		lastError = err;
		return SolveResult::Failed;
	}

	const auto t0 = std::chrono::steady_clock::now();
	auto result = calibrator.calibrate(cfg.pattern, size, obs, &err, warm, &cancelSolve);
	const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();

	if (!result) {
		if (err.code == CalibrationError::Code::Cancelled)
			return SolveResult::Cancelled;
		spdlog::warn("[{}] calibration failed ({}): {}", cfg.name, calibrationErrorCodeName(err.code),
			     err.message);
		std::lock_guard lock(mutex);
		lastError = err;
		lastSolveMs = ms;
		return SolveResult::Failed;
	}

	fillProvenance(*result, all.size());
	auto published = std::make_shared<const Calibration>(std::move(*result));
	{
		std::lock_guard lock(mutex);
		calibration = published;
		lastError.reset();
		lastSolveMs = ms;
		solveTimes.push_back(static_cast<float>(ms));
		if (solveTimes.size() > kMaxTimes)
			solveTimes.erase(solveTimes.begin(), solveTimes.begin() + kMaxTimes / 2);
		solvesSinceFull = warm ? solvesSinceFull + 1 : 0;
		solveCount++;
	}
	onNewCalibration(*published);
	assess(*published, all);
	return SolveResult::Ok;
}

void Pipeline::Impl::fillProvenance(Calibration &c, size_t viewCount) const
{
	SourceIdentity id;
	std::string description;
	std::map<std::string, std::string> fromSource;
	{
		std::lock_guard lock(mutex);
		id = identity;
		description = sourceDescription;
		fromSource = sourceProvenance;
	}
	auto &p = c.provenance;
	p["camera_name"] = cfg.name;
	p["source"] = cfg.sourceUri;
	p["source_description"] = description;
	p["source_identity"] = id.key();
	if (!id.card.empty())
		p["source_card"] = id.card;
	if (!id.busInfo.empty())
		p["source_bus_info"] = id.busInfo;
	for (const auto &[k, v] : fromSource)
		p["source_" + k] = v;
	p["gate"] = cfg.gate.mode == GateOptions::Mode::None ? "none" : "information";
	p["detector"] = cfg.detector.method == DetectorOptions::Method::Classic ? "classic" : "sector_based";
	p["views_kept"] = std::to_string(viewCount);
	p["software"] = std::string("calibd ") + CALIBD_VERSION;
}

void Pipeline::Impl::onNewCalibration(const Calibration &c)
{
	nlohmann::json ev = { { "event", "calibration" },
			      { "views", c.viewNames.size() },
			      { "rms", c.rms },
			      { "fx", c.model.fx() },
			      { "fy", c.model.fy() },
			      { "cx", c.model.cx() },
			      { "cy", c.model.cy() },
			      { "usable", c.summary.usable },
			      { "solve_ms", c.summary.timeMs } };
	emit(std::move(ev));

	// The last calibration survives a restart next to the journal.
	const std::string dir = stateDirForCamera();
	if (!dir.empty() && c.summary.usable) {
		std::string err;
		const int rc = writeIntrinsics(dir + "/calibration.yaml", c, OutputFormat::OpenCv, cfg.name, &err);
		std::lock_guard lock(mutex);
		if (rc < 0) {
			writeError = err;
			spdlog::error("[{}] {}", cfg.name, err);
		} else {
			writeError.clear();
		}
	}
}

// Runs the stop rule on a new calibration: uncertainty, coverage, guidance.
void Pipeline::Impl::assess(const Calibration &c, const std::vector<View> &kept)
{
	auto a = std::make_shared<const Assessment>(assessCalibration(cfg.pattern, c, kept, cfg.stop));
	bool newlyDone = false;
	bool newWarning = false;
	{
		std::lock_guard lock(mutex);
		newWarning = !a->warnings.empty() && (!assessment || assessment->warnings.empty());
		assessment = a;
		if (a->done && c.summary.usable && !doneReached) {
			doneReached = true;
			newlyDone = true;
		}
	}
	if (newWarning)
		spdlog::warn("[{}] {}", cfg.name, a->warnings.front());
	nlohmann::json ev = { { "event", "assessment" }, { "assessment", protocol::toJson(*a) } };
	emit(std::move(ev));
	if (!a->done && a->guidance.valid)
		emit({ { "event", "guidance" }, { "guidance", protocol::toJson(a->guidance) } });
	if (newlyDone)
		onDone(*a);
}

void Pipeline::Impl::onDone(const Assessment &a)
{
	setState(State::Done, a.brief());
	if (cfg.saveWhenDone && !cfg.outputPath.empty()) {
		std::shared_ptr<const Calibration> c;
		{
			std::lock_guard lock(mutex);
			c = calibration;
		}
		std::string err;
		if (c && writeIntrinsics(cfg.outputPath, *c, cfg.outputFormat, cfg.name, &err) == 0)
			emit({ { "event", "saved" }, { "path", cfg.outputPath } });
		else if (c) {
			std::lock_guard lock(mutex);
			writeError = err;
			spdlog::error("[{}] {}", cfg.name, err);
		}
	}
}

} // namespace calibd
