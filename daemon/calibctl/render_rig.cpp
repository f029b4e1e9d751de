// calibctl's renderings of a rig (`calibctl --rig NAME status|views`, the rig
// event, the rigs in `status`).
#include <iomanip>
#include <sstream>

#include "render.h"

namespace calibd {

namespace {

using json = nlohmann::json;

std::string text(const json &j, const char *key, const std::string &dflt = "-")
{
	if (!j.is_object() || !j.contains(key) || j[key].is_null())
		return dflt;
	return j[key].is_string() ? j[key].get<std::string>() : j[key].dump();
}

std::string fixed(const json &j, const char *key, int prec)
{
	if (!j.is_object() || !j.contains(key) || !j[key].is_number())
		return "-";
	std::ostringstream s;
	s << std::fixed << std::setprecision(prec) << j[key].get<double>();
	return s.str();
}

} // namespace

void renderRig(const json &rig, std::ostream &out)
{
	out << "rig " << text(rig, "name") << ": " << text(rig, "state") << ", " << text(rig, "instants", "0")
	    << " instant(s)";
	if (rig.contains("rms") && rig["rms"].is_number())
		out << ", RMS " << fixed(rig, "rms", 3) << " px, worst pose uncertainty " << fixed(rig, "worst_sigma_px", 3)
		    << " px (target " << fixed(rig, "target_px", 2) << ") at " << fixed(rig, "distance_m", 2) << " m";
	out << "\n";
	if (!text(rig, "message", "").empty())
		out << "  " << text(rig, "message") << "\n";
	if (!text(rig, "attention", "").empty())
		out << "  waiting for a camera: " << text(rig, "attention") << "\n";
	const json cams = rig.value("cameras", json::array());
	for (const auto &c : cams) {
		out << "  " << std::left << std::setw(12) << text(c, "name");
		if (const std::string state = text(c, "camera_state", ""); !state.empty() && state != "capturing")
			out << " [" << state << "]";
		out << " offered " << text(c, "offered", "0") << ", unpaired " << text(c, "unpaired", "0");
		if (c.value("posed", false) == true && c.contains("rt_cam_ref")) {
			const json t = c["rt_cam_ref"].value("t", json::array());
			out << ", t [";
			for (size_t i = 0; i < t.size(); ++i)
				out << (i ? " " : "") << (t[i].is_number() ? fixed(json{ { "v", t[i] } }, "v", 4) : "-");
			out << "] m, sigma " << fixed(c, "sigma_rotation_deg", 4) << " deg / "
			    << fixed(c, "sigma_translation_mm", 3) << " mm (" << fixed(c, "projection_sigma_px", 3)
			    << " px), RMS " << fixed(c, "rms", 3) << " px";
		}
		out << "\n";
	}
	if (!text(rig, "guidance", "").empty())
		out << "  next: " << text(rig, "guidance") << "\n";
	if (!text(rig, "saved", "").empty())
		out << "  saved to " << text(rig, "saved") << "\n";
	if (!text(rig, "persist_error", "").empty())
		out << "  journal: " << text(rig, "persist_error") << "\n";
}

void renderRigReply(const json &reply, std::ostream &out)
{
	if (reply.contains("rig"))
		renderRig(reply["rig"], out);
	if (reply.contains("instants")) {
		out << std::left << std::setw(6) << "id" << "views\n";
		for (const auto &in : reply["instants"]) {
			out << std::left << std::setw(6) << text(in, "id");
			for (const auto &v : in.value("views", json::array()))
				out << text(v, "camera") << ":" << text(v, "frame") << " (" << text(v, "corners") << ")  ";
			out << "\n";
		}
	}
	for (const char *k : { "discarded", "written" })
		if (reply.contains(k))
			out << k << ": " << text(reply, k) << "\n";
}

} // namespace calibd
