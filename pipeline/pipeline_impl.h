#pragma once

// Private state of a Pipeline, shared by pipeline.cpp (threads and control)
// and pipeline_report.cpp (status, counters, snapshot). Not for other users.

#include <chrono>
#include <condition_variable>
#include <memory>
#include <mutex>
#include <optional>
#include <thread>

#include <opencv2/core/mat.hpp>

#include "frame_source.h"
#include "hold_average.h"
#include "pipeline.h"
#include "view_journal.h"

namespace calibd {

struct Pipeline::Impl {
	using Clock = std::chrono::steady_clock;
	static constexpr size_t kMaxTimes = 100000;
	static constexpr double kStillsBudgetMs = 10000.0;

	Impl(const PipelineConfig &c, EventSink s);

	// pipeline.cpp
	void emit(nlohmann::json event);
	void setState(State s, const std::string &message);
	int openSource(std::string *error);
	void closeSource();
	void onSourceEvent(FrameSource::Event e, const std::string &message);
	void supervisorLoop();
	void onFrame(const Frame &f);
	void workerLoop();
	// What the worker takes from the slot with a frame: the source's kind as it was
	// when the frame was delivered (a reconnect may change it meanwhile).
	struct FrameContext {
		uint64_t sequence = 0;
		int64_t timestampNs = 0;
		bool isVideo = false;
		bool isLossless = false;
	};
	void processFrame(const cv::Mat &grey, const FrameContext &ctx, const std::string &name);
	void onSourceDrained();
	uint64_t framesDeliveredSnapshot();
	State state_();
	void maybeEmitCounters();
	std::string stateDirForCamera() const;
	void loadJournal();
	void journalView(const View &v);
	// Ends the average of the view being held (HoldAverager): a view averaged
	// over more than one frame replaces the accepted one (store, journal) and
	// is solved again. Returns the solve to wait for, or 0.
	uint64_t finishAverage(nlohmann::json *event);
	uint64_t requestSolveLocked(bool full);
	void waitSolve(uint64_t target);
	void solverLoop();
	enum class SolveResult { Ok, Failed, Cancelled };
	SolveResult solve(const std::vector<View> &views, const Calibration *warm);
	void fillProvenance(Calibration &c, size_t viewCount) const;
	void onNewCalibration(const Calibration &c);
	void assess(const Calibration &c, const std::vector<View> &kept);
	void onDone(const Assessment &a);

	// pipeline_report.cpp
	std::map<std::string, uint64_t> counters() const;
	nlohmann::json countersJson() const;
	void updateSnapshot(const cv::Mat &grey, const Detection &det);
	static double median(std::vector<float> v);

	const PipelineConfig &cfg;
	EventSink sink;
	Detector detector;
	PoseGate gate;
	Calibrator calibrator;
	bool started = false;
	bool shutDown = false;

	// Guarded by `mutex`: state, views, results, counters of decisions, and what
	// openSource() learns about the source that other threads read (identity,
	// description, provenance, the journal).
	mutable std::mutex mutex;
	State state = State::Idle;
	std::string stateMessage;
	std::shared_ptr<const std::vector<View>> views; // copy-on-write
	uint64_t nextViewId = 1;
	std::shared_ptr<const Calibration> calibration;
	std::shared_ptr<const Assessment> assessment; // of `calibration`
	bool doneReached = false;  // the stop rule was met (cleared by reset/start)
	std::optional<CalibrationError> lastError;
	std::string journalError; // the view journal cannot be opened or appended to
	std::string writeError;   // the state calibration or the output cannot be written
	std::map<std::string, uint64_t> decisions;
	uint64_t framesProcessed = 0;
	uint64_t framesDetected = 0;
	std::vector<float> detectTimes;
	std::vector<float> solveTimes;
	double lastSolveMs = 0.0;
	int solvesSinceFull = 0;
	uint64_t solveCount = 0;
	bool forceNext = false;
	bool finishedPending = false;

	// Serializes openSource() and closeSource(): the supervisor and the operator's
	// start/stop may both open or close, and only one source may exist at a time.
	std::mutex openMutex;
	bool sourceDescriptionSet = false; // guarded by openMutex

	// The source; set and reset by openSource/closeSource.
	mutable std::mutex sourceMutex;
	std::unique_ptr<FrameSource> source;

	// Written by openSource() under `mutex` (and openMutex), read under `mutex`.
	SourceIdentity identity; // of the first camera opened; later opens must match it
	bool haveIdentity = false;
	std::map<std::string, std::string> sourceProvenance;
	std::string sourceDescription;
	std::unique_ptr<ViewJournal> journal;

	// The latest-frame slot, guarded by `slotMutex`.
	mutable std::mutex slotMutex;
	std::condition_variable slotCv;
	cv::Mat slotImage;
	uint64_t slotSequence = 0;
	int64_t slotTimestampNs = 0;
	std::string slotName;
	bool slotFull = false;
	bool stopping = false;
	bool sourceEnded = false;
	bool drained = false;
	bool isVideo = false;
	bool isLossless = false;
	bool forgetPrevious = false; // a new source: the worker drops previousDetection
	uint64_t framesDelivered = 0;
	uint64_t framesSkipped = 0;
	Clock::time_point lastFrameAt{};
	Clock::time_point workerHeartbeat = Clock::now();

	// Worker-thread only.
	std::thread worker;
	cv::Mat workImage;
	std::optional<Detection> previousDetection;
	HoldAverager average;
	bool finishedEarly = false; // one-shot: the stop rule was met
	Clock::time_point lastCountersEvent{};

	// Latest frame for `snapshot`, guarded by `snapshotMutex`.
	mutable std::mutex snapshotMutex;
	cv::Mat snapshotImage;
	Detection snapshotDetection;

	// Solver, guarded by `solveMutex`.
	std::thread solverThread;
	mutable std::mutex solveMutex;
	std::condition_variable solveCv;
	uint64_t solveRequested = 0;
	uint64_t solveStarted = 0;
	uint64_t solveCompleted = 0;
	bool fullSolveRequested = false;
	bool currentSolveFull = false;
	int consecutiveCancels = 0;
	bool solverStop = false;
	Clock::time_point solveStartedAt{};
	std::atomic<bool> cancelSolve{ false };

	// Supervisor (open, retry, reconnect), guarded by `supervisorMutex`.
	std::thread supervisor;
	std::mutex supervisorMutex;
	std::condition_variable supervisorCv;
	bool captureWanted = false;
	bool disconnected = false;
	bool supervisorStop = false;

	// End of a finite source.
	std::mutex finishMutex;
	std::condition_variable finishCv;
	bool sourceFinished = false;
};

} // namespace calibd
