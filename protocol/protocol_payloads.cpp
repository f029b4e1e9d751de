#include "protocol_payloads.h"

#include <algorithm>
#include <cmath>
#include <variant>

#include <opencv2/calib3d.hpp>

#include "protocol.h"

namespace calibd::protocol {

using nlohmann::json;

namespace {

// JSON has no NaN/Inf: a non-finite figure is null.
json number(double v)
{
	return std::isfinite(v) ? json(v) : json(nullptr);
}

json point(const cv::Point2d &p)
{
	return json::array({ number(p.x), number(p.y) });
}

// The uncertainty grid as rows of numbers (px, to 0.1 mpx); null when the grid's
// size does not match its values.
json gridValues(const ProjectionUncertainty &u)
{
	if (u.gridCols <= 0 || u.gridRows <= 0 || u.grid.size() != size_t(u.gridCols) * size_t(u.gridRows))
		return nullptr;
	json rows = json::array();
	for (int r = 0; r < u.gridRows; ++r) {
		json row = json::array();
		for (int c = 0; c < u.gridCols; ++c)
			row.push_back(number(std::round(u.grid[size_t(r) * u.gridCols + c] * 1e4) / 1e4));
		rows.push_back(std::move(row));
	}
	return rows;
}

json tiltRangeJson(const Coverage &coverage)
{
	Tilt lo, hi;
	if (!coverage.tiltRange(&lo, &hi))
		return nullptr;
	return { { "about_x", { number(lo.aboutX), number(hi.aboutX) } },
		 { "about_y", { number(lo.aboutY), number(hi.aboutY) } } };
}

// The standard deviation of each of the model's parameters, by name (fx fy cx
// cy skew and the lens kind's coefficients).
json stddevJson(const Calibration &calib)
{
	json j = json::object();
	const std::vector<std::string> names = calib.model.parameterNames();
	for (size_t i = 0; i < names.size(); ++i)
		j[names[i]] = number(calib.stddev[i]);
	return j;
}

// model: auto's choice: the rule, the candidates tried, their held-out RMS,
// and why (or why no rule chose: ran false, rule null).
json modelSelectionJson(const ModelSelection &s)
{
	json candidates = json::array();
	for (const ModelCandidate &c : s.candidates) {
		json e = { { "model", lensKindName(c.kind) }, { "parameters", c.parameters }, { "ok", c.ok } };
		e["held_out_rms"] = c.ok ? number(c.heldOutRms) : json(nullptr);
		e["views"] = c.views; // fewer than the selection's: a score carried over
		if (!c.error.empty())
			e["error"] = c.error;
		candidates.push_back(std::move(e));
	}
	return { { "ran", s.ran },
		 { "rule", s.rule.empty() ? json(nullptr) : json(s.rule) },
		 { "chosen", lensKindName(s.chosen) },
		 { "reason", s.reason },
		 { "views", s.views },
		 { "candidates", std::move(candidates) } };
}

json solverJson(const SolverSummary &sum)
{
	return { { "iterations", sum.iterations },
		 { "termination", sum.termination },
		 { "converged", sum.converged },
		 { "usable", sum.usable },
		 { "warm_start", sum.warmStarted },
		 { "time_ms", number(sum.timeMs) },
		 { "initial_cost", number(sum.initialCost) },
		 { "final_cost", number(sum.finalCost) } };
}

// This view's index in `calib`'s used views, when the calibration used it.
std::optional<size_t> viewIndex(const Calibration &calib, const std::string &frameName)
{
	for (size_t i = 0; i < calib.viewNames.size(); ++i)
		if (calib.viewNames[i] == frameName)
			return i;
	return std::nullopt;
}

// rms and corners_dropped of a view `calib` used; dropped: true for one it dropped whole.
void addViewFit(const Calibration &calib, const std::string &frameName, json *j)
{
	if (const auto i = viewIndex(calib, frameName)) {
		if (*i < calib.perViewRms.size())
			(*j)["rms"] = number(calib.perViewRms[*i]);
		(*j)["corners_dropped"] = *i < calib.perViewDroppedCorners.size() ? calib.perViewDroppedCorners[*i].size() : 0;
		return;
	}
	const auto &dropped = calib.droppedViews;
	if (std::find(dropped.begin(), dropped.end(), frameName) != dropped.end())
		(*j)["dropped"] = true;
}

} // namespace

json toJson(const Calibration &calib)
{
	const CameraModel &m = calib.model;
	const auto &p = m.params;
	json j;
	j["camera_matrix"] = json::array({ json::array({ p[CameraModel::Fx], p[CameraModel::Skew], p[CameraModel::Cx] }),
					   json::array({ 0.0, p[CameraModel::Fy], p[CameraModel::Cy] }),
					   json::array({ 0.0, 0.0, 1.0 }) });
	j["model"] = lensKindName(m.kind);
	j["distortion_model"] = rosDistortionModel(m.kind);
	j["distortion"] = m.distortion();
	const std::vector<std::string> names = m.parameterNames();
	j["distortion_names"] = std::vector<std::string>(names.begin() + CameraModel::kDistortion, names.end());
	if (calib.modelSelection.ran || !calib.modelSelection.reason.empty())
		j["model_selection"] = modelSelectionJson(calib.modelSelection);
	j["rms"] = number(calib.rms);
	j["image_width"] = m.imageSize.width;
	j["image_height"] = m.imageSize.height;
	j["stddev"] = stddevJson(calib);
	json perView = json::array();
	for (size_t i = 0; i < calib.perViewRms.size(); ++i)
		perView.push_back({ { "view", i < calib.viewNames.size() ? calib.viewNames[i] : "" },
				    { "rms", number(calib.perViewRms[i]) } });
	j["per_view_rms"] = std::move(perView);
	j["views"] = calib.viewNames;
	j["corners_used"] = calib.cornersUsed;
	j["outliers_dropped"] = calib.outliersDropped;
	j["outlier_threshold_px"] = number(calib.outlierThresholdPx);
	j["dropped_views"] = calib.droppedViews;
	j["unposed_views"] = calib.unposedViews;
	j["pattern"] = calib.pattern.toString();
	j["solver"] = solverJson(calib.summary);
	return j;
}

json toJson(const ProjectionUncertainty &u)
{
	json j;
	j["valid"] = u.valid;
	if (!u.valid)
		return j;
	j["worst_px"] = number(u.worstPx);
	j["mean_px"] = number(u.meanPx);
	j["worst_at"] = point(u.worstAt);
	j["distance_m"] = number(u.distance);
	j["grid"] = { u.gridCols, u.gridRows };
	j["rotation_aligned"] = u.rotationAligned;
	if (const json values = gridValues(u); !values.is_null())
		j["values"] = values;
	return j;
}

json toJson(const Coverage &coverage)
{
	const CoverageOptions &o = coverage.options();
	const auto p = coverage.progress();
	json j;
	j["views"] = coverage.views();
	j["grid"] = { { "cols", o.gridCols }, { "rows", o.gridRows }, { "counts", coverage.cells() } };
	j["occupied"] = coverage.occupiedCells();
	j["corners_covered"] = coverage.imageCornersCovered();
	j["missing_corners"] = coverage.missingImageCorners();
	j["progress"] = { { "x", number(p[0]) }, { "y", number(p[1]) }, { "size", number(p[2]) }, { "skew", number(p[3]) } };
	j["tilt_deg"] = tiltRangeJson(coverage);
	return j;
}

json toJson(const Guidance &g)
{
	if (!g.valid)
		return nullptr;
	json j = { { "region", g.region },
		   { "target_px", point(g.target) },
		   { "tilt_deg", { { "about_x", number(g.tiltAboutXDeg) }, { "about_y", number(g.tiltAboutYDeg) } } },
		   { "distance_m", number(g.distance) },
		   { "predicted_worst_px", number(g.predictedWorstPx) },
		   { "gain", number(g.gain) },
		   { "text", g.text } };
	if (g.outline.size() == 4) {
		json outline = json::array();
		for (const cv::Point2d &p : g.outline)
			outline.push_back(point(p));
		j["outline_px"] = std::move(outline);
	}
	return j;
}

json toJson(const Assessment &a)
{
	json j;
	j["done"] = a.done;
	j["stop_reason"] = a.stopReason.empty() ? json(nullptr) : json(a.stopReason);
	j["missing"] = a.missing;
	j["warnings"] = a.warnings;
	j["views"] = a.views;
	j["focal_rel_sigma"] = number(a.maxRelativeFocalSigma);
	j["uncertainty"] = toJson(a.uncertainty);
	j["coverage"] = toJson(a.coverage);
	j["guidance"] = toJson(a.guidance);
	return j;
}

json toJson(const CrossValidation &cv)
{
	json j;
	j["valid"] = cv.valid;
	if (!cv.valid) {
		j["error"] = cv.error;
		return j;
	}
	j["views"] = { { "even", cv.evenViews }, { "odd", cv.oddViews } };
	j["model_diff_px"] = { { "mean", number(cv.meanDiffPx) },
			       { "worst", number(cv.worstDiffPx) },
			       { "worst_at", point(cv.worstAt) } };
	j["predicted_diff_px"] = cv.predicted ? json{ { "mean", number(cv.predictedMeanDiffPx) },
						      { "worst", number(cv.predictedWorstDiffPx) } }
					      : json(nullptr);
	j["held_out_rms_px"] = { { "even_under_odd", number(cv.rmsEvenUnderOdd) },
				 { "odd_under_even", number(cv.rmsOddUnderEven) } };
	j["fit_rms_px"] = { { "even", number(cv.rmsEven) }, { "odd", number(cv.rmsOdd) } };
	return j;
}

json toJson(const View &v, const Calibration *calib, bool withCorners)
{
	json j = { { "id", v.id },
		   { "frame", v.frameName },
		   { "sequence", v.sequence },
		   { "reason", v.reason },
		   { "gain", number(v.gain) },
		   { "held_out", v.heldOut },
		   { "frames", v.frames },
		   { "accepted_unix_ms", v.acceptedUnixMs },
		   { "image_size", { v.imageSize.width, v.imageSize.height } },
		   { "corners", v.corners.size() },
		   { "partial", !v.ids.empty() } };
	if (calib)
		addViewFit(*calib, v.frameName, &j);
	if (withCorners) {
		json pts = json::array();
		for (const auto &p : v.corners)
			pts.push_back({ p.x, p.y });
		j["points"] = std::move(pts);
		if (!v.ids.empty())
			j["corner_ids"] = v.ids;
	}
	return j;
}

json viewList(const std::vector<View> &views, const Calibration *calib, bool withCorners)
{
	json list = json::array();
	for (const View &v : views)
		list.push_back(toJson(v, calib, withCorners));
	return list;
}

json toJson(const FrameCounts &f)
{
	return { { "delivered", f.delivered },
		 { "skipped", f.skipped },
		 { "processed", f.processed },
		 { "detected", f.detected },
		 { "kept", f.kept } };
}

void addOperatorView(const Assessment &a, json *j)
{
	const Coverage &cov = a.coverage;
	const auto p = cov.progress();
	json c = { { "x", number(p[0]) }, { "y", number(p[1]) }, { "size", number(p[2]) }, { "skew", number(p[3]) } };
	const int cols = cov.options().gridCols, rows = cov.options().gridRows;
	const auto &cells = cov.cells();
	json regions = json::array();
	for (int r = 0; r < rows; ++r) {
		json row = json::array();
		for (int col = 0; col < cols; ++col) {
			const size_t i = static_cast<size_t>(r * cols + col);
			// A cell counts as full from 3 views' worth of corners on.
			row.push_back(i < cells.size() ? std::min(1.0, cells[i] / 3.0) : 0.0);
		}
		regions.push_back(std::move(row));
	}
	c["regions"] = std::move(regions);
	if (json tilt = tiltRangeJson(cov); !tilt.is_null())
		c["tilt_deg"] = std::move(tilt);
	(*j)["coverage"] = std::move(c);
	(*j)["uncertainty"] = toJson(a.uncertainty);
	(*j)["missing"] = a.missing;
	if (!a.done && a.guidance.valid)
		(*j)["guidance"] = a.guidance.text;
}

json toJson(const CameraStatus &s)
{
	json j;
	j["name"] = s.name;
	j["source"] = s.source;
	j["pattern"] = s.pattern;
	j["output"] = s.output;
	j["frames"] = toJson(s.frames);
	j["source_counters"] = s.sourceCounters ? json(*s.sourceCounters) : json(nullptr);
	j["state"] = pipelineStateName(s.state);
	j["state_message"] = s.stateMessage;
	j["views"] = s.views;
	j["from_disk"] = s.fromDisk;
	j["identity"] = s.identity ? json(*s.identity) : json(nullptr);
	j["decisions"] = s.decisions;
	j["timing_ms"] = { { "detect_median", number(s.detectMedianMs) },
			   { "solve_median", number(s.solveMedianMs) },
			   { "solve_last", number(s.solveLastMs) } };
	j["calibration"] = s.calibration ? toJson(*s.calibration) : json(nullptr);
	j["done"] = s.done;
	j["assessment"] = s.assessment ? toJson(*s.assessment) : json(nullptr);
	if (s.assessment)
		addOperatorView(*s.assessment, &j);
	if (s.calibrationError)
		j["calibration_error"] = { { "code", calibrationErrorCodeName(s.calibrationError->code) },
					   { "message", s.calibrationError->message } };
	if (!s.persistError.empty())
		j["persist_error"] = s.persistError;
	j["last_frame"] = s.lastFrame ? json{ { "sequence", s.lastFrame->sequence },
					      { "found", s.lastFrame->found },
					      { "decision", s.lastFrame->decision } }
				      : json(nullptr);
	return j;
}

json toJson(const DaemonStatus &d)
{
	return { { "version", d.version },   { "pid", d.pid },		 { "uptime_s", d.uptimeSec },
		 { "config", d.configPath }, { "clients", d.clients },	 { "watchers", d.watchers },
		 { "control", d.control }, { "detection", toJson(d.detection) } };
}

json toJson(const DetectionPoolStats &p)
{
	return { { "threads", p.threads }, { "cameras", p.cameras }, { "dedicated", p.dedicated },
		 { "busy", p.busy },	   { "steps", p.steps },     { "wait_ms_total", number(p.waitTotalMs) } };
}

json calibrateReply(const std::optional<Calibration> &calib, const CalibrationError &error, const json &id)
{
	if (calib) {
		json r = okReply(id);
		r["calibration"] = toJson(*calib);
		return r;
	}
	json r = errorReply(code::kNotReady, error.message.empty() ? "no calibration could be made" : error.message, id);
	r["error"]["reason"] = calibrationErrorCodeName(error.code);
	return r;
}

namespace {

json eventWith(const char *name, const std::string &camera, const json &fields)
{
	json e = makeEvent(name);
	e["camera"] = camera;
	e.update(fields);
	return e;
}

// One builder per event, picked by its type.
struct EventJson {
	const std::string &camera;

	json operator()(const events::StateChanged &e) const
	{
		return eventWith(event::kState, camera,
				 { { "state", pipelineStateName(e.state) }, { "message", e.message } });
	}
	json operator()(const events::SourceTrouble &e) const
	{
		return eventWith(event::kSource, camera,
				 { { "kind", sourceTroubleKindName(e.kind) }, { "message", e.message } });
	}
	json operator()(const events::ViewAccepted &e) const
	{
		return eventWith(event::kViewAccepted, camera,
				 { { "id", e.id },
				   { "frame", e.frame },
				   { "reason", e.reason },
				   { "gain", number(e.gain) },
				   { "views", e.viewsKept } });
	}
	json operator()(const events::ViewAveraged &e) const
	{
		return eventWith(event::kViewAveraged, camera, { { "id", e.id }, { "frames", e.frames } });
	}
	json operator()(const events::FramesCounted &e) const
	{
		return eventWith(event::kFrames, camera, { { "frames", toJson(e.frames) } });
	}
	json operator()(const events::Calibrated &e) const
	{
		const Calibration &c = *e.calibration;
		return eventWith(event::kCalibration, camera,
				 { { "views", c.viewNames.size() },
				   { "rms", number(c.rms) },
				   { "fx", number(c.model.fx()) },
				   { "fy", number(c.model.fy()) },
				   { "cx", number(c.model.cx()) },
				   { "cy", number(c.model.cy()) },
				   { "usable", c.summary.usable },
				   { "solve_ms", number(c.summary.timeMs) } });
	}
	json operator()(const events::Assessed &e) const
	{
		return eventWith(event::kAssessment, camera, { { "assessment", toJson(*e.assessment) } });
	}
	json operator()(const events::GuidanceChanged &e) const
	{
		return eventWith(event::kGuidance, camera, { { "guidance", toJson(e.guidance) } });
	}
	json operator()(const events::Saved &e) const
	{
		return eventWith(event::kSaved, camera, { { "path", e.path } });
	}
	json operator()(const events::Warning &e) const
	{
		return eventWith(event::kWarning, camera, { { "message", e.message } });
	}
};

} // namespace

json toJson(const PipelineEvent &e, const std::string &camera)
{
	return std::visit(EventJson{ camera }, e);
}

json toJson(const HttpCounters &h)
{
	return { { "listen", h.listen }, { "requests", h.requests },   { "refused", h.refused },
		 { "bad", h.bad },	 { "streams", h.streams }, { "streams_ended", h.streamsEnded } };
}

json webReply(const std::string &url, const std::string &listen)
{
	json r = okReply();
	r["url"] = url;
	r["listen"] = listen;
	return r;
}

json toJson(const RigResult &r)
{
	const RigCalibration &rig = *r.rig;
	json cams = json::array(), unpaired = json::object();
	for (size_t c = 0; c < rig.cameras.size(); ++c) {
		const CameraModel &m = rig.cameras[c];
		const std::string name = c < r.names.size() ? r.names[c] : "cam" + std::to_string(c);
		cv::Matx33d R;
		cv::Rodrigues(rig.rtCamRef[c].rvec, R);
		json rows = json::array();
		for (int i = 0; i < 3; ++i)
			rows.push_back({ number(R(i, 0)), number(R(i, 1)), number(R(i, 2)) });
		const auto &t = rig.rtCamRef[c].tvec;
		const PoseSigma sigma = poseSigmaOf(rig, c);
		cams.push_back({ { "name", name },
				 { "model", lensKindName(m.kind) },
				 { "fx", number(m.fx()) },
				 { "fy", number(m.fy()) },
				 { "cx", number(m.cx()) },
				 { "cy", number(m.cy()) },
				 { "distortion", m.distortion() },
				 { "rms", number(c < rig.cameraRms.size() ? rig.cameraRms[c] : NAN) },
				 { "rt_cam_ref", { { "R", rows }, { "t", { number(t[0]), number(t[1]), number(t[2]) } } } },
				 { "baseline_m", number(cv::norm(t)) },
				 { "sigma_rotation_deg", number(sigma.rotationDeg) },
				 { "sigma_translation_mm", number(sigma.translationMm) } });
		unpaired[name] = c < r.unpaired.size() ? r.unpaired[c] : 0;
	}
	json unposed = json::array();
	for (const auto &[camera, view] : rig.unposedViews)
		unposed.push_back({ { "camera", camera < static_cast<int>(r.names.size()) ? r.names[camera]
										       : "cam" + std::to_string(camera) },
				    { "view", view } });
	return { { "reference", r.names.empty() ? json(nullptr) : json(r.names[0]) },
		 { "rms", number(rig.rms) },
		 { "corners_used", rig.cornersUsed },
		 { "outliers_dropped", rig.outliersDropped },
		 { "outlier_threshold_px", number(rig.outlierThresholdPx) },
		 { "unposed_views", unposed },
		 { "instants", { { "count", r.instants }, { "seen_by_all", r.instantsSeenByAll }, { "unpaired", unpaired } } },
		 { "cameras", cams },
		 { "solver", { { "termination", rig.summary.termination }, { "iterations", rig.summary.iterations },
			       { "time_ms", number(rig.summary.timeMs) } } },
		 { "output", r.written.empty() ? json(nullptr) : json(r.written) } };
}

namespace {

json rotationRows(const cv::Vec3d &rvec)
{
	cv::Matx33d R;
	cv::Rodrigues(rvec, R);
	json rows = json::array();
	for (int i = 0; i < 3; ++i)
		rows.push_back({ number(R(i, 0)), number(R(i, 1)), number(R(i, 2)) });
	return rows;
}

json polygon(const std::vector<cv::Point2d> &px)
{
	json out = json::array();
	for (const cv::Point2d &p : px)
		out.push_back(point(p));
	return out;
}

json toJson(const RtCamBoard &rt)
{
	const auto &t = rt.tvec;
	return { { "R", rotationRows(rt.rvec) }, { "t", { number(t[0]), number(t[1]), number(t[2]) } } };
}

json toJson(const RigCameraStatus &c)
{
	const auto &t = c.rtCamRef.tvec;
	json j = { { "name", c.name }, { "offered", c.offered }, { "unpaired", c.unpaired }, { "posed", c.posed } };
	json kept = json::array();
	for (const auto &o : c.keptOutlines)
		kept.push_back(polygon(o));
	j["kept_outlines_px"] = std::move(kept);
	if (c.targetOutline.size() == 4)
		j["target_outline_px"] = polygon(c.targetOutline);
	if (c.imageSize.width > 0)
		j["image_size"] = { c.imageSize.width, c.imageSize.height };
	if (c.pipelineState) {
		j["camera_state"] = pipelineStateName(*c.pipelineState);
		j["camera_message"] = c.pipelineMessage;
	}
	if (!c.posed)
		return j;
	j["rt_cam_ref"] = { { "R", rotationRows(c.rtCamRef.rvec) },
			    { "t", { number(t[0]), number(t[1]), number(t[2]) } } };
	j["baseline_m"] = number(c.baselineM);
	j["sigma_rotation_deg"] = number(c.sigma.rotationDeg);
	j["sigma_translation_mm"] = number(c.sigma.translationMm);
	j["projection_sigma_px"] = number(c.projectionSigmaPx);
	j["rms"] = number(c.rms);
	return j;
}

json toJson(const RigTarget &t, const std::vector<RigCameraStatus> &cameras)
{
	if (!t.valid || t.camera >= cameras.size())
		return nullptr;
	return { { "camera", cameras[t.camera].name },
		 { "region", t.region },
		 { "tilt_deg", { { "about_x", number(t.tiltAboutXDeg) }, { "about_y", number(t.tiltAboutYDeg) } } },
		 { "distance_m", number(t.distanceM) },
		 { "rt_ref_board", toJson(t.rtRefBoard) },
		 { "sigma_px", number(t.sigmaPx) },
		 { "predicted_sigma_px", t.predictedSigmaPx > 0.0 ? number(t.predictedSigmaPx) : json(nullptr) } };
}

} // namespace

json toJson(const RigStatus &s)
{
	json cams = json::array();
	for (const RigCameraStatus &c : s.cameras)
		cams.push_back(toJson(c));
	return { { "name", s.name },
		 { "state", rigStateName(s.state) },
		 { "message", s.message },
		 { "instants", s.instants },
		 { "duplicates", s.duplicates },
		 { "rms", s.rms ? number(*s.rms) : json(nullptr) },
		 { "distance_m", number(s.distanceM) },
		 { "worst_sigma_px", s.rms ? number(s.worstSigmaPx) : json(nullptr) },
		 { "target_px", number(s.targetPx) },
		 { "guidance", s.guidance },
		 { "saved", s.saved.empty() ? json(nullptr) : json(s.saved) },
		 { "persist_error", s.persistError.empty() ? json(nullptr) : json(s.persistError) },
		 { "attention", s.attention.empty() ? json(nullptr) : json(s.attention) },
		 { "cameras", cams },
		 { "target", toJson(s.target, s.cameras) } };
}

json toJson(const std::vector<RigInstant> &instants, const std::vector<std::string> &names, bool corners)
{
	json out = json::array();
	for (const RigInstant &in : instants) {
		json views = json::array();
		for (size_t c = 0; c < in.views.size() && c < names.size(); ++c) {
			if (!in.views[c])
				continue;
			json v = { { "camera", names[c] }, { "frame", in.views[c]->frameName },
				   { "corners", in.views[c]->corners.size() } };
			if (corners) {
				json pts = json::array();
				for (const cv::Point2f &p : in.views[c]->corners)
					pts.push_back({ number(p.x), number(p.y) });
				v["points"] = pts;
			}
			views.push_back(std::move(v));
		}
		out.push_back({ { "id", in.id }, { "t_ns", in.timestampNs }, { "views", views } });
	}
	return out;
}

json rigEvent(const RigStatus &status, const std::string &referenceCamera)
{
	return eventWith(event::kRig, referenceCamera, { { "rig", toJson(status) } });
}

json toJson(const OnceResult &r)
{
	const Calibration &c = *r.calibration;
	const CameraStatus &s = *r.status;
	json out = toJson(c);
	out["frames"] = toJson(s.frames);
	out["accepted_views"] = c.viewNames;
	out["decisions"] = s.decisions;
	out["timing_ms"] = { { "detect_median", number(s.detectMedianMs) }, { "solve", number(c.summary.timeMs) } };
	out["output"] = r.written.empty() ? json(nullptr) : json(r.written);
	out["done"] = s.done;
	out["assessment"] = s.assessment ? toJson(*s.assessment) : json(nullptr);
	out["uncertainty"] = s.assessment ? toJson(s.assessment->uncertainty) : json(nullptr);
	out["guidance"] = s.assessment ? toJson(s.assessment->guidance) : json(nullptr);
	out["held_out"] = r.heldOut ? toJson(*r.heldOut) : json(nullptr);
	out["provenance"] = c.provenance;
	return out;
}

} // namespace calibd::protocol
