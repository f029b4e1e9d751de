// Pipeline: the public face — life cycle, the operator's commands, the wiring of
// the parts. The worker is DetectionWorker (detection_worker.cpp), the solver Solver (solver.cpp),
// the state directory in pipeline_state.cpp, the reports in pipeline_report.cpp.
#include <pthread.h>

#include <cerrno>
#include <chrono>
#include <cstdio>

#include "atomic_file.h"
#include "pipeline_impl.h"
#include "thread_priority.h"

namespace calibd {

const char *pipelineStateName(PipelineState s)
{
	switch (s) {
	case PipelineState::Idle:
		return "idle";
	case PipelineState::Opening:
		return "opening";
	case PipelineState::Capturing:
		return "capturing";
	case PipelineState::Reconnecting:
		return "reconnecting";
	case PipelineState::Finished:
		return "finished";
	case PipelineState::Done:
		return "done";
	case PipelineState::Failed:
		return "failed";
	}
	return "unknown";
}

const char *sourceTroubleKindName(events::SourceTrouble::Kind kind)
{
	return kind == events::SourceTrouble::Kind::Stall ? "stall" : "error";
}

SourceSupervisor::Hooks Pipeline::Impl::supervisorHooks(Impl *d)
{
	SourceSupervisor::Hooks h;
	h.setState = [d](SourceSupervisor::State s, const std::string &m) { d->onSupervisorState(s, m); };
	h.onFirstIdentity = [d](const SourceIdentity &id) { d->onFirstIdentity(id); };
	h.onSourceReady = [d](bool isVideo, bool isLossless) {
		d->slot.beginSource(isVideo, isLossless);
		// A lossless source's steps take seconds (stills' searches, a wait for each
		// solve): on a shared pool they get a thread of their own.
		if (!d->ownPool)
			d->detection->setDedicated(isLossless);
	};
	h.onFrame = [d](const Frame &f) { d->slot.put(f); };
	// The end's step waits for the last solves (seconds with many views): on a
	// thread of its own, not a shared one, so no other camera's frames wait on it.
	h.onEndOfStream = [d] {
		if (!d->ownPool)
			d->detection->setDedicated(true);
		d->slot.endOfStream();
	};
	h.onWarning = [d](const std::string &kind, const std::string &m) {
		using Kind = events::SourceTrouble::Kind;
		d->emit(events::SourceTrouble{ kind == "stall" ? Kind::Stall : Kind::Error, m });
	};
	h.createSource = d->cfg.sourceFactory;
	return h;
}

Pipeline::Impl::Impl(const PipelineConfig &c, EventSink s)
	: cfg(c), sink(std::move(s)), logger(logs::pipeline(), c.name), scheduler(c.fullSolveEvery),
	  supervisor(c.sourceUri, c.name, supervisorHooks(this)), worker(parts()), solver(parts())
{
}

PipelineParts Pipeline::Impl::parts()
{
	return PipelineParts{ cfg,
			      slot,
			      store,
			      scheduler,
			      results,
			      stats,
			      latest,
			      supervisor,
			      [this](const PipelineEvent &e) { emit(e); },
			      [this](State s, const std::string &m) { setState(s, m); } };
}

void Pipeline::Impl::emit(const PipelineEvent &event) const
{
	if (sink)
		sink(event);
}

void Pipeline::Impl::setState(State s, const std::string &message)
{
	if (!results.setState(s, message))
		return;
	// The one place a source's failure is logged: the driver reports it, the
	// supervisor hands it here. A one-shot run stops on it, and its caller
	// (calibd --once) reports it instead.
	if (s == State::Failed) {
		if (!cfg.oneShot)
			logger.error("{}", message);
	} else if (s == State::Reconnecting) {
		logger.warn("state reconnecting: {}", message);
	} else {
		logger.info("state {}{}{}", pipelineStateName(s), message.empty() ? "" : ": ", message);
	}
	emit(events::StateChanged{ s, message });
}

void Pipeline::Impl::onSupervisorState(SourceSupervisor::State s, const std::string &message)
{
	switch (s) {
	case SourceSupervisor::State::Opening:
		return setState(State::Opening, message);
	case SourceSupervisor::State::Capturing:
		return setState(State::Capturing, message);
	case SourceSupervisor::State::Reconnecting:
		return setState(State::Reconnecting, message);
	case SourceSupervisor::State::Failed:
		return setState(State::Failed, message);
	}
}

int Pipeline::Impl::openSource(std::string *error)
{
	std::string err;
	const int rc = supervisor.open(&err);
	if (rc < 0) {
		setState(State::Failed, err);
		if (error)
			*error = err;
	}
	return rc;
}

Pipeline::Pipeline(PipelineConfig config, EventSink sink)
	: config_(std::move(config)), impl_(std::make_unique<Impl>(config_, std::move(sink)))
{
}

Pipeline::~Pipeline()
{
	shutdown();
}

int Pipeline::start(bool capture, std::string *error)
{
	Impl &d = *impl_;
	if (d.started)
		return 0;
	d.started = true;
	if (!config_.outputPath.empty())
		removeStaleTemporaries(config_.outputPath);
	// The pool's threads are named calibd-detect, so that their CPU is told apart
	// in /proc (the detector's search threads, started from them, take the name
	// and the priority: below the capture threads', thread_priority.h).
	d.ownPool = !config_.detectionPool;
	d.pool = d.ownPool ? std::make_shared<DetectionPool>(1) : config_.detectionPool;
	d.detection = d.pool->join([&d] { d.worker.step(std::chrono::milliseconds(0)); });
	d.slot.setReadyHook([m = d.detection.get()](FrameSlot::Clock::time_point since) { m->ready(since); });
	d.solverThread = std::thread([&d] {
		pthread_setname_np(pthread_self(), "calibd-solve");
		lowerThisThreadPriority();
		d.solver.run();
	});
	// What a previous run of this camera left is shown before the camera is back.
	d.loadFromDisk();

	int rc = 0;
	if (capture) {
		d.supervisor.setWanted(true);
		rc = d.openSource(error);
	}
	if (!config_.oneShot)
		d.supervisor.startThread();
	return rc;
}

void Pipeline::stopCapture()
{
	impl_->supervisor.setWanted(false);
	impl_->supervisor.close();
	impl_->setState(State::Idle, "capture stopped");
}

int Pipeline::startCapture(std::string *error)
{
	impl_->supervisor.setWanted(true);
	if (impl_->supervisor.isOpen())
		return 0;
	return impl_->openSource(error);
}

void Pipeline::shutdown()
{
	Impl &d = *impl_;
	if (!d.started || d.shutDown)
		return;
	d.shutDown = true;
	// Unblock a lossless source waiting on the slot before stopping it.
	d.slot.stop();
	d.supervisor.stop();
	d.scheduler.stop();
	// After the slot's stop no frame calls the pool; the running step ends.
	d.detection->leave();
	d.detection.reset();
	d.pool.reset();
	if (d.solverThread.joinable())
		d.solverThread.join();
	d.results.markFinished();
}

void Pipeline::waitFinished()
{
	impl_->results.waitFinished();
}

void Pipeline::requestCapture()
{
	impl_->worker.requestCapture();
}

std::optional<Calibration> Pipeline::calibrateNow(bool wait, CalibrationError *error)
{
	Impl &d = *impl_;
	const uint64_t target = d.scheduler.request(true);
	if (!wait)
		return std::nullopt;
	d.scheduler.wait(target);
	const PipelineResults::Snapshot r = d.results.snapshot();
	if (r.lastError) {
		if (error)
			*error = *r.lastError;
		return std::nullopt;
	}
	if (!r.calibration) {
		if (error)
			*error = { CalibrationError::Code::TooFewViews, "no calibration yet" };
		return std::nullopt;
	}
	return *r.calibration;
}

int Pipeline::save(const std::string &path, std::string *written, std::string *error)
{
	Impl &d = *impl_;
	const PipelineResults::Snapshot r = d.results.snapshot();
	const std::string target = path.empty() ? config_.outputPath : path;
	auto fail = [&](int rc, const std::string &why) {
		if (error)
			*error = why;
		return rc;
	};
	if (target.empty())
		return fail(-EINVAL, "no output path: give one or configure the camera's output");
	if (!r.calibration)
		return fail(-ENODATA, "no calibration to save" +
					      (r.lastError ? ": " + r.lastError->message : std::string(" yet")));
	if (!r.calibration->summary.usable)
		return fail(-EINVAL, "refusing to write an unusable calibration: " + r.calibration->summary.termination);

	// The file says how good it is: the stop rule's verdict and any warning.
	Calibration out = *r.calibration;
	if (r.assessment) {
		const Assessment &a = *r.assessment;
		out.provenance["assessment"] = a.brief();
		for (size_t i = 0; i < a.warnings.size(); i++)
			out.provenance["warning" + (i ? std::to_string(i + 1) : std::string())] = a.warnings[i];
		if (a.uncertainty.valid) {
			char buf[64];
			snprintf(buf, sizeof(buf), "%.4f", a.uncertainty.worstPx);
			out.provenance["projection_uncertainty_worst_px"] = buf;
		}
	}
	std::string err;
	std::vector<std::string> notes;
	int rc = writeCalibrationFiles(config_, target, out, &notes, &err);
	for (const std::string &n : notes)
		d.logger.warn("{}: {}", config_.kalibrPath, n);
	if (rc < 0)
		return fail(rc, err);
	if (written)
		*written = target;
	d.emit(events::Saved{ target });
	return 0;
}

void Pipeline::reset()
{
	Impl &d = *impl_;
	// Answered once the reset is on disk: a kill -9 after the reply keeps it.
	d.store.reset().wait();
	d.stats.clearDecisions();
	d.results.reset(d.supervisor.isOpen());
}

bool Pipeline::discard(uint64_t viewId)
{
	Impl &d = *impl_;
	ViewStore::Ticket journaled;
	if (!d.store.discard(viewId, &journaled))
		return false;
	journaled.wait();
	if (d.store.size() == 0)
		d.results.dropCalibration();
	d.scheduler.request(true);
	return true;
}

Pipeline::State Pipeline::state() const
{
	return impl_->results.state();
}

Pipeline::Summary Pipeline::summary() const
{
	Summary s;
	const PipelineResults::Snapshot r = impl_->results.snapshot();
	s.state = r.state;
	s.stateMessage = r.stateMessage;
	s.fromDisk = r.fromDisk;
	if (r.calibration)
		s.rms = r.calibration->rms;
	s.views = impl_->store.size();
	return s;
}

std::vector<View> Pipeline::views() const
{
	return *impl_->store.snapshot();
}

std::shared_ptr<const std::vector<View>> Pipeline::viewsSnapshot() const
{
	return impl_->store.snapshot();
}

std::optional<Calibration> Pipeline::calibration() const
{
	const auto c = impl_->results.calibration();
	if (!c)
		return std::nullopt;
	return *c;
}

std::optional<CalibrationError> Pipeline::lastError() const
{
	return impl_->results.lastError();
}

std::shared_ptr<const Assessment> Pipeline::assessment() const
{
	return impl_->results.assessment();
}

bool Pipeline::done() const
{
	return impl_->results.done();
}

PipelineCounters Pipeline::counters() const
{
	return pipelineCounters(impl_->slot, impl_->stats, impl_->store);
}

double Pipeline::detectMedianMs() const
{
	return impl_->stats.detectMedianMs();
}

double Pipeline::lastSolveMs() const
{
	return impl_->stats.lastSolveMs();
}

bool Pipeline::healthy() const
{
	using namespace std::chrono;
	const auto now = steady_clock::now();
	// A solve that runs for minutes is a hung solver; a frame that has waited 10 s
	// for detection, a hung worker (or a pool whose threads never come to it).
	return !impl_->scheduler.hung(now, seconds(120)) && !impl_->slot.workerStuck(now, seconds(10));
}

} // namespace calibd
