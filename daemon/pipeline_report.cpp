// Pipeline: what it reports — counters, status object, snapshot image.
#include <algorithm>

#include <opencv2/calib3d.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "pipeline_impl.h"
#include "protocol_payloads.h"

namespace calibd {

double Pipeline::Impl::median(std::vector<float> v)
{
	if (v.empty())
		return 0.0;
	auto mid = v.begin() + v.size() / 2;
	std::nth_element(v.begin(), mid, v.end());
	return *mid;
}

std::map<std::string, uint64_t> Pipeline::Impl::counters() const
{
	std::map<std::string, uint64_t> c;
	{
		std::lock_guard lock(slotMutex);
		c["frames_delivered"] = framesDelivered;
		c["frames_skipped"] = framesSkipped;
	}
	std::lock_guard lock(mutex);
	c["frames_processed"] = framesProcessed;
	c["frames_detected"] = framesDetected;
	c["views"] = views->size();
	for (const auto &[reason, n] : decisions)
		c["decision_" + reason] = n;
	return c;
}

nlohmann::json Pipeline::Impl::countersJson() const
{
	nlohmann::json frames;
	{
		std::lock_guard lock(slotMutex);
		frames["total"] = framesDelivered;
		frames["skipped"] = framesSkipped;
	}
	std::lock_guard lock(mutex);
	frames["processed"] = framesProcessed;
	frames["detected"] = framesDetected;
	frames["accepted"] = views->size();
	return frames;
}

// Keeps a copy of the latest processed frame (buffers reused) for `snapshot`.
void Pipeline::Impl::updateSnapshot(const cv::Mat &grey, const Detection &det)
{
	std::lock_guard lock(snapshotMutex);
	grey.copyTo(snapshotImage);
	snapshotDetection = det;
}

namespace {

// The figures an operator reads off `calibctl status`, flat in the camera object:
// ROS-style bars (fractions) and an image-grid map of where corners were seen,
// the projection uncertainty, what is missing and what to do next.
void addOperatorView(const Assessment &a, nlohmann::json *j)
{
	const Coverage &cov = a.coverage;
	const auto p = cov.progress();
	nlohmann::json c;
	c["x"] = p[0];
	c["y"] = p[1];
	c["size"] = p[2];
	c["skew"] = p[3];
	const int cols = cov.options().gridCols, rows = cov.options().gridRows;
	const auto &cells = cov.cells();
	nlohmann::json regions = nlohmann::json::array();
	for (int r = 0; r < rows; ++r) {
		nlohmann::json row = nlohmann::json::array();
		for (int col = 0; col < cols; ++col) {
			const size_t i = static_cast<size_t>(r * cols + col);
			// A cell counts as full from 3 views' worth of corners on.
			row.push_back(i < cells.size() ? std::min(1.0, cells[i] / 3.0) : 0.0);
		}
		regions.push_back(row);
	}
	c["regions"] = regions;
	Tilt lo, hi;
	if (cov.tiltRange(&lo, &hi))
		c["tilt_deg"] = { { "about_x", { lo.aboutX, hi.aboutX } }, { "about_y", { lo.aboutY, hi.aboutY } } };
	(*j)["coverage"] = c;
	(*j)["uncertainty"] = protocol::toJson(a.uncertainty);
	(*j)["missing"] = a.missing;
	if (!a.done && a.guidance.valid)
		(*j)["guidance"] = a.guidance.text;
}

} // namespace

nlohmann::json Pipeline::status() const
{
	const Impl &d = *impl_;
	nlohmann::json j;
	j["name"] = config_.name;
	j["source"] = config_.sourceUri;
	j["pattern"] = config_.pattern.toString();
	j["output"] = config_.outputPath;
	j["frames"] = d.countersJson();
	{
		std::lock_guard sourceLock(d.sourceMutex);
		j["source_counters"] = d.source ? nlohmann::json(d.source->counters()) : nlohmann::json(nullptr);
	}

	std::lock_guard lock(d.mutex);
	j["state"] = pipelineStateName(d.state);
	j["state_message"] = d.stateMessage;
	j["views"] = d.views->size();
	j["identity"] = d.haveIdentity ? nlohmann::json(d.identity.key()) : nlohmann::json(nullptr);
	j["decisions"] = d.decisions;
	j["timing_ms"] = { { "detect_median", Impl::median(d.detectTimes) },
			   { "solve_median", Impl::median(d.solveTimes) },
			   { "solve_last", d.lastSolveMs } };
	j["calibration"] = d.calibration ? protocol::toJson(*d.calibration) : nlohmann::json(nullptr);
	j["done"] = d.doneReached;
	j["assessment"] = d.assessment ? protocol::toJson(*d.assessment) : nlohmann::json(nullptr);
	if (d.assessment)
		addOperatorView(*d.assessment, &j);
	if (d.lastError)
		j["calibration_error"] = { { "code", calibrationErrorCodeName(d.lastError->code) },
					   { "message", d.lastError->message } };
	if (!d.journalError.empty() || !d.writeError.empty())
		j["persist_error"] = d.journalError.empty()  ? d.writeError
				     : d.writeError.empty() ? d.journalError
							    : d.journalError + "; " + d.writeError;
	return j;
}

std::optional<std::vector<uint8_t>> Pipeline::snapshotPng() const
{
	const Impl &d = *impl_;
	cv::Mat bgr;
	Detection det;
	{
		std::lock_guard lock(d.snapshotMutex);
		if (d.snapshotImage.empty())
			return std::nullopt;
		cv::cvtColor(d.snapshotImage, bgr, cv::COLOR_GRAY2BGR);
		det = d.snapshotDetection;
	}
	std::shared_ptr<const std::vector<View>> kept;
	{
		std::lock_guard lock(d.mutex);
		kept = d.views;
	}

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
