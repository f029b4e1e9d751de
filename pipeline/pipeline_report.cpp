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

protocol::FrameCounts frameCounts(const PipelineCounters &c)
{
	protocol::FrameCounts f;
	f.total = c.framesDelivered;
	f.skipped = c.framesSkipped;
	f.processed = c.framesProcessed;
	f.detected = c.framesDetected;
	f.accepted = c.viewsKept;
	return f;
}

namespace {

std::string persistError(const std::string &journalError, const std::string &writeError)
{
	if (journalError.empty())
		return writeError;
	return writeError.empty() ? journalError : journalError + "; " + writeError;
}

} // namespace

// Gathered under the parts' locks, turned into JSON outside them.
nlohmann::json Pipeline::status() const
{
	const Impl &d = *impl_;
	const FrameStats::Snapshot stats = d.stats.snapshot();
	const PipelineResults::Snapshot r = d.results.snapshot();
	const SourceSupervisor::Info info = d.supervisor.info();
	const PipelineCounters counters = d.counters();

	protocol::CameraStatus s;
	s.name = config_.name;
	s.source = config_.sourceUri;
	s.pattern = config_.pattern.toString();
	s.output = config_.outputPath;
	s.frames = frameCounts(counters);
	s.sourceCounters = d.supervisor.sourceCounters();
	s.state = pipelineStateName(r.state);
	s.stateMessage = r.stateMessage;
	s.views = counters.viewsKept;
	s.fromDisk = r.fromDisk;
	if (info.haveIdentity)
		s.identity = info.identity.key();
	s.decisions = counters.decisions;
	s.detectMedianMs = stats.detectMedianMs;
	s.solveMedianMs = stats.solveMedianMs;
	s.solveLastMs = stats.lastSolveMs;
	if (r.calibration)
		s.calibration = *r.calibration;
	s.done = r.done;
	if (r.assessment)
		s.assessment = *r.assessment;
	s.calibrationError = r.lastError;
	s.persistError = persistError(d.store.journalError(), r.writeError);
	return protocol::toJson(s);
}

std::optional<cv::Mat> Pipeline::liveImage(int maxWidth, uint64_t *frameSeq, int64_t *frameTimestampNs) const
{
	const Impl &d = *impl_;
	cv::Mat grey, bgr;
	Detection det;
	if (!d.latest.copy(&grey, &det))
		return std::nullopt;
	if (frameSeq)
		*frameSeq = det.sequence;
	if (frameTimestampNs)
		*frameTimestampNs = det.timestampNs;
	cv::cvtColor(grey, bgr, cv::COLOR_GRAY2BGR);
	const auto kept = d.store.snapshot();

	// Coverage overlay: every accepted corner as a small dot, tinted cells where boards were seen.
	cv::Mat overlay = bgr.clone();
	for (const View &v : *kept)
		for (const cv::Point2f &p : v.corners)
			cv::circle(overlay, p, 2, cv::Scalar(0, 200, 0), cv::FILLED);
	cv::addWeighted(overlay, 0.6, bgr, 0.4, 0.0, bgr);
	if (det.found) // a partial view's corners are drawn apart: they are no whole grid
		cv::drawChessboardCorners(bgr, config_.pattern.size(), det.corners, det.ids.empty());
	if (maxWidth > 0 && bgr.cols > maxWidth) {
		cv::Mat small;
		const double s = double(maxWidth) / bgr.cols;
		cv::resize(bgr, small, cv::Size(maxWidth, std::max(1, int(bgr.rows * s + 0.5))), 0, 0, cv::INTER_AREA);
		return small;
	}
	return bgr;
}

std::optional<std::vector<uint8_t>> Pipeline::snapshotPng() const
{
	const std::optional<cv::Mat> bgr = liveImage(0);
	if (!bgr)
		return std::nullopt;
	std::vector<uint8_t> png;
	if (!cv::imencode(".png", *bgr, png))
		return std::nullopt;
	return png;
}

} // namespace calibd
