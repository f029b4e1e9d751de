// The daemon's config parser on arbitrary text: an error names file and line, never a crash.
#include <cstdint>
#include <string>

#include "config.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
	calibd::DaemonConfig config;
	std::string error;
	int rc = calibd::parseConfig(std::string(reinterpret_cast<const char *>(data), size), "fuzz.yaml", &config,
				     &error);
	if (rc < 0 && error.find("fuzz.yaml") == std::string::npos)
		__builtin_trap(); // every config error names the file
	return 0;
}
