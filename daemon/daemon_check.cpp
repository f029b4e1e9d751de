// The daemon's checks of a saved calibration: `check` (one camera's kept
// views) and `rig NAME check` (a rig's kept instants), each on a worker so
// that reading the file and the solves keep the loop free.
#include <filesystem>

#include "calibration_check.h"
#include "control_replies.h"
#include "daemon.h"
#include "protocol_payloads.h"
#include "rig_check.h"

namespace calibd {

namespace {

namespace code = protocol::code;

nlohmann::json checkReply(const Pipeline &pipeline, const PipelineConfig &cfg, const std::string &path,
			  const nlohmann::json &id)
{
	std::string error;
	const std::optional<Calibration> saved = readCalibrationToCheck(path, 0, &error);
	if (!saved)
		return protocol::errorReply(code::kBadRequest, error, id);
	std::vector<ViewObservation> views;
	for (const View &v : pipeline.views()) {
		if (v.imageSize != saved->model.imageSize)
			return protocol::errorReply(code::kBadRequest,
					  path + " is a calibration of " + std::to_string(saved->model.imageSize.width) + "x" +
						  std::to_string(saved->model.imageSize.height) + " images; the camera's are " +
						  std::to_string(v.imageSize.width) + "x" + std::to_string(v.imageSize.height),
					  id);
		views.push_back(v.observation());
	}
	if (views.empty())
		return protocol::errorReply(code::kNotReady, "no view kept yet to check against", id);
	const CalibrationCheck c = checkCalibration(*saved, Calibrator(cfg.calibrator), cfg.pattern, views);
	nlohmann::json reply = protocol::okReply(id);
	reply.update(protocol::toJson(c, saved->model, path));
	return reply;
}

// The rig's kept instants checked against the saved rig at `path` (a camchain).
nlohmann::json rigCheckReply(const RigSession &session, const std::string &path, const nlohmann::json &id)
{
	const RigConfig &cfg = session.config();
	std::vector<Calibration> saved;
	std::vector<RtCamBoard> rtCamRef;
	std::string why;
	if (!readSavedRig(path, cfg.cameras.size(), &saved, &rtCamRef, &why))
		return protocol::errorReply(code::kBadRequest, why, id);
	std::vector<RigView> views;
	const std::vector<RigInstant> instants = session.instants();
	for (size_t i = 0; i < instants.size(); ++i)
		for (size_t c = 0; c < instants[i].views.size(); ++c)
			if (const std::optional<View> &v = instants[i].views[c])
				views.push_back({ static_cast<int>(c), static_cast<int>(i), v->observation() });
	if (instants.empty())
		return protocol::errorReply(code::kNotReady, "rig '" + cfg.name + "' has no instant kept yet to check against",
					    id);
	const RigCheck r = checkRig(saved, rtCamRef, Calibrator(CalibratorOptions{}), cfg.pattern, views);
	nlohmann::json reply = protocol::okReply(id);
	reply.update(protocol::toJson(r, cfg.cameras, path));
	return reply;
}

} // namespace

// The saved calibration (the "path" given, or the camera's output) checked
// against the kept views, on a worker: reading the file and the two solves
// keep the loop free. The reply is the check's JSON (protocol::toJson).
Daemon::Outcome Daemon::cmdCheck(const Call &call)
{
	Camera &cam = *call.camera;
	std::string path;
	Outcome bad;
	if (!pathArgument(call.req.body, &path, &bad))
		return bad;
	if (path.empty())
		path = cam.config.pipeline.outputPath;
	if (path.empty())
		return replyError(code::kBadRequest, "camera '" + cam.config.pipeline.name +
							     "' has no output configured; give the \"path\" of the calibration to check");
	workers_.push_back(std::async(std::launch::async, [this, client = call.client, id = call.req.id, path,
							   p = cam.pipeline, cfg = cam.config.pipeline] {
		post(Message{ client, checkReply(*p, cfg, path, id), nullptr });
	}));
	Outcome out;
	out.deferred = true;
	return out;
}

// `rig NAME check [PATH]`: on a worker, as the camera's check (the camchain
// read and the solves off the loop); PATH defaults to the camchain beside the
// rig's output.
Daemon::Outcome Daemon::rigCheck(const Call &call, Rig &rig)
{
	const protocol::Request &req = call.req;
	std::string path;
	Outcome bad;
	if (!pathArgument(req.body, &path, &bad))
		return bad;
	const std::string &output = rig.session->config().outputPath;
	if (path.empty() && output.empty())
		return replyError(code::kBadRequest, "rig '" + rig.config.rig.name +
							     "' has no output configured; give the \"path\" of its camchain");
	if (path.empty())
		path = std::filesystem::path(output).replace_extension().string() + ".camchain.yaml";
	workers_.push_back(std::async(std::launch::async, [this, client = call.client, id = req.id, path,
							   s = rig.session] { post(Message{ client, rigCheckReply(*s, path, id), nullptr }); }));
	Outcome out;
	out.deferred = true;
	return out;
}

} // namespace calibd
