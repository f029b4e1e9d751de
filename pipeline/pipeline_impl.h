#pragma once

// Private wiring of a Pipeline: its parts, each with one lock and one job, and
// the state only the detection worker or the solver thread touches. Threads:
// the driver's (FrameSlot::put), the detection worker (pipeline_worker.cpp), the
// solver (pipeline_solve.cpp), the supervisor (SourceSupervisor), the journal
// writer (JournalWriter). Not for other users.

#include <atomic>
#include <chrono>
#include <memory>
#include <optional>
#include <string>
#include <thread>

#include <nlohmann/json.hpp>
#include <opencv2/core/mat.hpp>

#include "component_log.h"
#include "frame_slot.h"
#include "model_selection.h"
#include "frame_stats.h"
#include "hold_average.h"
#include "latest_frame.h"
#include "pipeline.h"
#include "pipeline_results.h"
#include "protocol_payloads.h"
#include "solve_scheduler.h"
#include "source_supervisor.h"
#include "view_store.h"

namespace calibd {

// The "frames" object of `status` and of the "frames" event.
protocol::FrameCounts frameCounts(const PipelineCounters &c);

struct CameraState;

struct Pipeline::Impl {
	using Clock = std::chrono::steady_clock;
	static constexpr double kStillsBudgetMs = 10000.0;

	Impl(const PipelineConfig &c, EventSink s);

	// pipeline.cpp: events and state
	static SourceSupervisor::Hooks supervisorHooks(Impl *d);
	void emit(nlohmann::json event);
	void setState(State s, const std::string &message);
	void onSupervisorState(SourceSupervisor::State s, const std::string &message);
	int openSource(std::string *error);

	// pipeline_state.cpp: what the state directory holds
	void loadFromDisk();
	void onFirstIdentity(const SourceIdentity &id);
	void adoptCameraState(CameraState state, bool fromDisk);
	std::string cameraDir() const;

	// pipeline_worker.cpp: the detection worker
	void workerLoop();
	void onNewSource();
	void useStillsBudget(bool video);
	void processFrame(const cv::Mat &grey, const FrameSlot::FrameContext &ctx, const std::string &name);
	Detection detect(const cv::Mat &grey, const FrameSlot::FrameContext &ctx, const std::string &name);
	GateDecision decide(const Detection &det, const FrameSlot::FrameContext &ctx, bool force);
	uint64_t followHold(const Detection &det, GateDecision *decision);
	uint64_t acceptView(const Detection &det, const GateDecision &decision, const FrameSlot::FrameContext &ctx);
	// Ends the average of the view being held (HoldAverager): a view averaged over
	// more than one frame replaces the accepted one (store, journal) and is solved
	// again. Returns the solve to wait for, or 0.
	uint64_t finishAverage();
	void onSourceDrained();
	void maybeEmitCounters();

	// pipeline_solve.cpp: the solver thread
	void solverLoop();
	SolveScheduler::Outcome solve(const std::vector<View> &views, const Calibration *warm);
	// model: auto — the candidates fitted anew on a full solve (or until there
	// is a choice); the solver thread only.
	void updateModelSelection(const std::vector<ViewObservation> &obs, cv::Size size, bool full);
	void fillProvenance(Calibration &c, size_t viewCount) const;
	void onNewCalibration(const Calibration &c);
	void assess(const Calibration &c, const std::vector<View> &kept);
	void onDone(const Assessment &a);

	// pipeline_report.cpp
	PipelineCounters counters() const;

	const PipelineConfig &cfg;
	const EventSink sink;
	const logs::CameraLog logger; // the pipeline's log, for this camera
	PoseGate gate;
	Calibrator calibrator;
	ModelSelection selection; // model: auto's last choice (solver thread)
	ModelSelectionMemory selectionMemory; // its fits, where the next starts (solver thread)

	// The parts; each guards itself.
	FrameSlot slot;
	ViewStore store;
	SolveScheduler scheduler;
	PipelineResults results;
	FrameStats stats;
	LatestFrame latest;
	SourceSupervisor supervisor;
	std::atomic<bool> forceNext{ false }; // the operator's `capture`

	// Set by start() before any thread runs, then by onFirstIdentity() on the
	// thread that opens (serialized by the supervisor): the identity key whose
	// state directory is in use, and whether it only comes from a previous run.
	std::string diskIdentityKey;

	// The detection worker's own. The detector is replaced (never copied) by the
	// worker itself, between two frames.
	std::unique_ptr<Detector> detector;
	bool stillsBudget = false;
	cv::Mat workImage;
	std::optional<Detection> previousDetection;
	HoldAverager average;
	bool finishedEarly = false; // one-shot: the stop rule was met
	Clock::time_point lastCountersEvent{};

	// Life cycle (the owner's thread).
	bool started = false;
	bool shutDown = false;
	std::thread worker;
	std::thread solverThread;
};

} // namespace calibd
