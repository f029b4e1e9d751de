#include "render.h"

#include <algorithm>
#include <cmath>
#include <iterator>
#include <ctime>
#include <iomanip>
#include <sstream>

#include "protocol.h"

namespace calibd {

namespace {

using json = nlohmann::json;

std::string str(const json &j, const char *key, const std::string &dflt = "")
{
	if (!j.is_object())
		return dflt;
	auto it = j.find(key);
	if (it == j.end() || it->is_null())
		return dflt;
	if (it->is_string())
		return it->get<std::string>();
	return it->dump();
}

// j[key] when j is an object that has it, else null (never throws).
const json &field(const json &j, const char *key)
{
	static const json kNull;
	if (!j.is_object())
		return kNull;
	const auto it = j.find(key);
	return it == j.end() ? kNull : *it;
}

// True when j[key] is true.
bool flag(const json &j, const char *key)
{
	const json &v = field(j, key);
	return v.is_boolean() && v.get<bool>();
}

std::optional<double> num(const json &j, const char *key)
{
	if (!j.is_object())
		return std::nullopt;
	auto it = j.find(key);
	if (it == j.end() || !it->is_number())
		return std::nullopt;
	return it->get<double>();
}

std::string words(const json &v);

std::string fixed(double v, int prec)
{
	std::ostringstream s;
	s << std::fixed << std::setprecision(prec) << v;
	return s.str();
}

std::string scalar(const json &v)
{
	if (v.is_string())
		return v.get<std::string>();
	if (v.is_number_float())
		return fixed(v.get<double>(), 3);
	if (v.is_boolean())
		return v.get<bool>() ? "yes" : "no";
	if (v.is_null())
		return "-";
	if (v.is_number())
		return v.dump();
	return words(v);
}

// Any value in words, without JSON's punctuation: "a 1, b 2" for an object,
// "1, 2, 3" for an array, "(a 1; b 2)" for nesting.
std::string words(const json &v)
{
	if (!v.is_structured())
		return scalar(v);
	std::string s;
	for (const auto &[k, e] : v.items()) {
		const std::string part = e.is_structured() ? "(" + words(e) + ")" : scalar(e);
		s += (s.empty() ? "" : v.is_object() ? "; " : ", ") + (v.is_object() ? k + " " : std::string()) + part;
	}
	return s.empty() ? "none" : s;
}

// "a 3, b 5" for an object of counters.
std::string counters(const json &obj)
{
	std::string s;
	if (!obj.is_object())
		return s;
	for (const auto &[k, v] : obj.items()) {
		if (v.is_structured())
			continue;
		s += (s.empty() ? "" : ", ") + k + " " + scalar(v);
	}
	return s;
}

// A grid of fractions (rows of numbers) as shaded cells.
void renderGrid(const json &grid, std::ostream &out, const std::string &indent)
{
	static const char *shades[] = { " .", " -", " +", " *", " #" };
	for (const auto &row : grid) {
		if (!row.is_array())
			continue;
		out << indent << "|";
		for (const auto &cell : row) {
			double v = cell.is_number() ? cell.get<double>() : 0.0;
			if (cell.is_boolean())
				v = cell.get<bool>() ? 1.0 : 0.0;
			v = std::clamp(std::isfinite(v) ? v : 0.0, 0.0, 1.0);
			out << shades[std::min(4, int(v * 4.999))];
		}
		out << " |\n";
	}
}

// "[lo, hi]" of a tilt range as "-10.0° to 25.0°".
std::string range(const json &r)
{
	if (!r.is_array() || r.size() != 2 || !r[0].is_number() || !r[1].is_number())
		return words(r);
	return fixed(r[0].get<double>(), 1) + "° to " + fixed(r[1].get<double>(), 1) + "°";
}

void renderCoverage(const json &cov, std::ostream &out)
{
	if (!cov.is_object())
		return;
	out << "  coverage (ROS bars: spread of the kept views)\n";
	for (const char *k : { "x", "y", "size", "skew" })
		if (const auto f = num(cov, k))
			out << "    " << std::left << std::setw(10) << k << bar(*f) << "\n";
	if (const json &g = field(cov, "regions"); g.is_array() && !g.empty()) {
		out << "    regions (accepted corners over the image, # full)\n";
		renderGrid(g, out, "      ");
	}
	if (const json &t = field(cov, "tilt_deg"); t.is_object())
		out << "    tilt seen: about x " << range(field(t, "about_x")) << ", about y "
		    << range(field(t, "about_y")) << "\n";
	for (const auto &[k, v] : cov.items())
		if (k != "x" && k != "y" && k != "size" && k != "skew" && k != "regions" && k != "tilt_deg")
			out << "    " << k << ": " << words(v) << "\n";
}

std::string clock(const json &e)
{
	std::time_t t = std::time(nullptr);
	char buf[16];
	std::strftime(buf, sizeof(buf), "%H:%M:%S", std::localtime(&t));
	(void)e;
	return buf;
}

} // namespace

std::string bar(double fraction, int width)
{
	if (!std::isfinite(fraction))
		fraction = 0.0;
	fraction = std::clamp(fraction, 0.0, 1.0);
	const int full = int(std::lround(fraction * width));
	std::string s = "|" + std::string(size_t(full), '#') + std::string(size_t(width - full), '.') + "| ";
	s += fixed(fraction * 100.0, 0) + "%";
	return s;
}

// What the robust solve left out: "outliers: 3 corners dropped (over 1.20 px),
// views dropped: a.png", and the views the start could not pose. Nothing when
// the calibration does not say.
void renderOutliers(const json &c, std::ostream &out, const char *indent)
{
	const json &unposed = field(c, "unposed_views");
	if (unposed.is_array() && !unposed.empty()) {
		out << indent << "  views the start could not pose (left out):";
		for (const auto &v : unposed)
			out << " " << scalar(v);
		out << "\n";
	}
	const auto dropped = num(c, "outliers_dropped");
	if (!dropped)
		return;
	out << indent << "  outliers: " << static_cast<long long>(*dropped) << " corners dropped";
	if (const auto t = num(c, "outlier_threshold_px"))
		out << (*t > 0 ? " (over " + fixed(*t, 2) + " px)" : std::string(" (robust solve off)"));
	const json &views = field(c, "dropped_views");
	if (views.is_array() && !views.empty()) {
		out << ", views dropped:";
		for (const auto &v : views)
			out << " " << scalar(v);
	}
	out << "\n";
}

namespace {

// Skew, corners used, the per-view RMS spread and the calibration's pattern.
void renderFit(const json &c, std::ostream &out, const char *indent)
{
	const json &K = field(c, "camera_matrix");
	if (K.is_array() && K.size() == 3 && K[0].is_array() && K[0].size() == 3 && K[0][1].is_number() &&
	    K[0][1].get<double>() != 0.0)
		out << indent << "  skew " << fixed(K[0][1].get<double>(), 4) << "\n";
	std::vector<double> rms;
	for (const json &v : field(c, "per_view_rms"))
		if (const auto r = num(v, "rms"))
			rms.push_back(*r);
	out << indent << "  fit:";
	if (const auto n = num(c, "corners_used"))
		out << " " << static_cast<long long>(*n) << " corners used";
	if (!rms.empty()) {
		std::sort(rms.begin(), rms.end());
		out << ", per-view RMS " << fixed(rms.front(), 3) << " to " << fixed(rms.back(), 3) << " px (median "
		    << fixed(rms[rms.size() / 2], 3) << ")";
	}
	if (c.contains("pattern"))
		out << ", pattern " << str(c, "pattern");
	out << "\n";
}

void renderSolver(const json &sv, std::ostream &out, const char *indent)
{
	out << indent << "  solver: ";
	if (const auto n = num(sv, "iterations"))
		out << static_cast<long long>(*n) << " iterations, ";
	out << str(sv, "termination", "?") << (flag(sv, "converged") ? ", converged" : ", not converged")
	    << (flag(sv, "usable") ? ", usable" : ", not usable")
	    << (flag(sv, "warm_start") ? ", warm start" : ", cold start");
	if (const auto t = num(sv, "time_ms"))
		out << ", " << fixed(*t, 1) << " ms";
	const auto c0 = num(sv, "initial_cost"), c1 = num(sv, "final_cost");
	if (c0 && c1)
		out << ", cost " << fixed(*c0, 4) << " -> " << fixed(*c1, 4);
	out << "\n";
}

// model: auto's choice: the rule and reason, and each candidate's held-out
// RMS; or why no rule chose (no candidates).
void renderModelSelection(const json &s, std::ostream &out, const char *indent)
{
	if (!s.is_object())
		return;
	const json &rule = field(s, "rule");
	out << indent << "  model auto" << (rule.is_string() ? " (" + rule.get<std::string>() + ")" : std::string())
	    << ": " << str(s, "reason") << "\n";
	const json &candidates = field(s, "candidates");
	if (!candidates.is_array() || candidates.empty())
		return;
	out << indent << "   ";
	const auto views = num(s, "views");
	for (const json &k : candidates) {
		if (auto r = num(k, "held_out_rms"))
			out << " " << str(k, "model") << " " << fixed(*r, 3) << " px";
		else
			out << " " << str(k, "model") << " failed";
		if (auto v = num(k, "views"); v && views && *v < *views)
			out << " (at " << fixed(*v, 0) << " views)";
	}
	out << " (held-out RMS)\n";
}

} // namespace

void renderCalibration(const json &c, std::ostream &out, const char *indent)
{
	if (!c.is_object()) {
		out << indent << "calibration: none yet\n";
		return;
	}
	const json &sd = c.contains("stddev") ? c["stddev"] : json::object();
	auto pm = [&](const char *name, double v, int prec) {
		std::string s = std::string(name) + " " + fixed(v, prec);
		if (auto e = num(sd, name); e && *e > 0)
			s += " ± " + fixed(*e, prec);
		return s;
	};
	out << indent << "calibration:";
	if (auto rms = num(c, "rms"))
		out << " rms " << fixed(*rms, 3) << " px";
	if (c.contains("image_width"))
		out << ", " << str(c, "image_width") << "x" << str(c, "image_height");
	if (c.contains("views") && c["views"].is_array())
		out << ", " << c["views"].size() << " views";
	out << "\n";
	const json &K = field(c, "camera_matrix");
	if (K.is_array() && K.size() == 3 && K[0].is_array() && K[1].is_array() && K[0].size() == 3 &&
	    K[1].size() == 3 && K[0][0].is_number() && K[1][1].is_number() && K[0][2].is_number() &&
	    K[1][2].is_number()) {
		out << indent << "  " << pm("fx", K[0][0].get<double>(), 2) << "   " << pm("fy", K[1][1].get<double>(), 2)
		    << "\n";
		out << indent << "  " << pm("cx", K[0][2].get<double>(), 2) << "   " << pm("cy", K[1][2].get<double>(), 2)
		    << "\n";
	}
	const json &d = field(c, "distortion");
	std::vector<std::string> names = { "k1", "k2", "p1", "p2", "k3" };
	if (const json &n = field(c, "distortion_names"); n.is_array() && n.size() == d.size()) {
		names.clear();
		for (const auto &e : n)
			names.push_back(e.is_string() ? e.get<std::string>() : "?");
	}
	if (c.contains("model"))
		out << indent << "  model " << str(c, "model") << " (" << str(c, "distortion_model") << ")\n";
	renderModelSelection(field(c, "model_selection"), out, indent);
	if (d.is_array()) {
		out << indent << " ";
		for (size_t i = 0; i < d.size() && i < names.size(); ++i)
			if (d[i].is_number())
				out << " " << pm(names[i].c_str(), d[i].get<double>(), 5);
		out << "\n";
	}
	renderOutliers(c, out, indent);
	renderFit(c, out, indent);
	if (c.contains("solver") && c["solver"].is_object())
		renderSolver(c["solver"], out, indent);
}

namespace {

// The keys renderCamera() shows in its own words; any other is shown by name.
const char *const kCameraKeys[] = { "name", "state", "state_message", "source", "pattern", "output", "views",
				    "from_disk", "identity", "frames", "source_counters", "decisions", "timing_ms",
				    "coverage", "calibration", "calibration_error", "done", "assessment",
				    "uncertainty", "missing", "guidance", "persist_error", "last_frame" };

std::string pixel(const json &p)
{
	if (!p.is_array() || p.size() != 2 || !p[0].is_number() || !p[1].is_number())
		return words(p);
	return "(" + fixed(p[0].get<double>(), 0) + ", " + fixed(p[1].get<double>(), 0) + ")";
}

void renderHeader(const json &cam, std::ostream &out)
{
	out << str(cam, "name", "?") << "  " << str(cam, "state", "?");
	const std::string msg = str(cam, "state_message");
	if (!msg.empty())
		out << " (" << msg << ")";
	if (cam.contains("done"))
		out << (flag(cam, "done") ? ", done" : ", not done");
	out << "\n";
	for (const char *k : { "source", "pattern", "output", "identity" })
		if (!str(cam, k).empty())
			out << "  " << std::left << std::setw(9) << k << str(cam, k) << "\n";
	if (cam.contains("views"))
		out << "  views    " << scalar(cam["views"])
		    << (flag(cam, "from_disk") ? " (from disk: the camera has not opened in this run)" : "") << "\n";
	if (cam.contains("frames"))
		out << "  frames   " << counters(cam["frames"]) << "\n";
	if (cam.contains("source_counters") && cam["source_counters"].is_object() && !cam["source_counters"].empty())
		out << "  driver   " << counters(cam["source_counters"]) << "\n";
	if (cam.contains("decisions") && !counters(cam["decisions"]).empty())
		out << "  gate     " << counters(cam["decisions"]) << "\n";
	if (const json &t = field(cam, "timing_ms"); t.is_object()) {
		out << "  timing  ";
		const std::pair<const char *, const char *> parts[] = { { "detect_median", " detection median" },
									{ "solve_median", ", solve median" },
									{ "solve_last", ", last solve" } };
		for (const auto &[k, label] : parts)
			if (const auto v = num(t, k))
				out << label << " " << fixed(*v, 1) << " ms";
		out << "\n";
	}
	if (const json &f = field(cam, "last_frame"); f.is_object())
		out << "  last frame " << str(f, "sequence", "?") << ": "
		    << (flag(f, "found") ? "board found" : "no board") << ", gate: " << str(f, "decision", "?")
		    << "\n";
}

void renderUncertainty(const json &u, std::ostream &out)
{
	if (!u.is_object())
		return;
	if (!flag(u, "valid")) {
		out << "  uncertainty: none yet (no usable covariance)\n";
		return;
	}
	out << "  uncertainty (1 sigma): worst " << fixed(num(u, "worst_px").value_or(NAN), 3) << " px at "
	    << pixel(field(u, "worst_at")) << ", mean " << fixed(num(u, "mean_px").value_or(NAN), 3) << " px";
	if (const auto d = num(u, "distance_m"))
		out << ", for " << fixed(*d, 2) << " m";
	out << (flag(u, "rotation_aligned") ? ", camera rotation taken out" : "") << "\n";
	const json &values = field(u, "values");
	if (!values.is_array() || values.empty())
		return;
	const json &g = field(u, "grid");
	out << "    over the image, px";
	if (g.is_array() && g.size() == 2)
		out << " (" << scalar(g[0]) << " x " << scalar(g[1]) << " points)";
	out << ":\n";
	for (const json &row : values) {
		out << "     ";
		for (const json &v : row)
			out << " " << (v.is_number() ? fixed(v.get<double>(), 2) : std::string("  - "));
		out << "\n";
	}
}

void renderGuidanceDetail(const json &g, std::ostream &out)
{
	if (!g.is_object())
		return;
	out << "  next view: " << str(g, "region", "?") << ", board centre at " << pixel(field(g, "target_px"));
	if (const json &t = field(g, "tilt_deg"); t.is_object())
		out << ", tilted " << fixed(num(t, "about_x").value_or(0.0), 0) << "° about x and "
		    << fixed(num(t, "about_y").value_or(0.0), 0) << "° about y";
	if (const auto d = num(g, "distance_m"))
		out << ", at " << fixed(*d, 2) << " m";
	out << "\n";
	if (const auto w = num(g, "predicted_worst_px"))
		out << "    worst uncertainty after it " << fixed(*w, 3) << " px (gain "
		    << fixed(num(g, "gain").value_or(0.0) * 100.0, 0) << " %)\n";
	if (const json &o = field(g, "outline_px"); o.is_array() && !o.empty()) {
		out << "    board outline at";
		for (const json &p : o)
			out << " " << pixel(p);
		out << "\n";
	}
}

void renderLines(const char *label, const json &lines, std::ostream &out)
{
	if (lines.is_array())
		for (const json &l : lines)
			out << "  " << label << ": " << scalar(l) << "\n";
	else if (!lines.is_null())
		out << "  " << label << ": " << scalar(lines) << "\n";
}

void renderAssessment(const json &cam, std::ostream &out)
{
	const json &a = field(cam, "assessment");
	if (a.is_object()) {
		out << "  assessment: " << (flag(a, "done") ? "done (" + str(a, "stop_reason", "?") + ")"
									  : std::string("not done"))
		    << ", " << str(a, "views", "?") << " views";
		if (const auto f = num(a, "focal_rel_sigma"))
			out << ", focal sigma " << fixed(*f * 100.0, 3) << " % of f";
		out << "\n";
		if (const json &c = field(a, "coverage"); c.is_object()) {
			out << "    " << str(c, "occupied", "?") << " coverage cells reached, image corners "
			    << (flag(c, "corners_covered") ? "all covered" : "not all covered");
			if (const json &m = field(c, "missing_corners"); m.is_array() && !m.empty())
				out << " (none in " << words(m) << ")";
			out << "\n";
		}
		renderLines("warning", field(a, "warnings"), out);
	}
	renderUncertainty(cam.contains("uncertainty") ? cam["uncertainty"] : field(a, "uncertainty"), out);
	renderLines("missing", cam.contains("missing") ? cam["missing"] : field(a, "missing"), out);
	if (const json &g = field(cam, "guidance"); g.is_string())
		out << "  guidance: " << g.get<std::string>() << "\n";
	else
		renderLines("guidance", g.is_object() ? json(str(g, "text")) : g, out);
	if (a.is_object())
		renderGuidanceDetail(field(a, "guidance"), out);
}

} // namespace

void renderCamera(const json &cam, std::ostream &out)
{
	if (!cam.is_object())
		return;
	renderHeader(cam, out);
	if (cam.contains("coverage"))
		renderCoverage(cam["coverage"], out);
	renderCalibration(field(cam, "calibration"), out);
	if (cam.contains("calibration_error") && cam["calibration_error"].is_object())
		out << "  last solve: " << str(cam["calibration_error"], "code") << ": "
		    << str(cam["calibration_error"], "message") << "\n";
	renderAssessment(cam, out);
	if (cam.contains("persist_error"))
		out << "  persistence: " << str(cam, "persist_error") << "\n";
	// What a newer daemon sends and this calibctl does not know: by name, in words.
	for (const auto &[k, v] : cam.items())
		if (std::find(std::begin(kCameraKeys), std::end(kCameraKeys), k) == std::end(kCameraKeys) && !v.is_null())
			out << "  " << k << ": " << words(v) << "\n";
}

namespace {

// The daemon's detection threads, in words.
void renderDetection(const json &p, std::ostream &out)
{
	const long long threads = static_cast<long long>(num(p, "threads").value_or(0));
	const std::string cameras = str(p, "cameras", "0") + " camera(s)";
	if (threads == 0) {
		out << "detection: a thread per camera, " << cameras << "\n";
		return;
	}
	out << "detection: " << threads << " thread(s) shared by " << cameras;
	if (const auto d = num(p, "dedicated"); d && *d > 0)
		out << " (" << static_cast<long long>(*d) << " on a thread of its own)";
	out << ", " << str(p, "busy", "0") << " busy";
	const auto steps = num(p, "steps"), wait = num(p, "wait_ms_total");
	if (steps && *steps > 0 && wait)
		out << "; a frame waited " << fixed(*wait / *steps, 1) << " ms for a thread on average";
	out << "\n";
}

} // namespace

void renderStatus(const json &reply, std::ostream &out)
{
	const json &cams = field(reply, "cameras");
	bool first = true;
	for (const auto &c : cams) {
		if (!first)
			out << "\n";
		first = false;
		renderCamera(c, out);
	}
	if (cams.empty())
		out << "no cameras\n";
	for (const auto &r : field(reply, "rigs"))
		renderRig(r, out << "\n");
	if (reply.contains("daemon") && reply["daemon"].is_object()) {
		const json &d = reply["daemon"];
		out << "\ncalibd " << str(d, "version") << ", pid " << str(d, "pid") << ", up " << str(d, "uptime_s")
		    << " s, " << str(d, "clients") << " client(s), " << str(d, "watchers", "0") << " watcher(s)\n";
		if (!str(d, "config").empty())
			out << "config " << str(d, "config") << "\n";
		if (const json &c = field(d, "control"); c.is_object() && !c.empty())
			out << "control " << counters(c) << "\n";
		if (const json &p = field(d, "detection"); p.is_object())
			renderDetection(p, out);
	}
}

void renderViews(const json &reply, std::ostream &out)
{
	const json &views = reply.value("views", json::array());
	out << std::left << std::setw(6) << "id" << std::setw(28) << "frame" << std::setw(10) << "reason"
	    << std::setw(10) << "gain" << std::setw(9) << "corners" << "rms\n";
	for (const auto &v : views) {
		out << std::left << std::setw(6) << str(v, "id") << std::setw(28) << str(v, "frame") << std::setw(10)
		    << str(v, "reason");
		const auto g = num(v, "gain");
		out << std::setw(10) << (g ? fixed(*g, 3) : std::string("-"));
		// A partial view (some of a ChArUco board's corners) is marked with '*'.
		out << std::setw(9) << (str(v, "corners") + (v.value("partial", false) == true ? "*" : ""));
		const auto r = num(v, "rms");
		out << (r ? fixed(*r, 3) : std::string("-"));
		if (v.value("held_out", false) == true)
			out << "  (held out)";
		if (v.value("dropped", false) == true)
			out << "  (dropped by the solve)";
		else if (const auto n = num(v, "corners_dropped"); n && *n > 0)
			out << "  (" << static_cast<long long>(*n) << " corners dropped)";
		out << "\n";
	}
	out << views.size() << " view(s)\n";
}

namespace {

// The calibration event carries the headline figures only (the whole calibration
// is in `status` and `calibrate`).
void renderCalibrationEvent(const json &e, std::ostream &out)
{
	out << "new calibration";
	if (auto r = num(e, "rms"))
		out << " rms " << fixed(*r, 3) << " px";
	if (e.contains("views"))
		out << ", " << str(e, "views") << " views";
	for (const char *k : { "fx", "fy", "cx", "cy" })
		if (auto v = num(e, k))
			out << ", " << k << " " << fixed(*v, 2);
	if (e.value("usable", true) == false)
		out << " (not usable)";
}

void renderAssessmentEvent(const json &e, std::ostream &out)
{
	const json &a = e.value("assessment", json::object());
	out << "assessment: " << (a.value("done", false) ? "done" : "not done");
	const json &u = a.is_object() ? a.value("uncertainty", json()) : json();
	if (auto w = num(u, "worst_px"))
		out << ", worst uncertainty " << fixed(*w, 3) << " px";
	const json &missing = a.is_object() ? a.value("missing", json::array()) : json::array();
	if (missing.is_array() && !missing.empty())
		out << "; " << scalar(missing[0]);
}

} // namespace

void renderEvent(const json &e, std::ostream &out)
{
	namespace event = protocol::event;
	const std::string ev = str(e, "event", "?");
	out << clock(e) << " " << str(e, "camera", "-") << " ";
	if (ev == event::kFrames) {
		out << "frames " << counters(e.value("frames", json::object()));
	} else if (ev == event::kViewAccepted) {
		out << "view " << str(e, "id") << " accepted: " << str(e, "frame") << " (" << str(e, "reason");
		if (auto g = num(e, "gain"))
			out << ", gain " << fixed(*g, 3);
		out << ")";
	} else if (ev == event::kCalibration) {
		renderCalibrationEvent(e, out);
	} else if (ev == event::kAssessment) {
		renderAssessmentEvent(e, out);
	} else if (ev == event::kState) {
		out << "state " << str(e, "state");
		if (!str(e, "message").empty())
			out << ": " << str(e, "message");
	} else if (ev == event::kGuidance) {
		out << "guidance: " << str(e.value("guidance", json::object()), "text");
	} else if (ev == event::kRig) {
		const json &r = field(e, "rig");
		out << "rig " << str(r, "name") << " " << str(r, "state") << ", " << str(r, "instants", "0")
		    << " instant(s)";
		if (auto rms = num(r, "rms"))
			out << ", RMS " << fixed(*rms, 3) << " px";
		if (!str(r, "message").empty())
			out << ": " << str(r, "message");
	} else {
		out << ev;
		for (const auto &[k, v] : e.items())
			if (k != "event" && k != "camera" && k != "v")
				out << " " << k << "=" << scalar(v);
	}
	out << std::endl;
}

} // namespace calibd
