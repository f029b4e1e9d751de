#pragma once

// Private wiring of a Pipeline: its parts, each with one lock and one job, the
// detection worker and the solver. Threads: the driver's (FrameSlot::put), the
// detection worker's steps (DetectionWorker, detection_worker.h, on a
// DetectionPool's threads: the daemon's, or one of its own), the solver (Solver,
// solver.h), the supervisor (SourceSupervisor), the journal writer (JournalWriter).
// Not for other users.

#include <string>
#include <thread>

#include "component_log.h"
#include "detection_pool.h"
#include "detection_worker.h"
#include "frame_slot.h"
#include "frame_stats.h"
#include "latest_frame.h"
#include "pipeline.h"
#include "pipeline_parts.h"
#include "pipeline_results.h"
#include "solve_scheduler.h"
#include "solver.h"
#include "source_supervisor.h"
#include "view_store.h"

namespace calibd {

struct CameraState;

struct Pipeline::Impl {
	Impl(const PipelineConfig &c, EventSink s);

	// pipeline.cpp: events and state
	static SourceSupervisor::Hooks supervisorHooks(Impl *d);
	void emit(const PipelineEvent &event) const;
	void setState(State s, const std::string &message);
	void onSupervisorState(SourceSupervisor::State s, const std::string &message);
	int openSource(std::string *error);
	PipelineParts parts();

	// pipeline_state.cpp: what the state directory holds
	void loadFromDisk();
	void onFirstIdentity(const SourceIdentity &id);
	void adoptCameraState(CameraState state, bool fromDisk);

	const PipelineConfig &cfg;
	const EventSink sink;
	const logs::CameraLog logger; // the pipeline's log, for this camera

	// The parts; each guards itself.
	FrameSlot slot;
	ViewStore store;
	SolveScheduler scheduler;
	PipelineResults results;
	FrameStats stats;
	LatestFrame latest;
	SourceSupervisor supervisor;

	// Set by start() before any thread runs, then by onFirstIdentity() on the
	// thread that opens (serialized by the supervisor): the identity key whose
	// state directory is in use, and whether it only comes from a previous run.
	std::string diskIdentityKey;

	// The two threads' own parts (after the shared ones, which they refer to).
	DetectionWorker worker;
	Solver solver;

	// Life cycle (the owner's thread).
	bool started = false;
	bool shutDown = false;
	std::thread solverThread;
	// The worker's steps run here (after the worker, which they call: left first).
	std::shared_ptr<DetectionPool> pool;
	std::shared_ptr<DetectionPool::Member> detection;
	bool ownPool = false;
};

} // namespace calibd
