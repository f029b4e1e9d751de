// The daemon's rigs: the `rig` command (status, views, discard, save, reset of
// one rig) and the rigs in `status`. The rigs themselves are RigSession's.
#include <cerrno>
#include <filesystem>

#include "component_log.h"
#include "control_replies.h"
#include "daemon.h"
#include "protocol_payloads.h"
#include "rig_check.h"

namespace calibd {

namespace {

namespace code = protocol::code;

// The request's optional "path": false when given but not absolute.
bool optionalPath(const protocol::Request &req, std::string *path)
{
	const auto p = req.body.find("path");
	if (p == req.body.end() || p->is_null())
		return true;
	if (!p->is_string() || p->get<std::string>().empty() || p->get<std::string>()[0] != '/')
		return false;
	*path = p->get<std::string>();
	return true;
}

} // namespace

Daemon::Outcome Daemon::cmdRig(const Call &call)
{
	const protocol::Request &req = call.req;
	const auto name = req.body.find("rig");
	if (name == req.body.end() || !name->is_string())
		return replyError(code::kBadRequest, "rig needs \"rig\": the name of a rig (see `status`)");
	const auto action = req.body.find("action");
	if (action != req.body.end() && !action->is_string())
		return replyError(code::kBadRequest, "\"action\" must be one of status, views, discard, save, reset, check");
	for (Rig &r : rigs_)
		if (r.config.rig.name == name->get_ref<const std::string &>()) {
			if (action != req.body.end() && action->get<std::string>() == "check")
				return rigCheck(call, r);
			return rigAction(r, action == req.body.end() ? "status" : action->get<std::string>(), req);
		}
	std::string names;
	for (const Rig &r : rigs_)
		names += (names.empty() ? "" : ", ") + r.config.rig.name;
	return replyError(code::kUnknownRig, "no rig named '" + name->get<std::string>().substr(0, 64) + "'" +
						   (names.empty() ? " (no rigs are configured)" : " (" + names + ")"));
}

Daemon::Outcome Daemon::rigAction(Rig &rig, const std::string &action, const protocol::Request &req)
{
	RigSession &s = *rig.session;
	if (action == "status")
		return replyOk({ { "rig", protocol::toJson(s.status()) } });
	if (action == "views") {
		const auto corners = req.body.find("corners");
		const bool with = corners != req.body.end() && corners->is_boolean() && corners->get<bool>();
		return replyOk({ { "instants", protocol::toJson(s.instants(), s.config().cameras, with) } });
	}
	if (action == "reset") {
		s.reset();
		return replyOk({});
	}
	if (action == "discard") {
		const auto id = req.body.find("instant");
		if (id == req.body.end() || !id->is_number_unsigned())
			return replyError(code::kBadRequest, "discard needs \"instant\": the id of an instant (see views)");
		if (!s.discard(id->get<uint64_t>()))
			return replyError(code::kBadRequest, "rig '" + s.config().name + "' has no instant " +
								   std::to_string(id->get<uint64_t>()));
		return replyOk({ { "discarded", id->get<uint64_t>() } });
	}
	if (action == "save") {
		std::string path;
		if (!optionalPath(req, &path))
			return replyError(code::kBadRequest, "\"path\" must be an absolute path");
		std::string written, error;
		const int ret = s.save(path, &written, &error);
		if (ret == -ENODATA || ret == -EINVAL)
			return replyError(code::kNotReady, error);
		if (ret < 0)
			return replyError(code::kIoError, error);
		logs::daemon().info("rig '{}': written to {}", s.config().name, written);
		return replyOk({ { "written", written } });
	}
	return replyError(code::kBadRequest,
			"unknown rig action '" + action.substr(0, 32) + "' (status, views, discard, save, reset, check)");
}

namespace {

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

// `rig NAME check [PATH]`: on a worker, as the camera's check (the camchain
// read and the solves off the loop); PATH defaults to the camchain beside the
// rig's output.
Daemon::Outcome Daemon::rigCheck(const Call &call, Rig &rig)
{
	const protocol::Request &req = call.req;
	std::string path;
	if (!optionalPath(req, &path))
		return replyError(code::kBadRequest, "\"path\" must be an absolute path");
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

nlohmann::json Daemon::rigsStatus() const
{
	nlohmann::json out = nlohmann::json::array();
	for (const Rig &r : rigs_)
		out.push_back(protocol::toJson(r.session->status()));
	return out;
}

} // namespace calibd
