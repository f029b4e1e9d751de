#include "config.h"

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <fstream>
#include <set>
#include <sstream>

#include <yaml-cpp/yaml.h>

#include "component_log.h"
#include "option_error.h"

namespace calibd {

namespace {

// Collects problems with where they are: "file:line: key: message".
class Checker {
public:
	explicit Checker(std::string file) : file_(std::move(file)) {}

	void fail(const YAML::Node &node, const std::string &key, const std::string &message)
	{
		std::string where = file_;
		if (node.IsDefined() && node.Mark().line >= 0)
			where += ":" + std::to_string(node.Mark().line + 1);
		errors_.push_back(where + ": " + (key.empty() ? "" : key + ": ") + message);
	}
	void failAt(const YAML::Mark &mark, const std::string &message)
	{
		errors_.push_back(file_ + ":" + std::to_string(mark.line + 1) + ": " + message);
	}

	// Every key of `map` must be in `known`.
	bool checkKeys(const YAML::Node &map, const std::string &path, std::initializer_list<const char *> known)
	{
		if (!map.IsMap()) {
			fail(map, path, "must be a mapping");
			return false;
		}
		for (const auto &kv : map) {
			const std::string key = kv.first.Scalar();
			bool ok = false;
			for (const char *k : known)
				ok = ok || key == k;
			if (!ok) {
				std::string list;
				for (const char *k : known)
					list += (list.empty() ? "" : ", ") + std::string(k);
				fail(kv.first, join(path, key), "unknown key (known here: " + list + ")");
			}
		}
		return true;
	}

	static std::string join(const std::string &path, const std::string &key)
	{
		return path.empty() ? key : path + "." + key;
	}

	bool getString(const YAML::Node &map, const std::string &path, const char *key, std::string *out)
	{
		const YAML::Node n = map[key];
		if (!n.IsDefined() || n.IsNull())
			return false;
		if (!n.IsScalar()) {
			fail(n, join(path, key), "must be a string");
			return false;
		}
		*out = n.Scalar();
		return true;
	}
	void getBool(const YAML::Node &map, const std::string &path, const char *key, bool *out)
	{
		const YAML::Node n = map[key];
		if (!n.IsDefined() || n.IsNull())
			return;
		bool v = false;
		if (!n.IsScalar() || !YAML::convert<bool>::decode(n, v)) {
			fail(n, join(path, key), "must be true or false");
			return;
		}
		*out = v;
	}
	void getInt(const YAML::Node &map, const std::string &path, const char *key, int *out, long lo, long hi)
	{
		const YAML::Node n = map[key];
		if (!n.IsDefined() || n.IsNull())
			return;
		long v = 0;
		if (!n.IsScalar() || !YAML::convert<long>::decode(n, v)) {
			fail(n, join(path, key), "must be an integer");
			return;
		}
		if (v < lo || v > hi) {
			fail(n, join(path, key), "must be between " + std::to_string(lo) + " and " + std::to_string(hi));
			return;
		}
		*out = int(v);
	}
	void getDouble(const YAML::Node &map, const std::string &path, const char *key, double *out, double lo,
		       double hi)
	{
		const YAML::Node n = map[key];
		if (!n.IsDefined() || n.IsNull())
			return;
		double v = 0;
		if (!n.IsScalar() || !YAML::convert<double>::decode(n, v) || !std::isfinite(v)) {
			fail(n, join(path, key), "must be a number");
			return;
		}
		if (v < lo || v > hi) {
			std::ostringstream s;
			s << "must be between " << lo << " and " << hi;
			fail(n, join(path, key), s.str());
			return;
		}
		*out = v;
	}
	// A string that must be one of `choices`; returns its index or -1.
	int getChoice(const YAML::Node &map, const std::string &path, const char *key,
		      std::initializer_list<const char *> choices)
	{
		std::string s;
		if (!getString(map, path, key, &s))
			return -1;
		int i = 0;
		std::string list;
		for (const char *c : choices) {
			if (s == c)
				return i;
			list.append(list.empty() ? "" : "|").append(c);
			i++;
		}
		fail(map[key], join(path, key), "unknown value '" + s + "' (expected " + list + ")");
		return -1;
	}

	bool ok() const { return errors_.empty(); }
	std::string message() const
	{
		std::string m;
		for (const auto &e : errors_)
			m += (m.empty() ? "" : "\n") + e;
		return m;
	}

private:
	std::string file_;
	std::vector<std::string> errors_;
};

} // namespace

bool validCameraName(const std::string &s)
{
	if (s.empty() || s.size() > 64)
		return false;
	for (char c : s)
		if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '-' || c == '_' || c == '.'))
			return false;
	return s[0] != '.';
}

namespace {

const std::set<std::string> kLogLevels = { "trace", "debug", "info", "warn", "error", "critical", "off" };
constexpr const char *kLogLevelList = "trace|debug|info|warn|error|critical|off";

// The "log" section: `level`, every component's, and a component's own level
// (log: { level: info, v4l2: debug }). `log_level` is the older spelling of
// log.level; a file gives the level in one of the two places.
void parseLog(Checker &c, const YAML::Node &n, bool levelGiven, DaemonConfig *out)
{
	if (!n.IsMap()) {
		c.fail(n, "log", "must be a mapping (level: info, v4l2: debug, ...)");
		return;
	}
	for (const auto &kv : n) {
		const std::string key = kv.first.Scalar();
		const std::string path = Checker::join("log", key);
		if (key != "level" && !logs::find(key)) {
			std::string known = "level";
			for (std::string_view name : logs::kComponents)
				known.append(", ").append(name);
			c.fail(kv.first, path, "unknown component (known here: " + known + ")");
			continue;
		}
		if (!kv.second.IsScalar()) {
			c.fail(kv.second, path, std::string("must be a level (") + kLogLevelList + ")");
			continue;
		}
		const std::string level = kv.second.Scalar();
		if (!kLogLevels.count(level)) {
			c.fail(kv.second, path, "unknown level '" + level + "' (" + kLogLevelList + ")");
			continue;
		}
		if (key != "level")
			out->componentLogLevels[key] = level;
		else if (levelGiven)
			c.fail(kv.first, path, "log_level gives the level already; give it in one place");
		else
			out->logLevel = level;
	}
}

void parseDetector(Checker &c, const YAML::Node &n, const std::string &path, DetectorOptions *d,
		   TrackerOptions *tracking)
{
	if (!c.checkKeys(n, path,
			 { "method", "adaptive_threshold", "fallback_sb", "max_search_width", "time_budget_ms",
			   "border_margin_squares", "max_grid_residual", "tracking", "tracking_charuco" }))
		return;
	c.getBool(n, path, "tracking", &tracking->enabled);
	c.getBool(n, path, "tracking_charuco", &tracking->charuco);
	c.getDouble(n, path, "max_grid_residual", &d->maxGridResidual, 0.01, 0.5);
	const int m = c.getChoice(n, path, "method", { "classic", "sb" });
	if (m >= 0)
		d->method = m == 0 ? DetectorOptions::Method::Classic : DetectorOptions::Method::SectorBased;
	c.getBool(n, path, "adaptive_threshold", &d->adaptiveThreshold);
	c.getBool(n, path, "fallback_sb", &d->fallbackToSB);
	c.getInt(n, path, "max_search_width", &d->maxSearchWidth, 0, 16384);
	c.getDouble(n, path, "time_budget_ms", &d->timeBudgetMs, 1.0, 10000.0);
	c.getDouble(n, path, "border_margin_squares", &d->borderMarginSquares, 0.0, 10.0);
}

void parseSolver(Checker &c, const YAML::Node &n, const std::string &path, CalibratorOptions *o, int *fullEvery)
{
	if (!c.checkKeys(n, path,
			 { "fix_skew", "fix_k3", "fix_tangential", "max_iterations", "threads", "covariance",
			   "outlier_sigma", "outlier_min_px", "min_views", "full_solve_every" }))
		return;
	c.getBool(n, path, "fix_skew", &o->fixSkew);
	c.getBool(n, path, "fix_k3", &o->fixK3);
	c.getBool(n, path, "fix_tangential", &o->fixTangential);
	c.getInt(n, path, "max_iterations", &o->maxIterations, 1, 10000);
	c.getInt(n, path, "threads", &o->numThreads, 1, 64);
	c.getBool(n, path, "covariance", &o->computeCovariance);
	c.getDouble(n, path, "outlier_sigma", &o->outlierSigma, 0.0, 100.0);
	c.getDouble(n, path, "outlier_min_px", &o->outlierMinPx, 0.0, 1000.0);
	c.getInt(n, path, "min_views", &o->minViews, 2, 10000);
	c.getInt(n, path, "full_solve_every", fullEvery, 1, 100000);
}

// The "http" section: the web page.
void parseHttp(Checker &c, const YAML::Node &n, HttpConfig *http)
{
	if (!c.checkKeys(n, "http", { "listen", "fps", "width", "max_streams" }))
		return;
	std::string listen, why;
	if (c.getString(n, "http", "listen", &listen)) {
		http->listen = parseHttpAddress(listen, &why);
		if (!http->listen)
			c.fail(n["listen"], "http.listen", why);
	}
	c.getInt(n, "http", "fps", &http->fps, 1, 30);
	c.getInt(n, "http", "width", &http->width, 160, 4096);
	c.getInt(n, "http", "max_streams", &http->maxStreams, 1, 256);
}

} // namespace

bool applyLensModel(const std::string &name, PipelineConfig *p, std::string *why)
{
	p->autoModel = name == "auto";
	if (p->autoModel)
		return true;
	const auto kind = parseLensKind(name, why);
	if (!kind) {
		if (why)
			*why = "unknown lens model '" + name +
			       "' (expected auto, opencv5, opencv8, fisheye, ds (double_sphere) or eucm "
			       "(extended_unified); or the distortion_model plumb_bob, rational_polynomial or equidistant)";
		return false;
	}
	p->calibrator.lens = *kind;
	return true;
}

// An options check's error with the command-line flag in place of the config key
// the flag sets: "--max-views: must not be below stop.min_views".
static std::string asFlagError(const std::string &error)
{
	static const std::pair<const char *, const char *> kFlags[] = {
		{ "stop.max_views", "--max-views" },
		{ "stop.target_uncertainty_px", "--target-uncertainty" },
		{ "stop.max_rms_px", "--max-rms" },
		{ "gate.min_charuco_corners", "--min-charuco-corners" },
		{ "stop", "--target-uncertainty / --max-views" },
	};
	std::string key, message;
	splitOptionError(error, &key, &message);
	for (const auto &[k, flag] : kFlags)
		if (key == k)
			return std::string(flag) + ": " + message;
	return error;
}

bool applyStopRule(const CommandLineCamera &cam, StopOptions *stop, std::string *why)
{
	stop->targetUncertaintyPx = cam.targetUncertaintyPx;
	stop->maxViews = cam.maxViews;
	stop->maxRmsPx = cam.maxRmsPx;
	std::string error;
	if (stop->isValid(&error))
		return true;
	if (why)
		*why = asFlagError(error);
	return false;
}

namespace {

// "pattern": the board spec, required.
void parsePatternKey(Checker &c, const YAML::Node &n, const std::string &path, PatternSpec *pattern)
{
	std::string spec;
	if (!c.getString(n, path, "pattern", &spec)) {
		c.fail(n, path, "\"pattern\" is required (e.g. chessboard:9x6:0.025)");
	} else {
		std::string why;
		auto parsed = PatternSpec::parse(spec, &why);
		if (!parsed)
			c.fail(n["pattern"], Checker::join(path, "pattern"), why);
		else
			*pattern = *parsed;
	}
}

// A camera's "gate" section.
void parseGate(Checker &c, const YAML::Node &g, const std::string &gp, GateOptions *gate)
{
	if (c.checkKeys(g, gp, { "mode", "average_frames", "min_gain_of_best", "min_charuco_corners" })) {
		const int m = c.getChoice(g, gp, "mode", { "information", "none" });
		if (m >= 0)
			gate->mode = m == 0 ? GateOptions::Mode::Information : GateOptions::Mode::None;
		c.getInt(g, gp, "average_frames", &gate->average.maxFrames, 1, 300);
		c.getDouble(g, gp, "min_gain_of_best", &gate->minGainOfBest, 0.0, 1.0);
		c.getInt(g, gp, "min_charuco_corners", &gate->minCharucoCorners, 6, 10000);
	}
}

// A camera's "stop" section.
void parseStop(Checker &c, const YAML::Node &s, const std::string &sp, PipelineConfig *p)
{
	if (c.checkKeys(s, sp,
			{ "save_when_done", "target_uncertainty_px", "require_image_corners",
			  "max_relative_focal_sigma", "max_views", "min_views", "max_rms_px",
			  "working_distance_m" })) {
		StopOptions &st = p->stop;
		c.getBool(s, sp, "save_when_done", &p->saveWhenDone);
		c.getDouble(s, sp, "target_uncertainty_px", &st.targetUncertaintyPx, 0.0, 100.0);
		c.getBool(s, sp, "require_image_corners", &st.requireImageCorners);
		c.getDouble(s, sp, "max_relative_focal_sigma", &st.maxRelativeFocalSigma, 0.0, 1.0);
		c.getInt(s, sp, "max_views", &st.maxViews, 0, 100000);
		c.getInt(s, sp, "min_views", &st.minViews, 0, 100000);
		c.getDouble(s, sp, "max_rms_px", &st.maxRmsPx, 0.0, 1000.0);
		c.getDouble(s, sp, "working_distance_m", &st.uncertainty.workingDistance, 0.0, 1000.0);
	}
}

// A camera's "controls": control name -> value.
void parseControls(Checker &c, const YAML::Node &ctl, const std::string &cp,
		   std::map<std::string, std::string> *controls)
{
	if (!ctl.IsMap()) {
		c.fail(ctl, cp, "must be a mapping of control name to value");
	} else {
		for (const auto &kv : ctl) {
			if (!kv.second.IsScalar()) {
				c.fail(kv.second, Checker::join(cp, kv.first.Scalar()), "must be a scalar value");
				continue;
			}
			(*controls)[kv.first.Scalar()] = kv.second.Scalar();
		}
	}
}

// An options check's error ("solver.max_iterations: ...", option_error.h) as the
// camera's: "file:line: cameras[0].solver.max_iterations: ...", on the key's line when
// the file has the key, else on the deepest section of it that it has.
void failOption(Checker &c, const YAML::Node &camera, const std::string &path, const std::string &why)
{
	std::string key, message;
	splitOptionError(why, &key, &message);
	YAML::Node at(camera); // a handle on the camera's node; reset() moves it, changes nothing
	std::stringstream parts(key);
	for (std::string part; std::getline(parts, part, '.');) {
		const YAML::Node &here = at; // const: looking a key up must not add it
		if (!here.IsMap())
			break;
		const YAML::Node next = here[part];
		if (!next.IsDefined())
			break;
		at.reset(next);
	}
	c.fail(at, key.empty() ? path : Checker::join(path, key), message);
}

void parseCamera(Checker &c, const YAML::Node &n, const std::string &path, CameraConfig *cam)
{
	PipelineConfig &p = cam->pipeline;
	if (!c.checkKeys(n, path,
			 { "name", "source", "pattern", "model", "output", "format", "kalibr", "autostart", "gate", "stop",
			   "detector", "solver", "controls" }))
		return;
	if (!c.getString(n, path, "name", &p.name))
		c.fail(n, path, "\"name\" is required");
	else if (!validCameraName(p.name))
		c.fail(n["name"], Checker::join(path, "name"),
		       "'" + p.name + "' is not a valid camera name (letters, digits, '-', '_', '.'; at most 64)");
	if (!c.getString(n, path, "source", &p.sourceUri) || p.sourceUri.empty())
		c.fail(n, path, "\"source\" is required (replay:..., v4l2:..., libcamera:...)");

	parsePatternKey(c, n, path, &p.pattern);
	c.getString(n, path, "output", &p.outputPath);
	c.getString(n, path, "kalibr", &p.kalibrPath);
	if (!p.kalibrPath.empty() && p.outputPath.empty())
		c.fail(n["kalibr"], Checker::join(path, "kalibr"), "is written with the intrinsics: set \"output\" too");
	const int f = c.getChoice(n, path, "format", { "opencv", "ros" });
	if (f >= 0)
		p.outputFormat = f == 0 ? OutputFormat::OpenCv : OutputFormat::Ros;
	c.getBool(n, path, "autostart", &p.autoStart);

	if (const YAML::Node g = n["gate"]; g.IsDefined() && !g.IsNull())
		parseGate(c, g, Checker::join(path, "gate"), &p.gate);
	if (const YAML::Node s = n["stop"]; s.IsDefined() && !s.IsNull())
		parseStop(c, s, Checker::join(path, "stop"), &p);
	if (const YAML::Node d = n["detector"]; d.IsDefined() && !d.IsNull())
		parseDetector(c, d, Checker::join(path, "detector"), &p.detector, &p.tracking);
	if (const YAML::Node s = n["solver"]; s.IsDefined() && !s.IsNull())
		parseSolver(c, s, Checker::join(path, "solver"), &p.calibrator, &p.fullSolveEvery);
	if (const YAML::Node ctl = n["controls"]; ctl.IsDefined() && !ctl.IsNull())
		parseControls(c, ctl, Checker::join(path, "controls"), &p.controls);
	std::string why, model;
	if (c.getString(n, path, "model", &model) && !applyLensModel(model, &p, &why))
		c.fail(n["model"], Checker::join(path, "model"), why);
	if (!p.detector.isValid(&why))
		failOption(c, n, path, why);
	if (!p.calibrator.isValid(&why))
		failOption(c, n, path, why);
	if (!p.gate.isValid(&why))
		failOption(c, n, path, why);
	if (!p.stop.isValid(&why))
		failOption(c, n, path, why);
	cam->fingerprint = YAML::Dump(n);
}

void parseRigStop(Checker &c, const YAML::Node &n, const std::string &path, RigStopOptions *stop)
{
	if (!c.checkKeys(n, path, { "target_uncertainty_px", "distance_m", "min_instants", "max_instants" }))
		return;
	c.getDouble(n, path, "target_uncertainty_px", &stop->targetPx, 0.0, 100.0);
	c.getDouble(n, path, "distance_m", &stop->distanceM, 0.0, 1000.0);
	c.getInt(n, path, "min_instants", &stop->minInstants, 2, 100000);
	c.getInt(n, path, "max_instants", &stop->maxInstants, 2, 100000);
	std::string why;
	if (!stop->isValid(&why))
		c.fail(n, path, why);
}

// The rig's cameras: names from cameras:, each once, at least two; the pattern
// is the reference camera's, and every camera must use the same.
void parseRigCameras(Checker &c, const YAML::Node &n, const std::string &path, const DaemonConfig &config,
		     RigConfig *rig)
{
	const YAML::Node cams = n["cameras"];
	if (!cams.IsDefined() || !cams.IsSequence() || cams.size() < 2) {
		c.fail(cams.IsDefined() ? cams : n, Checker::join(path, "cameras"),
		       "a list of at least two camera names from cameras: is required");
		return;
	}
	std::set<std::string> seen;
	for (size_t i = 0; i < cams.size(); ++i) {
		const std::string where = Checker::join(path, "cameras[" + std::to_string(i) + "]");
		const std::string name = cams[i].IsScalar() ? cams[i].Scalar() : std::string();
		const CameraConfig *cam = config.camera(name);
		if (!cam)
			c.fail(cams[i], where, "no camera named '" + name + "' in cameras:");
		else if (!seen.insert(name).second)
			c.fail(cams[i], where, "camera '" + name + "' is in this rig twice");
		else if (!rig->cameras.empty() &&
			 cam->pipeline.pattern.toString() != config.camera(rig->cameras[0])->pipeline.pattern.toString())
			c.fail(cams[i], where, "camera '" + name + "' looks for another board than '" + rig->cameras[0] + "'");
		if (cam && seen.count(name) && std::find(rig->cameras.begin(), rig->cameras.end(), name) == rig->cameras.end())
			rig->cameras.push_back(name);
	}
	if (!rig->cameras.empty())
		rig->pattern = config.camera(rig->cameras[0])->pipeline.pattern;
}

void parseRig(Checker &c, const YAML::Node &n, const std::string &path, const DaemonConfig &config,
	      RigConfigEntry *entry)
{
	RigConfig &rig = entry->rig;
	if (!c.checkKeys(n, path, { "name", "cameras", "sync_tolerance_ms", "output", "stop" }))
		return;
	if (!c.getString(n, path, "name", &rig.name))
		c.fail(n, path, "\"name\" is required");
	else if (!validCameraName(rig.name))
		c.fail(n["name"], Checker::join(path, "name"), "'" + rig.name + "' is not a valid rig name");
	parseRigCameras(c, n, path, config, &rig);
	double toleranceMs = double(rig.syncToleranceNs) / 1e6;
	c.getDouble(n, path, "sync_tolerance_ms", &toleranceMs, 0.0, 1000.0);
	rig.syncToleranceNs = int64_t(toleranceMs * 1e6);
	c.getString(n, path, "output", &rig.outputPath);
	if (const YAML::Node s = n["stop"]; s.IsDefined() && !s.IsNull())
		parseRigStop(c, s, Checker::join(path, "stop"), &rig.stop);
	entry->fingerprint = YAML::Dump(n);
}

void parseRigs(Checker &c, const YAML::Node &rigs, DaemonConfig *out)
{
	if (!rigs.IsSequence()) {
		c.fail(rigs, "rigs", "must be a list of rigs");
		return;
	}
	std::set<std::string> names;
	for (size_t i = 0; i < rigs.size(); ++i) {
		const std::string path = "rigs[" + std::to_string(i) + "]";
		RigConfigEntry entry;
		parseRig(c, rigs[i], path, *out, &entry);
		if (!entry.rig.name.empty() && !names.insert(entry.rig.name).second)
			c.fail(rigs[i]["name"], path + ".name", "duplicate rig name '" + entry.rig.name + "'");
		out->rigs.push_back(std::move(entry));
	}
}

} // namespace

const CameraConfig *DaemonConfig::camera(const std::string &name) const
{
	for (const auto &c : cameras)
		if (c.pipeline.name == name)
			return &c;
	return nullptr;
}

void finalizeConfig(DaemonConfig *config)
{
	for (auto &entry : config->rigs) {
		RigConfig &r = entry.rig;
		r.stateDir = config->stateDir;
		if (!r.outputPath.empty() && r.outputPath[0] != '/' && !config->stateDir.empty())
			r.outputPath = config->stateDir + "/" + r.outputPath;
	}
	for (auto &cam : config->cameras) {
		PipelineConfig &p = cam.pipeline;
		p.stateDir = config->stateDir;
		if (!p.outputPath.empty() && p.outputPath[0] != '/' && !config->stateDir.empty())
			p.outputPath = config->stateDir + "/" + p.outputPath;
		if (!p.kalibrPath.empty() && p.kalibrPath[0] != '/' && !config->stateDir.empty())
			p.kalibrPath = config->stateDir + "/" + p.kalibrPath;
		// What a camera's behaviour depends on besides its own section.
		const std::string extra = "\nstate_dir: " + config->stateDir + "\noutput: " + p.outputPath +
					  "\nkalibr: " + p.kalibrPath + "\n";
		if (cam.fingerprint.find("\n#resolved\n") == std::string::npos)
			cam.fingerprint += "\n#resolved\n" + extra;
		else
			cam.fingerprint = cam.fingerprint.substr(0, cam.fingerprint.find("\n#resolved\n")) +
					  "\n#resolved\n" + extra;
	}
}

int parseConfig(const std::string &text, const std::string &fileName, DaemonConfig *config, std::string *error)
{
	Checker c(fileName);
	YAML::Node root;
	try {
		root = YAML::Load(text);
	} catch (const YAML::Exception &e) {
		c.failAt(e.mark, e.msg);
		*error = c.message();
		return -EINVAL;
	}

	DaemonConfig out;
	out.path = fileName;
	if (root.IsNull() || !root.IsDefined()) {
		*error = fileName + ": the file is empty";
		return -EINVAL;
	}
	try {
		if (c.checkKeys(root, "",
				{ "socket", "socket_group", "state_dir", "log_level", "log", "max_clients",
				  "idle_timeout_s", "detection_threads", "http", "cameras", "rigs" })) {
			c.getString(root, "", "socket", &out.socketPath);
			if (out.socketPath.empty() || out.socketPath[0] != '/' || out.socketPath.size() >= 108)
				c.fail(root["socket"], "socket", "must be an absolute path shorter than 108 bytes");
			c.getString(root, "", "socket_group", &out.socketGroup);
			c.getString(root, "", "state_dir", &out.stateDir);
			if (!out.stateDir.empty() && out.stateDir[0] != '/')
				c.fail(root["state_dir"], "state_dir", "must be an absolute path");
			const bool levelGiven = c.getString(root, "", "log_level", &out.logLevel);
			if (levelGiven && !kLogLevels.count(out.logLevel))
				c.fail(root["log_level"], "log_level",
				       "unknown level '" + out.logLevel + "' (" + kLogLevelList + ")");
			if (const YAML::Node l = root["log"]; l.IsDefined() && !l.IsNull())
				parseLog(c, l, levelGiven, &out);
			c.getInt(root, "", "max_clients", &out.maxClients, 1, 1024);
			c.getInt(root, "", "idle_timeout_s", &out.idleTimeoutSec, 1, 86400);
			c.getInt(root, "", "detection_threads", &out.detectionThreads, 0, 64);
			if (const YAML::Node h = root["http"]; h.IsDefined() && !h.IsNull())
				parseHttp(c, h, &out.http);

			const YAML::Node cams = root["cameras"];
			if (!cams.IsDefined() || cams.IsNull() || !cams.IsSequence() || cams.size() == 0) {
				c.fail(cams.IsDefined() ? cams : root, "cameras", "a non-empty list of cameras is required");
			} else {
				std::set<std::string> names, outputs;
				for (size_t i = 0; i < cams.size(); ++i) {
					const std::string path = "cameras[" + std::to_string(i) + "]";
					CameraConfig cam;
					parseCamera(c, cams[i], path, &cam);
					const std::string &name = cam.pipeline.name;
					if (!name.empty() && !names.insert(name).second)
						c.fail(cams[i]["name"], path + ".name", "duplicate camera name '" + name + "'");
					out.cameras.push_back(std::move(cam));
				}
				finalizeConfig(&out);
				for (size_t i = 0; i < out.cameras.size(); ++i) {
					const std::string &o = out.cameras[i].pipeline.outputPath;
					if (!o.empty() && !outputs.insert(o).second)
						c.fail(cams[i]["output"], "cameras[" + std::to_string(i) + "].output",
						       "another camera writes '" + o + "' already");
				}
			}
			if (const YAML::Node r = root["rigs"]; r.IsDefined() && !r.IsNull()) {
				parseRigs(c, r, &out);
				finalizeConfig(&out);
			}
		}
	} catch (const YAML::Exception &e) {
		c.failAt(e.mark, e.msg);
	}
	if (!c.ok()) {
		*error = c.message();
		return -EINVAL;
	}
	*config = std::move(out);
	return 0;
}

int loadConfigFile(const std::string &path, DaemonConfig *config, std::string *error)
{
	std::ifstream f(path, std::ios::binary);
	if (!f) {
		const int err = errno ? errno : ENOENT;
		*error = "cannot read config '" + path + "': " + std::strerror(err);
		return -err;
	}
	std::stringstream ss;
	ss << f.rdbuf();
	if (ss.str().size() > (1u << 20)) {
		*error = "config '" + path + "' is larger than 1 MiB";
		return -EINVAL;
	}
	return parseConfig(ss.str(), path, config, error);
}

int addCommandLineCamera(const CommandLineCamera &cl, DaemonConfig *config, std::string *error)
{
	CameraConfig cam;
	PipelineConfig &p = cam.pipeline;
	p.name = cl.name;
	if (!validCameraName(p.name)) {
		*error = "--name '" + p.name + "' is not a valid camera name";
		return -EINVAL;
	}
	if (cl.source.empty() || cl.pattern.empty()) {
		*error = "a camera on the command line needs --source and --pattern";
		return -EINVAL;
	}
	p.sourceUri = cl.source;
	auto pattern = PatternSpec::parse(cl.pattern, error);
	if (!pattern)
		return -EINVAL;
	p.pattern = *pattern;
	p.outputPath = cl.output;
	p.kalibrPath = cl.kalibr;
	if (!p.kalibrPath.empty() && p.outputPath.empty()) {
		*error = "--kalibr is written with the intrinsics: give --output too";
		return -EINVAL;
	}
	auto format = parseOutputFormat(cl.format);
	if (!format) {
		*error = "--format must be opencv or ros";
		return -EINVAL;
	}
	p.outputFormat = *format;
	if (cl.gate != "information" && cl.gate != "none") {
		*error = "--gate must be information or none";
		return -EINVAL;
	}
	p.gate.mode = cl.gate == "none" ? GateOptions::Mode::None : GateOptions::Mode::Information;
	p.gate.minCharucoCorners = cl.minCharucoCorners;
	if (std::string why; !p.gate.isValid(&why)) {
		*error = asFlagError(why);
		return -EINVAL;
	}
	if (!applyLensModel(cl.model, &p, error)) {
		*error = "--model: " + *error;
		return -EINVAL;
	}
	if (!applyStopRule(cl, &p.stop, error))
		return -EINVAL;
	cam.fingerprint = "name: " + cl.name + "\nsource: " + cl.source + "\npattern: " + cl.pattern +
			  "\noutput: " + cl.output + "\nformat: " + cl.format + "\ngate: " + cl.gate +
			  "\nmodel: " + cl.model + "\nmin_charuco_corners: " + std::to_string(cl.minCharucoCorners) +
			  "\ntarget_uncertainty_px: " + std::to_string(cl.targetUncertaintyPx) +
			  "\nmax_views: " + std::to_string(cl.maxViews) +
			  "\nmax_rms_px: " + std::to_string(cl.maxRmsPx) + "\n";
	if (config->camera(p.name)) {
		*error = "camera '" + p.name + "' is configured twice";
		return -EINVAL;
	}
	config->cameras.push_back(std::move(cam));
	finalizeConfig(config);
	return 0;
}

} // namespace calibd
