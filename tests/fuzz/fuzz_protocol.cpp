// The control-protocol request parser on arbitrary lines.
#include <cstdint>
#include <string_view>

#include "protocol.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
	namespace protocol = calibd::protocol;
	protocol::Request req;
	nlohmann::json reply;
	const bool ok = protocol::parseRequest(std::string_view(reinterpret_cast<const char *>(data), size), &req, &reply);
	if (!ok) {
		// A refused line always gets a well-formed error reply, on one line.
		if (!reply.is_object() || reply.value("ok", true) || !reply.contains("error") || reply.value("v", 0) != 1)
			__builtin_trap();
		const std::string line = protocol::encodeLine(reply);
		if (line.find('\n') != line.size() - 1)
			__builtin_trap();
		return 0;
	}
	// An accepted request names a command of the table, the one it was parsed as.
	const protocol::CommandSpec *spec = protocol::findCommand(req.cmd);
	if (!spec || spec->command != req.command || &protocol::commandSpec(req.command) != spec)
		__builtin_trap();
	if (!req.body.is_object() || !(req.id.is_null() || req.id.is_primitive()))
		__builtin_trap();
	return 0;
}
