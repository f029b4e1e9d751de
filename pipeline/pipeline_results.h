#pragma once

#include <condition_variable>
#include <memory>
#include <mutex>
#include <optional>
#include <string>

#include "assessment.h"
#include "calibration.h"
#include "pipeline.h"

namespace calibd {

// What one camera's pipeline has come to: its state, the latest calibration
// and its assessment (immutable, shared), whether the stop rule was met, the
// errors to report, and the end of a finite source. One lock, held only to
// swap a pointer or copy a few fields; waitFinished() waits on it.
class PipelineResults {
public:
	using State = Pipeline::State;

	struct Snapshot {
		State state = State::Idle;
		std::string stateMessage;
		std::shared_ptr<const Calibration> calibration;
		std::shared_ptr<const Assessment> assessment; // of `calibration`
		bool done = false;
		std::optional<CalibrationError> lastError;
		std::string writeError; // the state calibration or the output cannot be written
		bool fromDisk = false;  // views and calibration come from the state directory
	};

	// False when nothing changed.
	bool setState(State s, const std::string &message);
	State state() const;

	// A new calibration; the last error is cleared.
	void publish(std::shared_ptr<const Calibration> c);
	void fail(const CalibrationError &e);
	// A new assessment of the published calibration. Returns whether the stop
	// rule is met for the first time; *firstWarning says whether it brings the
	// first warning.
	bool assess(std::shared_ptr<const Assessment> a, bool usable, bool *firstWarning);
	void setWriteError(const std::string &error);
	// The last calibration read from the state directory, shown (marked as from
	// disk) until the source opens.
	void restoreFromDisk(std::optional<Calibration> c);
	void setFromDisk(bool fromDisk);
	// The views are gone (reset): calibration, assessment, done and error too.
	// A Done state goes back to Capturing (`capturing`) or Idle.
	void reset(bool capturing);
	void dropCalibration();

	std::shared_ptr<const Calibration> calibration() const;
	std::shared_ptr<const Assessment> assessment() const;
	std::optional<CalibrationError> lastError() const;
	bool done() const;
	Snapshot snapshot() const;

	void markFinished(); // a finite source ended (or the pipeline shut down)
	// Until markFinished() or the state is Failed.
	void waitFinished();

private:
	mutable std::mutex mutex_;
	std::condition_variable finishedCv_;
	Snapshot s_;
	bool finished_ = false;
};

} // namespace calibd
