#include "frame.h"

#include <time.h>

namespace calibd {

const char *pixelFormatName(PixelFormat f)
{
	switch (f) {
	case PixelFormat::Grey:
		return "GREY";
	case PixelFormat::YUYV:
		return "YUYV";
	case PixelFormat::NV12:
		return "NV12";
	case PixelFormat::MJPEG:
		return "MJPEG";
	case PixelFormat::BGR888:
		return "BGR888";
	case PixelFormat::RGB888:
		return "RGB888";
	}
	return "unknown";
}

int64_t monotonicNs()
{
	timespec ts{};
	clock_gettime(CLOCK_MONOTONIC, &ts);
	return static_cast<int64_t>(ts.tv_sec) * 1000000000 + ts.tv_nsec;
}

} // namespace calibd
