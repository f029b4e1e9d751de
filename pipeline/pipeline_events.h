#pragma once

// The pipeline's events, one struct each, delivered to its EventSink from the
// pipeline's threads. The protocol turns them into JSON event messages
// (protocol::toJson(const PipelineEvent &, camera)); a sink must not block.
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <variant>

#include "assessment.h"
#include "calibration.h"
#include "pipeline_status.h"

namespace calibd::events {

struct StateChanged { // the pipeline's state changed
	PipelineState state = PipelineState::Idle;
	std::string message;
};

struct SourceTrouble { // the source stalled or failed (the supervisor deals with it)
	enum class Kind { Stall, Error };
	Kind kind = Kind::Error;
	std::string message;
};

struct ViewAccepted { // a view was kept, and is on disk
	uint64_t id = 0;
	std::string frame;  // the frame's name
	std::string reason; // the gate's reason
	double gain = 0.0;  // its information gain
	size_t viewsKept = 0;
};

struct ViewAveraged { // still frames were averaged into a kept view
	uint64_t id = 0;
	int frames = 0;
};

struct FramesCounted { // the frame counters, at most once a second
	FrameCounts frames;
};

struct Calibrated { // a solve finished
	std::shared_ptr<const Calibration> calibration;
};

struct Assessed { // the latest calibration was assessed (stop rule, coverage, guidance)
	std::shared_ptr<const Assessment> assessment;
};

struct GuidanceChanged { // where the next view is wanted (sent while not done)
	Guidance guidance;
};

struct Saved { // the calibration was written
	std::string path;
};

struct Warning { // something the operator should know that is not a state change
	std::string message;
};

} // namespace calibd::events

namespace calibd {

using PipelineEvent = std::variant<events::StateChanged, events::SourceTrouble, events::ViewAccepted,
				   events::ViewAveraged, events::FramesCounted, events::Calibrated, events::Assessed,
				   events::GuidanceChanged, events::Saved, events::Warning>;
using EventSink = std::function<void(const PipelineEvent &event)>;

const char *sourceTroubleKindName(events::SourceTrouble::Kind kind); // "stall", "error"

} // namespace calibd
