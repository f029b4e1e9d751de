// Pipeline: what it reports — counters, status object, the live picture and the
// report — and the files it writes its calibration to.
#include <algorithm>
#include <cerrno>

#include <opencv2/imgcodecs.hpp>

#include "camchain_io.h"
#include "pictures.h"
#include "pipeline_impl.h"

namespace calibd {

PipelineCounters pipelineCounters(const FrameSlot &slot, const FrameStats &stats, const ViewStore &store)
{
	PipelineCounters c;
	const FrameSlot::Counts slotCounts = slot.counts();
	c.frames.delivered = slotCounts.delivered;
	c.frames.skipped = slotCounts.skipped;
	FrameStats::Snapshot s = stats.snapshot();
	c.frames.processed = s.processed;
	c.frames.detected = s.detected;
	c.frames.kept = store.size();
	c.decisions = std::move(s.decisions);
	return c;
}

PipelineCounters PipelineParts::counters() const
{
	return pipelineCounters(slot, stats, store);
}

namespace {

std::string persistError(const std::string &journalError, const std::string &writeError)
{
	if (journalError.empty())
		return writeError;
	return writeError.empty() ? journalError : journalError + "; " + writeError;
}

} // namespace

// Gathered under the parts' locks, one part at a time.
CameraStatus Pipeline::status() const
{
	const Impl &d = *impl_;
	const FrameStats::Snapshot stats = d.stats.snapshot();
	const PipelineResults::Snapshot r = d.results.snapshot();
	const SourceSupervisor::Info info = d.supervisor.info();
	const PipelineCounters counters = pipelineCounters(d.slot, d.stats, d.store);

	CameraStatus s;
	s.name = config_.name;
	s.source = config_.sourceUri;
	s.pattern = config_.pattern.toString();
	s.output = config_.outputPath;
	s.frames = counters.frames;
	s.sourceCounters = d.supervisor.sourceCounters();
	s.state = r.state;
	s.stateMessage = r.stateMessage;
	s.views = counters.frames.kept;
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
	if (const std::optional<FrameOutcome> last = d.latest.outcome())
		s.lastFrame = LastFrame{ last->sequence, last->found, last->decision };
	return s;
}

std::optional<cv::Mat> Pipeline::liveImage(int maxWidth, uint64_t *frameSeq, int64_t *frameTimestampNs) const
{
	const Impl &d = *impl_;
	cv::Mat grey;
	Detection det;
	std::string decision;
	if (!d.latest.copy(&grey, &det, &decision))
		return std::nullopt;
	if (frameSeq)
		*frameSeq = det.sequence;
	if (frameTimestampNs)
		*frameTimestampNs = det.timestampNs;
	const auto kept = d.store.snapshot();
	const PipelineResults::Snapshot r = d.results.snapshot();
	const Guidance *guidance = r.assessment && !r.done ? &r.assessment->guidance : nullptr;
	const LiveScene scene{ config_.pattern, det, decision, *kept, guidance, r.done };
	return drawLivePicture(grey, scene, maxWidth).image;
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

std::optional<std::vector<uint8_t>> Pipeline::reportPng() const
{
	const Impl &d = *impl_;
	const auto kept = d.store.snapshot();
	const PipelineResults::Snapshot r = d.results.snapshot();
	cv::Size size;
	if (r.calibration)
		size = r.calibration->model.imageSize;
	else if (!kept->empty())
		size = kept->front().imageSize;
	if (size.width <= 0 || size.height <= 0)
		return std::nullopt;
	cv::Mat frame;
	Detection det;
	const bool haveFrame = d.latest.copy(&frame, &det);
	const ReportScene scene{ config_.name, config_.pattern, size, *kept, r.calibration.get(),
				 r.assessment.get(), config_.stop, haveFrame ? &frame : nullptr };
	const ReportPicture pic = drawReport(scene);
	std::vector<uint8_t> png;
	if (pic.image.empty() || !cv::imencode(".png", pic.image, png))
		return std::nullopt;
	return png;
}

int writeCalibrationFiles(const PipelineConfig &cfg, const std::string &path, const Calibration &calib,
			  std::vector<std::string> *notes, std::string *error)
{
	// A camera Kalibr has no model for is refused before either file is written.
	std::string cameraModel, distortionModel;
	if (!cfg.kalibrPath.empty() && !kalibrModelNames(calib.model.kind, &cameraModel, &distortionModel)) {
		if (error)
			*error = "camchain '" + cfg.kalibrPath + "': Kalibr has no " + lensKindName(calib.model.kind) +
				 " model; nothing written";
		return -EINVAL;
	}
	const int rc = writeIntrinsics(path, calib, cfg.outputFormat, cfg.name, error);
	if (rc < 0 || cfg.kalibrPath.empty())
		return rc;
	CamchainCamera cam;
	cam.model = calib.model;
	cam.rostopic = "/" + cfg.name + "/image_raw";
	return writeCamchain(cfg.kalibrPath, { cam }, notes, error) ? 0 : -EIO;
}

} // namespace calibd
