#include "detection.h"

namespace calibd {

const char *detectionFailureName(Detection::Failure f)
{
	switch (f) {
	case Detection::Failure::None:
		return "none";
	case Detection::Failure::NoBoard:
		return "no-board";
	case Detection::Failure::Partial:
		return "partial";
	case Detection::Failure::Timeout:
		return "timeout";
	case Detection::Failure::OffGrid:
		return "off-grid";
	}
	return "unknown";
}

} // namespace calibd
