// The daemon's rigs: the `rig` command (status, views, discard, save, reset,
// report of one rig) and the rigs in `status`. The rigs themselves are RigSession's.
#include <algorithm>
#include <cerrno>

#include "component_log.h"
#include "control_replies.h"
#include "daemon.h"
#include "protocol_payloads.h"

namespace calibd {

namespace {

namespace code = protocol::code;

} // namespace

Daemon::Outcome Daemon::cmdRig(const Call &call)
{
	const protocol::Request &req = call.req;
	const auto name = req.body.find("rig");
	if (name == req.body.end() || !name->is_string())
		return replyError(code::kBadRequest, "rig needs \"rig\": the name of a rig (see `status`)");
	const auto action = req.body.find("action");
	if (action != req.body.end() && !action->is_string())
		return replyError(code::kBadRequest, "\"action\" must be one of status, views, discard, save, reset, check, report");
	for (Rig &r : rigs_)
		if (r.config.rig.name == name->get_ref<const std::string &>()) {
			if (action != req.body.end() && action->get<std::string>() == "check")
				return rigCheck(call, r);
			if (action != req.body.end() && action->get<std::string>() == "report")
				return deferPicture(call, [s = r.session] { return s->reportPng(); },
						    "nothing to report yet: the rig has no joint solve");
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
		return replyOk({ { "rig", protocol::toJson(rigStatusOf(s)) } });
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
		std::string path, written, error;
		Outcome bad;
		if (!pathArgument(req.body, &path, &bad))
			return bad;
		const int ret = s.save(path, &written, &error);
		if (ret == -ENODATA || ret == -EINVAL)
			return replyError(code::kNotReady, error);
		if (ret < 0)
			return replyError(code::kIoError, error);
		logs::daemon().info("rig '{}': written to {}", s.config().name, written);
		return replyOk({ { "written", written } });
	}
	return replyError(code::kBadRequest,
			"unknown rig action '" + action.substr(0, 32) + "' (status, views, discard, save, reset, check, report)");
}

nlohmann::json Daemon::rigsStatus() const
{
	nlohmann::json out = nlohmann::json::array();
	for (const Rig &r : rigs_)
		out.push_back(protocol::toJson(rigStatusOf(*r.session)));
	return out;
}

RigStatus Daemon::rigStatusOf(const RigSession &r) const
{
	RigStatus s = r.status();
	rigHub_->addCameraStates(&s);
	return s;
}

Pipeline::EventSink Daemon::cameraSink(const std::string &name)
{
	std::vector<std::shared_ptr<RigSession>> rigsOfCamera;
	for (const Rig &r : rigs_) {
		const auto &names = r.config.rig.cameras;
		if (std::find(names.begin(), names.end(), name) != names.end())
			rigsOfCamera.push_back(r.session);
	}
	// On the pipeline's thread, after its state changed (the supervisor's
	// thread, before it goes on: the rig's status has this state, not a later one).
	return [this, name, rigsOfCamera, hub = rigHub_](const PipelineEvent &e) {
		post(Message{ 0, protocol::toJson(e, name), nullptr });
		if (!std::holds_alternative<events::StateChanged>(e))
			return;
		for (const auto &rig : rigsOfCamera) {
			RigStatus s = rig->status();
			hub->addCameraStates(&s);
			post(Message{ 0, protocol::rigEvent(s, rig->config().cameras.front()), nullptr });
		}
	};
}

} // namespace calibd
