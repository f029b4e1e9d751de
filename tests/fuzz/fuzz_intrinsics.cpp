// The intrinsics YAML reader (both layouts) on arbitrary text.
#include <cstdint>
#include <string>

#include "intrinsics_io.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
	std::string error;
	auto calib = calibd::parseIntrinsics(std::string(reinterpret_cast<const char *>(data), size), &error);
	if (!calib && error.empty())
		__builtin_trap(); // a refusal must say why
	return 0;
}
