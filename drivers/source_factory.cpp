#include "source_factory.h"

#include "replay_source.h"
#ifdef CALIBD_HAVE_V4L2
#include "v4l2_source.h"
#endif
#ifdef CALIBD_HAVE_LIBCAMERA
#include "libcamera_source.h"
#endif

namespace calibd {

std::unique_ptr<FrameSource> createFrameSource(const std::string &uri, std::string *error)
{
	const auto colon = uri.find(':');
	const std::string scheme = colon == std::string::npos ? "" : uri.substr(0, colon);
	const std::string rest = colon == std::string::npos ? uri : uri.substr(colon + 1);

	if (scheme == "replay")
		return ReplaySource::create(rest, error);
#ifdef CALIBD_HAVE_V4L2
	if (scheme == "v4l2")
		return V4l2Source::create(rest, error);
#endif
#ifdef CALIBD_HAVE_LIBCAMERA
	if (scheme == "libcamera")
		return LibcameraSource::create(rest, error);
#endif
	if (error) {
		std::string known = "replay";
#ifdef CALIBD_HAVE_V4L2
		known += ", v4l2";
#endif
#ifdef CALIBD_HAVE_LIBCAMERA
		known += ", libcamera";
#endif
		*error = "source '" + uri + "': unknown or unsupported scheme '" + scheme +
			 "' (this build supports: " + known + ")";
	}
	return nullptr;
}

} // namespace calibd
