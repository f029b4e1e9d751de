// The check of a saved calibration as JSON: `calibd --once --check --json`
// prints it, the daemon's `check` replies with it.
#include "protocol_payloads.h"

#include "calibration_check.h"
#include "rig_check.h"

namespace calibd::protocol {

nlohmann::json toJson(const CalibrationCheck &c, const CameraModel &saved, const std::string &path)
{
	const CameraModel &m = saved;
	nlohmann::json views = nlohmann::json::array();
	for (size_t i = 0; i < c.viewNames.size(); ++i)
		views.push_back({ { "name", c.viewNames[i] },
				  { "rms_px", c.perViewRms[i] >= 0.0 ? nlohmann::json(c.perViewRms[i]) : nullptr } });
	nlohmann::json j = {
		{ "check", path },
		{ "verdict", checkVerdictName(c.verdict) },
		{ "reason", c.reason },
		{ "model", lensKindName(m.kind) },
		{ "image_size", { m.imageSize.width, m.imageSize.height } },
		{ "saved_rms_px", c.savedRms },
		{ "views", views },
		{ "rms_under_saved_px", c.rmsUnderSaved },
	};
	if (c.freeFit)
		j["fresh"] = { { "rms_px", c.rmsFree },
			       { "fx", c.fresh.model.fx() },
			       { "fy", c.fresh.model.fy() },
			       { "cx", c.fresh.model.cx() },
			       { "cy", c.fresh.model.cy() },
			       { "distortion", c.fresh.model.distortion() },
			       { "difference_mean_px", c.meanDiffPx },
			       { "difference_worst_px", c.worstDiffPx },
			       { "difference_worst_at", { c.worstAt.x, c.worstAt.y } } };
	if (c.predicted)
		j["predicted_sigma"] = { { "mean_px", c.predictedMeanDiffPx },
					 { "worst_px", c.predictedWorstDiffPx },
					 { "saved_covariance", c.savedCovariance },
					 { "difference_sigmas", c.sigmas } };
	return j;
}

nlohmann::json toJson(const RigCheck &r, const std::vector<std::string> &names, const std::string &path)
{
	nlohmann::json cams = nlohmann::json::array();
	for (size_t c = 0; c < names.size(); ++c) {
		const CalibrationCheck &k = r.cameras[c];
		const RigPoseCheck &p = r.poses[c];
		cams.push_back({ { "name", names[c] },
				 { "verdict", checkVerdictName(k.verdict) },
				 { "reason", k.reason },
				 { "rms_under_saved_px", k.rmsUnderSaved },
				 { "rms_own_px", k.rmsFree },
				 { "difference_mean_px", k.meanDiffPx },
				 { "difference_sigmas", k.sigmas },
				 { "pose",
				   { { "verdict", checkVerdictName(p.verdict) },
				     { "reason", p.reason },
				     { "instants", p.instants },
				     { "rotation_deg", p.rotationDeg },
				     { "rotation_se_deg", p.rotationSeDeg },
				     { "translation_mm", p.translationMm },
				     { "translation_se_mm", p.translationSeMm } } } });
	}
	return { { "check", path }, { "verdict", checkVerdictName(r.verdict) }, { "cameras", cams } };
}

} // namespace calibd::protocol
