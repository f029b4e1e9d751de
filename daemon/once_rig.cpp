#include "once_rig.h"

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <optional>
#include <set>

#include <nlohmann/json.hpp>

#include "atomic_file.h"
#include "config.h"
#include "instant_pairing.h"
#include "logging.h"
#include "once.h"
#include "protocol_payloads.h"
#include "rig_calibration.h"
#include "rig_check.h"
#include "rig_io.h"

namespace calibd {

namespace {

// One camera's run over its recording: its views and its own calibration.
struct CameraRun {
	std::string name;
	std::vector<View> views;
	Calibration calibration;
};

// Returns an ExitCode: a source that cannot be opened is a usage error.
int runCamera(PipelineConfig cfg, CameraRun *out, std::string *why)
{
	cfg.oneShot = true;
	cfg.stateDir.clear();
	cfg.saveWhenDone = false;
	cfg.outputPath.clear();
	// The rig wants every instant a board was seen in, not the views one camera's gate keeps.
	cfg.gate.mode = GateOptions::Mode::None;
	out->name = cfg.name;
	Pipeline pipeline(cfg, nullptr);
	if (pipeline.start(true, why) < 0) {
		*why = cfg.name + ": " + *why;
		return kExitUsage;
	}
	pipeline.waitFinished();
	CalibrationError err;
	const auto calib = pipeline.calibrateNow(true, &err);
	out->views = pipeline.views();
	pipeline.shutdown();
	if (!calib || !calib->summary.usable) {
		*why = cfg.name + ": its own calibration is impossible (" +
		       (calib ? calib->summary.termination : err.message) + ")";
		return kExitCalibration;
	}
	out->calibration = *calib;
	return kExitOk;
}

// The board's pose in the view named `name` as the camera's own calibration
// fitted it (the rig's start takes it instead of solving PnP again); none when
// the calibration did not use that view, or used two of that name.
std::optional<RtCamBoard> ownPose(const Calibration &calibration, const std::string &name)
{
	const auto &names = calibration.viewNames;
	const auto at = std::find(names.begin(), names.end(), name);
	if (at == names.end() || std::find(at + 1, names.end(), name) != names.end() ||
	    calibration.poses.size() != names.size())
		return std::nullopt;
	return calibration.poses[size_t(at - names.begin())];
}

// The rig's views, paired by frame name; counts what paired.
std::vector<RigView> pairViews(const std::vector<CameraRun> &runs, protocol::RigResult *result)
{
	std::vector<std::vector<std::string>> names(runs.size());
	for (size_t c = 0; c < runs.size(); ++c)
		for (const View &v : runs[c].views)
			names[c].push_back(v.frameName);
	// Every name any camera has is an instant; the reference's first, then the others'.
	std::vector<std::string> all;
	std::set<std::string> seen;
	for (const auto &list : names)
		for (const std::string &n : list)
			if (seen.insert(n).second)
				all.push_back(n);
	std::vector<std::vector<std::string>> lists = { all };
	lists.insert(lists.end(), names.begin(), names.end());
	const Pairing p = pairByName(lists);
	std::vector<RigView> views;
	result->unpaired.assign(runs.size(), 0);
	for (size_t i = 0; i < p.instants.size(); ++i) {
		size_t cams = 0;
		for (size_t c = 0; c < runs.size(); ++c)
			if (const auto k = p.instants[i].frames[c + 1]) {
				const View &v = runs[c].views[*k];
				views.push_back({ int(c), int(i), v.observation(), ownPose(runs[c].calibration, v.frameName) });
				cams++;
			}
		result->instants += cams > 0;
		result->instantsSeenByAll += cams == runs.size();
		if (cams == 1)
			for (size_t c = 0; c < runs.size(); ++c)
				result->unpaired[c] += p.instants[i].frames[c + 1].has_value();
	}
	return views;
}

void printRig(const nlohmann::json &r)
{
	printf("rig of %zu cameras from %d instants (%d seen by all), RMS %.4f px\n", r["cameras"].size(),
	       r["instants"]["count"].get<int>(), r["instants"]["seen_by_all"].get<int>(), r["rms"].get<double>());
	for (const auto &c : r["cameras"]) {
		const auto &t = c["rt_cam_ref"]["t"];
		printf("  %s (%s): RMS %.4f px, t [%.5f %.5f %.5f] m, baseline %.5f m, sigma %.4f deg / %.4f mm\n",
		       c["name"].get<std::string>().c_str(), c["model"].get<std::string>().c_str(),
		       c["rms"].get<double>(), t[0].get<double>(), t[1].get<double>(), t[2].get<double>(),
		       c["baseline_m"].get<double>(), c["sigma_rotation_deg"].get<double>(),
		       c["sigma_translation_mm"].get<double>());
	}
	if (r["outliers_dropped"].get<int>() > 0)
		printf("  outliers: %d corners dropped (over %.2f px)\n", r["outliers_dropped"].get<int>(),
		       r["outlier_threshold_px"].get<double>());
	for (const auto &u : r["unposed_views"])
		printf("  left out: %s of %s (no pose at that instant)\n", u["view"].get<std::string>().c_str(),
		       u["camera"].get<std::string>().c_str());
	if (!r["output"].is_null())
		printf("  written to %s\n", r["output"].get<std::string>().c_str());
}

void printRigCheck(const std::string &path, const std::vector<std::string> &names, const RigCheck &r)
{
	printf("check of the rig %s: %s\n", path.c_str(), checkVerdictName(r.verdict));
	for (size_t c = 0; c < names.size(); ++c) {
		printf("  %s: %s; %s\n", names[c].c_str(), checkVerdictName(r.cameras[c].verdict),
		       r.cameras[c].reason.c_str());
		if (c > 0)
			printf("  %s in the rig: %s; %s\n", names[c].c_str(), checkVerdictName(r.poses[c].verdict),
			       r.poses[c].reason.c_str());
	}
}

// --rig ... --check CAMCHAIN: an ExitCode (0 holds, 4 moved, 3 undecided).
int checkSavedRig(const OnceRigRequest &request, const std::vector<std::string> &names,
		  const std::vector<RigView> &views)
{
	std::vector<Calibration> saved;
	std::vector<RtCamBoard> rtCamRef;
	std::string why;
	if (!readSavedRig(request.checkPath, names.size(), &saved, &rtCamRef, &why)) {
		fprintf(stderr, "calibd: --check: %s\n", why.c_str());
		return kExitUsage;
	}
	const RigCheck r = checkRig(saved, rtCamRef, Calibrator(request.cameras[0].calibrator),
				    request.cameras[0].pattern, views);
	if (request.json)
		printf("%s\n", protocol::toJson(r, names, request.checkPath).dump(2).c_str());
	else
		printRigCheck(request.checkPath, names, r);
	return r.verdict == CheckVerdict::Holds ? kExitOk : r.verdict == CheckVerdict::Moved ? kExitMoved : kExitCalibration;
}

} // namespace

bool parseRigCameras(const std::string &spec, std::vector<std::pair<std::string, std::string>> *cameras,
		     std::string *why)
{
	cameras->clear();
	std::set<std::string> names;
	size_t start = 0;
	while (start <= spec.size()) {
		const size_t comma = spec.find(',', start);
		const std::string item = spec.substr(start, comma == std::string::npos ? std::string::npos : comma - start);
		const size_t eq = item.find('=');
		if (eq == std::string::npos || eq + 1 == item.size()) {
			*why = "--rig: '" + item + "' is not NAME=SOURCE";
			return false;
		}
		const std::string name = item.substr(0, eq);
		if (!validCameraName(name)) {
			*why = "--rig: '" + name + "' is not a valid camera name";
			return false;
		}
		if (!names.insert(name).second) {
			*why = "--rig: camera '" + name + "' is named twice";
			return false;
		}
		cameras->emplace_back(name, item.substr(eq + 1));
		if (comma == std::string::npos)
			break;
		start = comma + 1;
	}
	if (cameras->size() < 2) {
		*why = "--rig needs at least two cameras (NAME=SOURCE,NAME=SOURCE)";
		return false;
	}
	return true;
}

int runOnceRig(OnceRigRequest request)
{
	// As --once: logs on stderr, warnings unless CALIBD_LOG_LEVEL asks for more.
	const char *level = getenv("CALIBD_LOG_LEVEL");
	setupLogging(level ? level : "warn");
	std::vector<CameraRun> runs(request.cameras.size());
	std::string why;
	for (size_t c = 0; c < request.cameras.size(); ++c)
		if (const int rc = runCamera(request.cameras[c], &runs[c], &why); rc != kExitOk) {
			fprintf(stderr, "calibd: %s\n", why.c_str());
			return rc;
		}
	protocol::RigResult result;
	for (const CameraRun &r : runs)
		result.names.push_back(r.name);
	const std::vector<RigView> views = pairViews(runs, &result);
	if (!request.checkPath.empty())
		return checkSavedRig(request, result.names, views);
	std::vector<CameraModel> start;
	for (const CameraRun &r : runs)
		start.push_back(r.calibration.model);
	CalibrationError err;
	const auto rig = calibrateRig(request.cameras[0].pattern, start, views, {}, &err);
	if (!rig) {
		fprintf(stderr, "calibd: the rig's calibration is impossible: %s\n", err.message.c_str());
		return kExitCalibration;
	}
	if (!request.output.empty()) {
		std::vector<std::string> notes;
		const bool written = writeRigFiles(request.output, *rig, result.names, &notes, &why);
		for (const std::string &n : notes)
			fprintf(stderr, "calibd: %s\n", n.c_str());
		if (!written) {
			fprintf(stderr, "calibd: cannot write the rig: %s\n", why.c_str());
			return kExitFailure;
		}
		result.written = request.output;
	}
	result.rig = &*rig;
	const nlohmann::json out = protocol::toJson(result);
	if (request.json)
		printf("%s\n", out.dump(2).c_str());
	else
		printRig(out);
	return kExitOk;
}

} // namespace calibd
