#pragma once

#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "frame.h"

namespace calibd {

// FourCC helpers (no dependency on linux/videodev2.h so the logic is testable anywhere).
constexpr uint32_t makeFourcc(char a, char b, char c, char d)
{
	return static_cast<uint32_t>(static_cast<uint8_t>(a)) |
	       (static_cast<uint32_t>(static_cast<uint8_t>(b)) << 8) |
	       (static_cast<uint32_t>(static_cast<uint8_t>(c)) << 16) |
	       (static_cast<uint32_t>(static_cast<uint8_t>(d)) << 24);
}
constexpr uint32_t kFourccGrey = makeFourcc('G', 'R', 'E', 'Y');
constexpr uint32_t kFourccYuyv = makeFourcc('Y', 'U', 'Y', 'V');
constexpr uint32_t kFourccNv12 = makeFourcc('N', 'V', '1', '2');
constexpr uint32_t kFourccMjpeg = makeFourcc('M', 'J', 'P', 'G');
constexpr uint32_t kFourccJpeg = makeFourcc('J', 'P', 'E', 'G');

std::string fourccToString(uint32_t fourcc);
// Accepts "YUYV", "GREY"/"GRAY", "NV12", "MJPG"/"MJPEG"/"JPEG" (case-insensitive); 0 when unknown.
uint32_t fourccFromString(const std::string &name);
// The formats this driver converts to grey, and the PixelFormat they are reported as.
bool isSupportedFourcc(uint32_t fourcc);
std::optional<PixelFormat> pixelFormatFor(uint32_t fourcc);

// What a device offers for one pixel format, as ENUM_FMT / ENUM_FRAMESIZES /
// ENUM_FRAMEINTERVALS report it.
struct FrameSizeDesc {
	// Discrete size: min == max. Stepwise/continuous: a range with steps.
	uint32_t minWidth = 0, maxWidth = 0, stepWidth = 1;
	uint32_t minHeight = 0, maxHeight = 0, stepHeight = 1;
	std::vector<double> fps; // discrete rates offered at this size (empty: unknown)

	bool isDiscrete() const { return minWidth == maxWidth && minHeight == maxHeight; }
	bool contains(uint32_t w, uint32_t h) const;
};

struct FormatDesc {
	uint32_t fourcc = 0;
	std::string description;
	std::vector<FrameSizeDesc> sizes; // empty: the device did not enumerate sizes
};

// What the user asked for; 0 means "any".
struct FormatRequest {
	uint32_t width = 0;
	uint32_t height = 0;
	double fps = 0.0;
	uint32_t fourcc = 0;
};

struct FormatChoice {
	uint32_t fourcc = 0;
	uint32_t width = 0;
	uint32_t height = 0;
	double fps = 0.0; // 0: leave the device's rate alone
};

// Picks a format. With an explicit format, size or rate the device must offer exactly
// that (else nullopt and *error says what was asked and what the device offers).
// Without them: GREY, then YUYV, then NV12, then MJPEG, at the largest size (within
// the request's width/height bounds when only one of them is given), at the highest
// rate offered. `currentWidth/Height` is the device's current size, used when a format
// enumerates no sizes.
std::optional<FormatChoice> selectFormat(const std::vector<FormatDesc> &offered, const FormatRequest &req,
					 std::string *error, uint32_t currentWidth = 0,
					 uint32_t currentHeight = 0);

// One line listing formats and sizes ("YUYV: 640x480@30,1280x720@30; NV12: ...").
std::string describeOffered(const std::vector<FormatDesc> &offered);

// Y of packed YUYV into a dense grey buffer (dst stride = width). The source
// must hold height rows of srcStride bytes (srcStride >= 2*width).
void yuyvToGrey(const uint8_t *src, size_t srcStride, uint32_t width, uint32_t height, uint8_t *dst);

// Bytes a frame of this format needs at minimum (0 for compressed formats).
size_t minimumFrameBytes(uint32_t fourcc, uint32_t bytesPerLine, uint32_t height);

} // namespace calibd
