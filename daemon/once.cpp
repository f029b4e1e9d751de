#include "once.h"

#include <cstdio>
#include <cstdlib>

#include <unistd.h>

#include <nlohmann/json.hpp>
#include <spdlog/spdlog.h>

#include "assessment.h"
#include "cross_validation.h"
#include "logging.h"
#include "once_progress.h"
#include "protocol_payloads.h"

namespace calibd {

namespace {

void printHuman(const Calibration &c, const CameraStatus &status, const std::string &written)
{
	const CameraModel &m = c.model;
	const auto d = m.distortion();
	const auto &sd = c.stddev;
	printf("calibration of %dx%d from %zu views (%d corners), RMS %.4f px\n", m.imageSize.width,
	       m.imageSize.height, c.viewNames.size(), c.cornersUsed, c.rms);
	printf("  fx %.4f ± %.4f   fy %.4f ± %.4f\n", m.fx(), sd[CameraModel::Fx], m.fy(), sd[CameraModel::Fy]);
	printf("  cx %.4f ± %.4f   cy %.4f ± %.4f\n", m.cx(), sd[CameraModel::Cx], m.cy(), sd[CameraModel::Cy]);
	const std::vector<std::string> names = m.parameterNames();
	printf("  model %s (%s):", lensKindName(m.kind), rosDistortionModel(m.kind));
	for (size_t i = 0; i < d.size(); ++i)
		printf(" %s %.6f", names[CameraModel::kDistortion + i].c_str(), d[i]);
	printf("\n");
	const FrameCounts &f = status.frames;
	printf("  frames: %llu delivered, %llu detected, %llu views kept\n", static_cast<unsigned long long>(f.delivered),
	       static_cast<unsigned long long>(f.detected), static_cast<unsigned long long>(f.kept));
	printf("  solver: %s\n", c.summary.brief().c_str());
	if (c.outliersDropped > 0)
		printf("  outliers: %d corners dropped (over %.2f px), %zu views dropped\n", c.outliersDropped,
		       c.outlierThresholdPx, c.droppedViews.size());
	for (const std::string &v : c.unposedViews)
		printf("  left out: %s (no pose puts its board in front of the camera)\n", v.c_str());
	if (const std::optional<Assessment> &a = status.assessment) {
		if (a->uncertainty.valid)
			printf("  projection uncertainty (1 sigma): worst %.3f px, mean %.3f px\n", a->uncertainty.worstPx,
			       a->uncertainty.meanPx);
		printf("  %s\n", a->done ? "done: the stop rule is met" : "not done");
		for (const std::string &w : a->warnings)
			printf("  warning: %s\n", w.c_str());
	}
	if (!written.empty())
		printf("  written to %s\n", written.c_str());
}

// The held-out check: the even and the odd views calibrated apart and compared.
CrossValidation heldOutCheck(const PipelineConfig &cfg, const std::vector<View> &views, LensKind kind)
{
	std::vector<ViewObservation> obs;
	for (const View &v : views)
		obs.push_back(v.observation());
	const cv::Size size = views.empty() ? cv::Size() : views.front().imageSize;
	CalibratorOptions o = cfg.calibrator;
	o.lens = kind; // the model the result has (model: auto chose it)
	return crossValidate(Calibrator(o), cfg.pattern, size, obs);
}

// The verdict printed is that of the calibration printed: the pipeline's
// final solve (calibrateNow's, over every kept view) publishes its assessment
// before the wait returns; one of another solve (not expected) is made again.
// `done` is that assessment's, not whether an earlier solve was done.
void assessFinal(const PipelineConfig &cfg, const Calibration &calib, const std::vector<View> &views,
		 CameraStatus *status)
{
	const bool same = status->assessment && status->calibration && status->calibration->rms == calib.rms &&
			  status->calibration->viewNames == calib.viewNames;
	if (!same) {
		StopOptions stop = cfg.stop;
		stop.guidanceDuplicatePx = cfg.gate.quality.duplicatePx;
		status->assessment = assessCalibration(cfg.pattern, calib, views, stop);
	}
	status->done = status->assessment->done;
}

} // namespace

int runOnce(OnceRequest request)
{
	// Logs go to stderr (stdout carries the result); a one-shot run reports
	// warnings (skipped files, ...) unless CALIBD_LOG_LEVEL asks for more.
	const char *level = getenv("CALIBD_LOG_LEVEL");
	setupLogging(level ? level : "warn");

	request.pipeline.oneShot = true;
	request.pipeline.stateDir.clear();
	request.pipeline.saveWhenDone = false;

	std::string error;
	if (!request.pipeline.calibrator.isValid(&error) || !request.pipeline.detector.isValid(&error) ||
	    !request.pipeline.gate.isValid(&error)) {
		fprintf(stderr, "calibd: %s\n", error.c_str());
		return kExitUsage;
	}

	Pipeline pipeline(request.pipeline, nullptr);
	ProgressLine progress(pipeline, stderr, isatty(STDERR_FILENO) == 1);
	if (pipeline.start(true, &error) < 0) {
		progress.stop();
		fprintf(stderr, "calibd: %s\n", error.c_str());
		return kExitUsage;
	}
	pipeline.waitFinished();
	if (request.check) {
		progress.stop();
		const std::vector<View> views = pipeline.views();
		pipeline.shutdown();
		return reportCheck(request, views);
	}

	CalibrationError calErr;
	// The result is always a solve from the closed form over every kept view.
	auto calib = pipeline.calibrateNow(true, &calErr);
	progress.stop();
	CameraStatus status = pipeline.status();
	const std::vector<View> views = pipeline.views();
	pipeline.shutdown();

	if (!calib) {
		fprintf(stderr, "calibd: calibration impossible (%s): %s\n", calibrationErrorCodeName(calErr.code),
			calErr.message.c_str());
		return kExitCalibration;
	}
	assessFinal(request.pipeline, *calib, views, &status);
	if (!calib->summary.usable) {
		fprintf(stderr, "calibd: calibration impossible: the solve is not usable (%s); nothing written\n",
			calib->summary.termination.c_str());
		for (const std::string &w : status.assessment->warnings)
			fprintf(stderr, "calibd: %s\n", w.c_str());
		return kExitCalibration;
	}

	std::string written;
	if (!request.pipeline.outputPath.empty()) {
		if (pipeline.save("", &written, &error) < 0) {
			fprintf(stderr, "calibd: cannot write the result: %s\n", error.c_str());
			return kExitFailure;
		}
	}

	if (request.json) {
		const CrossValidation heldOut = heldOutCheck(request.pipeline, views, calib->model.kind);
		const nlohmann::json out = protocol::toJson(protocol::OnceResult{ &*calib, &status, &heldOut, written });
		printf("%s\n", out.dump(2).c_str());
	} else {
		printHuman(*calib, status, written);
	}
	return kExitOk;
}

} // namespace calibd
