// The view-journal reader on arbitrary bytes: never crashes, never throws.
#include <cstdint>
#include <string_view>

#include "view_journal.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
	calibd::ViewJournal::LoadReport report;
	auto views = calibd::ViewJournal::replay(std::string_view(reinterpret_cast<const char *>(data), size), &report);
	for (const auto &v : views)
		if (v.corners.size() > (1u << 20))
			__builtin_trap();
	return 0;
}
