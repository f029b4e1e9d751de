// Pipeline: the public face — life cycle and the operator's commands. The
// threads and what they do are in pipeline.cpp, the reports in pipeline_report.cpp.
#include <cerrno>
#include <chrono>

#include <spdlog/spdlog.h>

#include "atomic_file.h"
#include "pipeline_impl.h"
#include "protocol_payloads.h"

namespace calibd {

Pipeline::Pipeline(PipelineConfig config, EventSink sink)
	: config_(std::move(config))
{
	impl_ = std::make_unique<Impl>(config_, std::move(sink));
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
	d.worker = std::thread([&d] { d.workerLoop(); });
	d.solverThread = std::thread([&d] { d.solverLoop(); });

	int rc = 0;
	std::string err;
	if (capture) {
		{
			std::lock_guard lock(d.supervisorMutex);
			d.captureWanted = true;
		}
		rc = d.openSource(&err);
		if (rc < 0) {
			d.setState(State::Failed, err);
			if (error)
				*error = err;
		}
	}
	if (!config_.oneShot)
		d.supervisor = std::thread([&d] { d.supervisorLoop(); });
	return rc;
}

void Pipeline::stopCapture()
{
	Impl &d = *impl_;
	{
		std::lock_guard lock(d.supervisorMutex);
		d.captureWanted = false;
	}
	d.closeSource();
	d.setState(State::Idle, "capture stopped");
}

int Pipeline::startCapture(std::string *error)
{
	Impl &d = *impl_;
	{
		std::lock_guard lock(d.supervisorMutex);
		d.captureWanted = true;
	}
	{
		std::lock_guard lock(d.sourceMutex);
		if (d.source)
			return 0;
	}
	std::string err;
	int rc = d.openSource(&err);
	if (rc < 0) {
		d.setState(State::Failed, err);
		if (error)
			*error = err;
	}
	return rc;
}

void Pipeline::shutdown()
{
	Impl &d = *impl_;
	if (!d.started || d.shutDown)
		return;
	d.shutDown = true;
	{
		std::lock_guard lock(d.supervisorMutex);
		d.supervisorStop = true;
		d.captureWanted = false;
		d.supervisorCv.notify_all();
	}
	if (d.supervisor.joinable())
		d.supervisor.join();
	{
		// Unblock a lossless source waiting on the slot before stopping it.
		std::lock_guard lock(d.slotMutex);
		d.stopping = true;
		d.slotCv.notify_all();
	}
	d.closeSource();
	{
		std::lock_guard lock(d.solveMutex);
		d.solverStop = true;
		d.cancelSolve = true;
		d.solveCv.notify_all();
	}
	if (d.worker.joinable())
		d.worker.join();
	if (d.solverThread.joinable())
		d.solverThread.join();
	std::lock_guard lock(d.finishMutex);
	d.sourceFinished = true;
	d.finishCv.notify_all();
}

void Pipeline::waitFinished()
{
	Impl &d = *impl_;
	std::unique_lock lock(d.finishMutex);
	d.finishCv.wait(lock, [&d] {
		std::lock_guard l(d.mutex);
		return d.sourceFinished || d.state == State::Failed;
	});
}

void Pipeline::requestCapture()
{
	std::lock_guard lock(impl_->mutex);
	impl_->forceNext = true;
}

std::optional<Calibration> Pipeline::calibrateNow(bool wait, CalibrationError *error)
{
	Impl &d = *impl_;
	uint64_t target;
	{
		std::lock_guard lock(d.mutex);
		target = d.requestSolveLocked(true);
	}
	if (!wait)
		return std::nullopt;
	d.waitSolve(target);
	std::lock_guard lock(d.mutex);
	if (d.lastError) {
		if (error)
			*error = *d.lastError;
		return std::nullopt;
	}
	if (!d.calibration) {
		if (error)
			*error = { CalibrationError::Code::TooFewViews, "no calibration yet" };
		return std::nullopt;
	}
	return *d.calibration;
}

int Pipeline::save(const std::string &path, std::string *written, std::string *error)
{
	Impl &d = *impl_;
	std::shared_ptr<const Calibration> c;
	std::shared_ptr<const Assessment> a;
	std::optional<CalibrationError> lastErr;
	{
		std::lock_guard lock(d.mutex);
		c = d.calibration;
		a = d.assessment;
		lastErr = d.lastError;
	}
	const std::string target = path.empty() ? config_.outputPath : path;
	auto fail = [&](int rc, const std::string &why) {
		if (error)
			*error = why;
		return rc;
	};
	if (target.empty())
		return fail(-EINVAL, "no output path: give one or configure the camera's output");
	if (!c)
		return fail(-ENODATA, "no calibration to save" +
					      (lastErr ? ": " + lastErr->message : std::string(" yet")));
	if (!c->summary.usable)
		return fail(-EINVAL, "refusing to write an unusable calibration: " + c->summary.termination);

	// The file says how good it is: the stop rule's verdict and any warning.
	Calibration out = *c;
	if (a) {
		out.provenance["assessment"] = a->brief();
		for (size_t i = 0; i < a->warnings.size(); i++)
			out.provenance["warning" + (i ? std::to_string(i + 1) : std::string())] = a->warnings[i];
		if (a->uncertainty.valid) {
			char buf[64];
			snprintf(buf, sizeof(buf), "%.4f", a->uncertainty.worstPx);
			out.provenance["projection_uncertainty_worst_px"] = buf;
		}
	}
	std::string err;
	int rc = writeIntrinsics(target, out, config_.outputFormat, config_.name, &err);
	if (rc < 0)
		return fail(rc, err);
	if (written)
		*written = target;
	d.emit({ { "event", "saved" }, { "path", target } });
	return 0;
}

void Pipeline::reset()
{
	Impl &d = *impl_;
	std::lock_guard lock(d.mutex);
	d.views = std::make_shared<const std::vector<View>>();
	d.calibration.reset();
	d.assessment.reset();
	d.doneReached = false;
	d.lastError.reset();
	d.decisions.clear();
	if (d.journal) {
		std::string err;
		if (d.journal->appendReset(&err) < 0) {
			d.journalError = err;
			spdlog::error("[{}] {}", config_.name, err);
		}
	}
	if (d.state == State::Done) {
		std::lock_guard sl(d.sourceMutex);
		d.state = d.source ? State::Capturing : State::Idle;
	}
}

bool Pipeline::discard(uint64_t viewId)
{
	Impl &d = *impl_;
	std::lock_guard lock(d.mutex);
	auto next = std::make_shared<std::vector<View>>();
	for (const View &v : *d.views)
		if (v.id != viewId)
			next->push_back(v);
	if (next->size() == d.views->size())
		return false;
	d.views = std::move(next);
	if (d.journal) {
		std::string err;
		if (d.journal->appendDiscard(viewId, &err) < 0) {
			d.journalError = err;
			spdlog::error("[{}] {}", config_.name, err);
		}
	}
	if (d.views->empty())
		d.calibration.reset();
	d.requestSolveLocked(true);
	return true;
}

Pipeline::State Pipeline::state() const
{
	std::lock_guard lock(impl_->mutex);
	return impl_->state;
}

std::vector<View> Pipeline::views() const
{
	std::lock_guard lock(impl_->mutex);
	return *impl_->views;
}

std::optional<Calibration> Pipeline::calibration() const
{
	std::lock_guard lock(impl_->mutex);
	if (!impl_->calibration)
		return std::nullopt;
	return *impl_->calibration;
}

std::optional<CalibrationError> Pipeline::lastError() const
{
	std::lock_guard lock(impl_->mutex);
	return impl_->lastError;
}

nlohmann::json Pipeline::assessment() const
{
	std::lock_guard lock(impl_->mutex);
	return impl_->assessment ? protocol::toJson(*impl_->assessment) : nlohmann::json(nullptr);
}

bool Pipeline::done() const
{
	std::lock_guard lock(impl_->mutex);
	return impl_->doneReached;
}

std::map<std::string, uint64_t> Pipeline::counters() const
{
	return impl_->counters();
}

double Pipeline::detectMedianMs() const
{
	std::lock_guard lock(impl_->mutex);
	return Impl::median(impl_->detectTimes);
}

double Pipeline::lastSolveMs() const
{
	std::lock_guard lock(impl_->mutex);
	return impl_->lastSolveMs;
}

bool Pipeline::healthy() const
{
	using namespace std::chrono;
	Impl &d = *impl_;
	const auto now = steady_clock::now();
	{
		std::lock_guard lock(d.solveMutex);
		// A solve that runs for minutes is a hung solver.
		if (d.solveStarted > d.solveCompleted && now - d.solveStartedAt > seconds(120))
			return false;
	}
	std::lock_guard lock(d.slotMutex);
	// The worker wakes at least every 500 ms; a frame it has not taken for 10 s means it hangs.
	return !(d.slotFull && now - d.workerHeartbeat > seconds(10));
}

} // namespace calibd
