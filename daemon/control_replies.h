#pragma once

// A control request's reply as the daemon's handlers return it.
#include <string>

#include <nlohmann/json.hpp>

#include "control_server.h"
#include "protocol.h"

namespace calibd {

inline ControlServer::Outcome replyOk(nlohmann::json extra = nlohmann::json::object())
{
	nlohmann::json r = protocol::okReply();
	r.update(extra);
	ControlServer::Outcome out;
	out.reply = std::move(r);
	return out;
}

inline ControlServer::Outcome replyError(const char *code, const std::string &message)
{
	ControlServer::Outcome out;
	out.reply = protocol::errorReply(code, message);
	return out;
}

// An optional absolute "path" argument (at most 4096 bytes). Returns false,
// with the reply in *bad, when it is given but malformed.
inline bool pathArgument(const nlohmann::json &body, std::string *path, ControlServer::Outcome *bad)
{
	const auto p = body.find("path");
	if (p == body.end() || p->is_null())
		return true;
	if (!p->is_string() || p->get_ref<const std::string &>().empty() || p->get_ref<const std::string &>()[0] != '/' ||
	    p->get_ref<const std::string &>().size() > 4096) {
		*bad = replyError(protocol::code::kBadRequest, "\"path\" must be an absolute path");
		return false;
	}
	*path = p->get<std::string>();
	return true;
}

} // namespace calibd
