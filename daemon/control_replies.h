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

} // namespace calibd
