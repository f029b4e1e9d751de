#include "once.h"

#include <cstdio>
#include <cstdlib>

#include <nlohmann/json.hpp>
#include <spdlog/spdlog.h>

#include "cross_validation.h"
#include "logging.h"
#include "protocol_payloads.h"

namespace calibd {

namespace {

void printHuman(const Calibration &c, const nlohmann::json &frames, const nlohmann::json &assessment,
		const std::string &written)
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
	printf("  frames: %s total, %s detected, %s accepted\n", frames.value("total", nlohmann::json(0)).dump().c_str(),
	       frames.value("detected", nlohmann::json(0)).dump().c_str(),
	       frames.value("accepted", nlohmann::json(0)).dump().c_str());
	printf("  solver: %s\n", c.summary.brief().c_str());
	if (assessment.is_object()) {
		const nlohmann::json u = assessment.value("uncertainty", nlohmann::json());
		if (u.is_object() && u.value("valid", false))
			printf("  projection uncertainty (1 sigma): worst %.3f px, mean %.3f px\n", u.value("worst_px", 0.0),
			       u.value("mean_px", 0.0));
		printf("  %s\n", assessment.value("done", false) ? "done: the stop rule is met" : "not done");
		for (const auto &w : assessment.value("warnings", std::vector<std::string>{}))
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
	if (pipeline.start(true, &error) < 0) {
		fprintf(stderr, "calibd: %s\n", error.c_str());
		return kExitUsage;
	}
	pipeline.waitFinished();

	CalibrationError calErr;
	// The result is always a solve from the closed form over every kept view.
	auto calib = pipeline.calibrateNow(true, &calErr);
	const nlohmann::json status = pipeline.status();
	const std::vector<View> views = pipeline.views();
	pipeline.shutdown();

	if (!calib) {
		fprintf(stderr, "calibd: calibration impossible (%s): %s\n", calibrationErrorCodeName(calErr.code),
			calErr.message.c_str());
		return kExitCalibration;
	}
	if (!calib->summary.usable) {
		fprintf(stderr, "calibd: calibration impossible: the solve is not usable (%s); nothing written\n",
			calib->summary.termination.c_str());
		return kExitCalibration;
	}

	std::string written;
	if (!request.pipeline.outputPath.empty()) {
		if (pipeline.save("", &written, &error) < 0) {
			fprintf(stderr, "calibd: cannot write the result: %s\n", error.c_str());
			return kExitFailure;
		}
	}

	const nlohmann::json frames = status.value("frames", nlohmann::json::object());
	if (request.json) {
		nlohmann::json out = protocol::toJson(*calib);
		out["frames"] = { { "total", frames.value("total", 0) },
				  { "detected", frames.value("detected", 0) },
				  { "accepted", calib->viewNames.size() },
				  { "skipped", frames.value("skipped", 0) } };
		out["accepted_views"] = calib->viewNames;
		out["decisions"] = status.value("decisions", nlohmann::json::object());
		out["timing_ms"] = { { "detect_median", pipeline.detectMedianMs() }, { "solve", calib->summary.timeMs } };
		out["output"] = written.empty() ? nlohmann::json(nullptr) : nlohmann::json(written);
		const nlohmann::json assessment = status.value("assessment", nlohmann::json());
		out["done"] = status.value("done", false);
		out["assessment"] = assessment;
		out["uncertainty"] = assessment.is_object() ? assessment.value("uncertainty", nlohmann::json()) : nullptr;
		out["guidance"] = assessment.is_object() ? assessment.value("guidance", nlohmann::json()) : nullptr;
		out["held_out"] = protocol::toJson(heldOutCheck(request.pipeline, views, calib->model.kind));
		out["provenance"] = calib->provenance;
		printf("%s\n", out.dump(2).c_str());
	} else {
		printHuman(*calib, frames, status.value("assessment", nlohmann::json()), written);
	}
	return kExitOk;
}

} // namespace calibd
