#pragma once

// The parts of one camera's pipeline that its threads share, each guarding itself,
// and what the detection worker and the solver call back into (events, state). Not
// for other users.
#include <functional>
#include <string>
#include <vector>

#include "frame_slot.h"
#include "frame_stats.h"
#include "latest_frame.h"
#include "pipeline.h"
#include "pipeline_results.h"
#include "solve_scheduler.h"
#include "source_supervisor.h"
#include "view_store.h"

namespace calibd {

struct PipelineParts {
	const PipelineConfig &cfg;
	FrameSlot &slot;
	ViewStore &store;
	SolveScheduler &scheduler;
	PipelineResults &results;
	FrameStats &stats;
	LatestFrame &latest;
	const SourceSupervisor &supervisor;
	// Delivers an event to the pipeline's sink (which must not block).
	std::function<void(const PipelineEvent &)> emit;
	// Sets the pipeline's state (logged and sent as an event when it changes).
	std::function<void(PipelineState, const std::string &)> setState;

	PipelineCounters counters() const;
};

// The camera's output files: the intrinsics at `path` (writeIntrinsics) and,
// when configured, Kalibr's camchain at cfg.kalibrPath, each atomically. 0, or
// the intrinsics' -errno / -EIO for the camchain with the reason in *error
// (-EINVAL, nothing written, for a lens Kalibr has no model for);
// what the camchain leaves out (a dropped k3 and its cost) in *notes.
int writeCalibrationFiles(const PipelineConfig &cfg, const std::string &path, const Calibration &calib,
			  std::vector<std::string> *notes, std::string *error);

// The frame counters and gate decisions, from the slot, the stats and the store.
PipelineCounters pipelineCounters(const FrameSlot &slot, const FrameStats &stats, const ViewStore &store);

} // namespace calibd
