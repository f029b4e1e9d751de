#include "pipeline_results.h"

#include <utility>

namespace calibd {

bool PipelineResults::setState(State s, const std::string &message)
{
	std::lock_guard lock(mutex_);
	if (s_.state == s && s_.stateMessage == message)
		return false;
	s_.state = s;
	s_.stateMessage = message;
	if (s == State::Failed)
		finishedCv_.notify_all();
	return true;
}

PipelineResults::State PipelineResults::state() const
{
	std::lock_guard lock(mutex_);
	return s_.state;
}

void PipelineResults::publish(std::shared_ptr<const Calibration> c)
{
	std::lock_guard lock(mutex_);
	s_.calibration = std::move(c);
	s_.lastError.reset();
}

void PipelineResults::fail(const CalibrationError &e)
{
	std::lock_guard lock(mutex_);
	s_.lastError = e;
}

bool PipelineResults::assess(std::shared_ptr<const Assessment> a, bool usable, bool *firstWarning)
{
	std::lock_guard lock(mutex_);
	*firstWarning = !a->warnings.empty() && (!s_.assessment || s_.assessment->warnings.empty());
	const bool newlyDone = a->done && usable && !s_.done;
	s_.assessment = std::move(a);
	if (newlyDone)
		s_.done = true;
	return newlyDone;
}

void PipelineResults::setWriteError(const std::string &error)
{
	std::lock_guard lock(mutex_);
	s_.writeError = error;
}

void PipelineResults::restoreFromDisk(std::optional<Calibration> c)
{
	std::lock_guard lock(mutex_);
	s_.fromDisk = true;
	if (c && !s_.calibration)
		s_.calibration = std::make_shared<const Calibration>(std::move(*c));
}

void PipelineResults::setFromDisk(bool fromDisk)
{
	std::lock_guard lock(mutex_);
	s_.fromDisk = fromDisk;
}

void PipelineResults::reset(bool capturing)
{
	std::lock_guard lock(mutex_);
	s_.calibration.reset();
	s_.assessment.reset();
	s_.done = false;
	s_.lastError.reset();
	if (s_.state == State::Done)
		s_.state = capturing ? State::Capturing : State::Idle;
}

void PipelineResults::dropCalibration()
{
	std::lock_guard lock(mutex_);
	s_.calibration.reset();
}

std::shared_ptr<const Calibration> PipelineResults::calibration() const
{
	std::lock_guard lock(mutex_);
	return s_.calibration;
}

std::shared_ptr<const Assessment> PipelineResults::assessment() const
{
	std::lock_guard lock(mutex_);
	return s_.assessment;
}

std::optional<CalibrationError> PipelineResults::lastError() const
{
	std::lock_guard lock(mutex_);
	return s_.lastError;
}

bool PipelineResults::done() const
{
	std::lock_guard lock(mutex_);
	return s_.done;
}

PipelineResults::Snapshot PipelineResults::snapshot() const
{
	std::lock_guard lock(mutex_);
	return s_;
}

void PipelineResults::markFinished()
{
	std::lock_guard lock(mutex_);
	finished_ = true;
	finishedCv_.notify_all();
}

void PipelineResults::waitFinished()
{
	std::unique_lock lock(mutex_);
	finishedCv_.wait(lock, [this] { return finished_ || s_.state == State::Failed; });
}

} // namespace calibd
