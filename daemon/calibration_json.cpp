#include "calibration_json.h"

#include <cmath>

namespace calibd {

namespace {

// JSON has no NaN/Inf: report a non-finite figure as null.
nlohmann::json number(double v)
{
	return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr);
}

} // namespace

nlohmann::json calibrationToJson(const Calibration &calib)
{
	using nlohmann::json;
	const CameraModel &m = calib.model;
	const auto &p = m.params;
	const auto &sd = calib.stddev;

	json j;
	j["camera_matrix"] = json::array({ json::array({ p[CameraModel::Fx], p[CameraModel::Skew], p[CameraModel::Cx] }),
					   json::array({ 0.0, p[CameraModel::Fy], p[CameraModel::Cy] }),
					   json::array({ 0.0, 0.0, 1.0 }) });
	j["distortion"] = json::array({ p[CameraModel::K1], p[CameraModel::K2], p[CameraModel::P1],
					p[CameraModel::P2], p[CameraModel::K3] });
	j["rms"] = number(calib.rms);
	j["image_width"] = m.imageSize.width;
	j["image_height"] = m.imageSize.height;

	json s;
	s["fx"] = number(sd[CameraModel::Fx]);
	s["fy"] = number(sd[CameraModel::Fy]);
	s["cx"] = number(sd[CameraModel::Cx]);
	s["cy"] = number(sd[CameraModel::Cy]);
	s["skew"] = number(sd[CameraModel::Skew]);
	s["k1"] = number(sd[CameraModel::K1]);
	s["k2"] = number(sd[CameraModel::K2]);
	s["p1"] = number(sd[CameraModel::P1]);
	s["p2"] = number(sd[CameraModel::P2]);
	s["k3"] = number(sd[CameraModel::K3]);
	j["stddev"] = s;

	json perView = json::array();
	for (size_t i = 0; i < calib.perViewRms.size(); ++i)
		perView.push_back({ { "view", i < calib.viewNames.size() ? calib.viewNames[i] : "" },
				    { "rms", number(calib.perViewRms[i]) } });
	j["per_view_rms"] = perView;
	j["views"] = calib.viewNames;
	j["corners_used"] = calib.cornersUsed;
	j["outliers_dropped"] = calib.outliersDropped;
	j["pattern"] = calib.pattern.toString();

	const SolverSummary &sum = calib.summary;
	j["solver"] = { { "iterations", sum.iterations },
			{ "termination", sum.termination },
			{ "converged", sum.converged },
			{ "usable", sum.usable },
			{ "warm_start", sum.warmStarted },
			{ "time_ms", number(sum.timeMs) },
			{ "initial_cost", number(sum.initialCost) },
			{ "final_cost", number(sum.finalCost) } };
	return j;
}

} // namespace calibd
