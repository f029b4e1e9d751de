#include "render.h"

#include <cmath>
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

std::optional<double> num(const json &j, const char *key)
{
	if (!j.is_object())
		return std::nullopt;
	auto it = j.find(key);
	if (it == j.end() || !it->is_number())
		return std::nullopt;
	return it->get<double>();
}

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
	return v.dump();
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

void renderCoverage(const json &cov, std::ostream &out)
{
	if (!cov.is_object())
		return;
	out << "  coverage\n";
	for (const auto &[k, v] : cov.items()) {
		if (v.is_number()) {
			const double f = v.get<double>();
			if (f >= 0.0 && f <= 1.0)
				out << "    " << std::left << std::setw(10) << k << bar(f) << "\n";
			else
				out << "    " << std::left << std::setw(10) << k << scalar(v) << "\n";
		} else if (v.is_array() && !v.empty() && v[0].is_array()) {
			out << "    " << k << "\n";
			renderGrid(v, out, "      ");
		} else if (v.is_object() && v.contains("fraction")) {
			const auto f = num(v, "fraction");
			out << "    " << std::left << std::setw(10) << k << (f ? bar(*f) : std::string("?")) << "\n";
		} else if (!v.is_null()) {
			out << "    " << std::left << std::setw(10) << k << v.dump() << "\n";
		}
	}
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
	std::string s = "[" + std::string(size_t(full), '#') + std::string(size_t(width - full), '.') + "] ";
	s += fixed(fraction * 100.0, 0) + "%";
	return s;
}

// What the robust solve left out: "outliers: 3 corners dropped (over 1.20 px),
// views dropped: a.png". Nothing when the calibration does not say.
void renderOutliers(const json &c, std::ostream &out, const char *indent)
{
	const auto dropped = num(c, "outliers_dropped");
	if (!dropped)
		return;
	out << indent << "  outliers: " << static_cast<long long>(*dropped) << " corners dropped";
	if (const auto t = num(c, "outlier_threshold_px"))
		out << (*t > 0 ? " (over " + fixed(*t, 2) + " px)" : std::string(" (robust solve off)"));
	const json &views = c.value("dropped_views", json::array());
	if (views.is_array() && !views.empty()) {
		out << ", views dropped:";
		for (const auto &v : views)
			out << " " << scalar(v);
	}
	out << "\n";
}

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
	const json &K = c.value("camera_matrix", json());
	if (K.is_array() && K.size() == 3 && K[0].is_array() && K[1].is_array() && K[0].size() == 3 &&
	    K[1].size() == 3 && K[0][0].is_number() && K[1][1].is_number() && K[0][2].is_number() &&
	    K[1][2].is_number()) {
		out << indent << "  " << pm("fx", K[0][0].get<double>(), 2) << "   " << pm("fy", K[1][1].get<double>(), 2)
		    << "\n";
		out << indent << "  " << pm("cx", K[0][2].get<double>(), 2) << "   " << pm("cy", K[1][2].get<double>(), 2)
		    << "\n";
	}
	const json &d = c.value("distortion", json());
	std::vector<std::string> names = { "k1", "k2", "p1", "p2", "k3" };
	if (const json &n = c.value("distortion_names", json()); n.is_array() && n.size() == d.size()) {
		names.clear();
		for (const auto &e : n)
			names.push_back(e.is_string() ? e.get<std::string>() : "?");
	}
	if (c.contains("model"))
		out << indent << "  model " << str(c, "model") << " (" << str(c, "distortion_model") << ")\n";
	if (const json &s = c.value("model_selection", json()); s.is_object()) {
		out << indent << "  model auto: " << str(s, "reason") << "\n" << indent << "   ";
		for (const json &k : s.value("candidates", json::array()))
			if (auto r = num(k, "held_out_rms"))
				out << " " << str(k, "model") << " " << fixed(*r, 3) << " px";
			else
				out << " " << str(k, "model") << " failed";
		out << " (held-out RMS)\n";
	}
	if (d.is_array()) {
		out << indent << " ";
		for (size_t i = 0; i < d.size() && i < names.size(); ++i)
			if (d[i].is_number())
				out << " " << pm(names[i].c_str(), d[i].get<double>(), 5);
		out << "\n";
	}
	renderOutliers(c, out, indent);
	if (c.contains("solver") && c["solver"].is_object())
		out << indent << "  solver: " << counters(c["solver"]) << "\n";
	if (c.contains("uncertainty"))
		out << indent << "  uncertainty: " << (c["uncertainty"].is_object() ? counters(c["uncertainty"])
										 : scalar(c["uncertainty"]))
		    << "\n";
}

void renderCamera(const json &cam, std::ostream &out)
{
	if (!cam.is_object())
		return;
	out << str(cam, "name", "?") << "  " << str(cam, "state", "?");
	const std::string msg = str(cam, "state_message");
	if (!msg.empty())
		out << " (" << msg << ")";
	out << "\n";
	if (cam.contains("source"))
		out << "  source   " << str(cam, "source") << "\n";
	if (cam.contains("pattern"))
		out << "  pattern  " << str(cam, "pattern") << "\n";
	if (!str(cam, "output").empty())
		out << "  output   " << str(cam, "output") << "\n";
	if (cam.contains("views"))
		out << "  views    " << scalar(cam["views"])
		    << (cam.value("from_disk", false) ? " (from disk: the camera has not opened in this run)" : "") << "\n";
	if (cam.contains("frames"))
		out << "  frames   " << counters(cam["frames"]) << "\n";
	if (cam.contains("source_counters") && cam["source_counters"].is_object() && !cam["source_counters"].empty())
		out << "  driver   " << counters(cam["source_counters"]) << "\n";
	if (cam.contains("decisions") && !counters(cam["decisions"]).empty())
		out << "  gate     " << counters(cam["decisions"]) << "\n";
	if (cam.contains("timing_ms"))
		out << "  timing   " << counters(cam["timing_ms"]) << " (ms)\n";
	if (cam.contains("coverage"))
		renderCoverage(cam["coverage"], out);
	renderCalibration(cam.value("calibration", json()), out);
	if (cam.contains("calibration_error") && cam["calibration_error"].is_object())
		out << "  last solve: " << str(cam["calibration_error"], "code") << ": "
		    << str(cam["calibration_error"], "message") << "\n";
	if (cam.contains("uncertainty") && cam["uncertainty"].is_object())
		out << "  uncertainty " << counters(cam["uncertainty"]) << "\n";
	if (cam.contains("guidance")) {
		const json &g = cam["guidance"];
		if (g.is_string())
			out << "  guidance: " << g.get<std::string>() << "\n";
		else if (g.is_array())
			for (const auto &line : g)
				out << "  guidance: " << scalar(line) << "\n";
		else if (g.is_object())
			out << "  guidance: " << counters(g) << "\n";
	}
	if (cam.contains("persist_error"))
		out << "  persistence: " << str(cam, "persist_error") << "\n";
}

void renderStatus(const json &reply, std::ostream &out)
{
	const json &cams = reply.value("cameras", json::array());
	bool first = true;
	for (const auto &c : cams) {
		if (!first)
			out << "\n";
		first = false;
		renderCamera(c, out);
	}
	if (cams.empty())
		out << "no cameras\n";
	if (reply.contains("daemon") && reply["daemon"].is_object()) {
		const json &d = reply["daemon"];
		out << "\ncalibd " << str(d, "version") << ", pid " << str(d, "pid") << ", up " << str(d, "uptime_s")
		    << " s, " << str(d, "clients") << " client(s)\n";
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
	} else {
		out << ev;
		for (const auto &[k, v] : e.items())
			if (k != "event" && k != "camera" && k != "v")
				out << " " << k << "=" << scalar(v);
	}
	out << std::endl;
}

} // namespace calibd
