#pragma once

// The detection worker: takes the latest frame from the slot, detects the board,
// asks the gate, keeps views (on disk before they are announced), averages the
// frames of a held board into its view, and ends a finite source's run. Its steps
// run on a detection pool's threads (DetectionPool), one at a time; what only they
// touch lives here; the parts it shares are in PipelineParts.
#include <atomic>
#include <chrono>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>

#include <opencv2/core/mat.hpp>

#include "board_tracker.h"
#include "component_log.h"
#include "detector.h"
#include "hold_average.h"
#include "pipeline_parts.h"
#include "pose_gate.h"

namespace calibd {

class DetectionWorker {
public:
	using Clock = std::chrono::steady_clock;
	// A still's search budget: seconds, not the live budget (useStillsBudget()).
	static constexpr double kStillsBudgetMs = 10000.0;

	explicit DetectionWorker(PipelineParts parts);
	DetectionWorker(const DetectionWorker &) = delete;
	DetectionWorker &operator=(const DetectionWorker &) = delete;

	// A thread of its own: steps until the slot is stopped.
	void run();
	// One step: the slot's frame (waiting up to `wait` for one), or the end of its
	// source. False once the slot is stopped. One thread at a time (a pool's steps
	// of one camera are serial).
	bool step(std::chrono::milliseconds wait);
	// Accept the next good detection regardless of gain (the operator's `capture`);
	// any thread.
	void requestCapture() { forceNext_ = true; }

private:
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
	// A record the journal could not take: logged and sent as a warning event.
	void notOnDisk(const std::string &what);
	void onSourceDrained();
	void maybeEmitCounters();

	PipelineParts p_;
	const logs::CameraLog logger_; // the pipeline's log, for this camera
	PoseGate gate_;
	// Replaced (never copied) by the worker itself, between two frames.
	std::unique_ptr<Detector> detector_;
	// Follows the board between a video's frames; the search runs where it cannot.
	BoardTracker tracker_;
	bool stillsBudget_ = false;
	cv::Mat workImage_;
	std::string frameName_;
	std::optional<Detection> previousDetection_;
	// The gate's quality checks alone (PipelineConfig::onStillDetection).
	bool stillAndSharp(const Detection &det, const FrameSlot::FrameContext &ctx) const;
	HoldAverager average_;
	bool finishedEarly_ = false; // one-shot: the stop rule was met
	Clock::time_point lastCountersEvent_{};
	std::atomic<bool> forceNext_{ false }; // the operator's `capture`
};

} // namespace calibd
