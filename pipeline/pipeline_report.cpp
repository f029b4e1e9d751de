// Pipeline: what it reports — counters, status object, snapshot image.
#include <algorithm>

#include <opencv2/calib3d.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "pipeline_impl.h"
#include "protocol_payloads.h"

namespace calibd {

PipelineCounters Pipeline::Impl::counters() const
{
	PipelineCounters c;
	const FrameSlot::Counts slotCounts = slot.counts();
	c.framesDelivered = slotCounts.delivered;
	c.framesSkipped = slotCounts.skipped;
	FrameStats::Snapshot s = stats.snapshot();
	c.framesProcessed = s.processed;
	c.framesDetected = s.detected;
	c.decisions = std::move(s.decisions);
	c.viewsKept = store.size();
	return c;
}

nlohmann::json framesJson(const PipelineCounters &c)
{
	return { { "total", c.framesDelivered },     { "skipped", c.framesSkipped },
		 { "processed", c.framesProcessed }, { "detected", c.framesDetected },
		 { "accepted", c.viewsKept } };
}


nlohmann::json Pipeline::status() const
{
	const Impl &d = *impl_;
	const FrameStats::Snapshot stats = d.stats.snapshot();
	const PipelineResults::Snapshot r = d.results.snapshot();
	const SourceSupervisor::Info info = d.supervisor.info();
	const auto sourceCounters = d.supervisor.sourceCounters();
	const std::string journalError = d.store.journalError();
	PipelineCounters counters = d.counters();

	nlohmann::json j;
	j["name"] = config_.name;
	j["source"] = config_.sourceUri;
	j["pattern"] = config_.pattern.toString();
	j["output"] = config_.outputPath;
	j["frames"] = framesJson(counters);
	j["source_counters"] = sourceCounters ? nlohmann::json(*sourceCounters) : nlohmann::json(nullptr);
	j["state"] = pipelineStateName(r.state);
	j["state_message"] = r.stateMessage;
	j["views"] = counters.viewsKept;
	j["from_disk"] = r.fromDisk;
	j["identity"] = info.haveIdentity ? nlohmann::json(info.identity.key()) : nlohmann::json(nullptr);
	j["decisions"] = counters.decisions;
	j["timing_ms"] = { { "detect_median", stats.detectMedianMs },
			   { "solve_median", stats.solveMedianMs },
			   { "solve_last", stats.lastSolveMs } };
	j["calibration"] = r.calibration ? protocol::toJson(*r.calibration) : nlohmann::json(nullptr);
	j["done"] = r.done;
	j["assessment"] = r.assessment ? protocol::toJson(*r.assessment) : nlohmann::json(nullptr);
	if (r.assessment)
		protocol::addOperatorView(*r.assessment, &j);
	if (r.lastError)
		j["calibration_error"] = { { "code", calibrationErrorCodeName(r.lastError->code) },
					   { "message", r.lastError->message } };
	if (!journalError.empty() || !r.writeError.empty())
		j["persist_error"] = journalError.empty()    ? r.writeError
				     : r.writeError.empty() ? journalError
							    : journalError + "; " + r.writeError;
	return j;
}

std::optional<std::vector<uint8_t>> Pipeline::snapshotPng() const
{
	const Impl &d = *impl_;
	cv::Mat grey, bgr;
	Detection det;
	if (!d.latest.copy(&grey, &det))
		return std::nullopt;
	cv::cvtColor(grey, bgr, cv::COLOR_GRAY2BGR);
	const auto kept = d.store.snapshot();

	// Coverage overlay: every accepted corner as a small dot, tinted cells where boards were seen.
	cv::Mat overlay = bgr.clone();
	for (const View &v : *kept)
		for (const cv::Point2f &p : v.corners)
			cv::circle(overlay, p, 2, cv::Scalar(0, 200, 0), cv::FILLED);
	cv::addWeighted(overlay, 0.6, bgr, 0.4, 0.0, bgr);
	if (det.found)
		cv::drawChessboardCorners(bgr, config_.pattern.size(), det.corners, true);

	std::vector<uint8_t> png;
	if (!cv::imencode(".png", bgr, png))
		return std::nullopt;
	return png;
}

} // namespace calibd
