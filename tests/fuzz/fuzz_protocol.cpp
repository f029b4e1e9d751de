// The control-protocol request parser on arbitrary lines.
#include <cstdint>
#include <string_view>

#include "protocol.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
	calibd::protocol::Request req;
	nlohmann::json reply;
	const bool ok = calibd::protocol::parseRequest(std::string_view(reinterpret_cast<const char *>(data), size),
						       &req, &reply);
	if (!ok) {
		// A refused line always gets a well-formed error reply.
		if (!reply.is_object() || reply.value("ok", true) || !reply.contains("error") || reply.value("v", 0) != 1)
			__builtin_trap();
		(void)reply.dump();
	}
	return 0;
}
