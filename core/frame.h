#pragma once

#include <cstdint>
#include <string>

#include <opencv2/core/mat.hpp>

namespace calibd {

enum class PixelFormat { Grey, YUYV, NV12, MJPEG, BGR888, RGB888 };

const char *pixelFormatName(PixelFormat f);

// CLOCK_MONOTONIC now, ns: the clock of Frame::timestampNs (and of V4L2's
// buffer timestamps).
int64_t monotonicNs();

// One captured frame as the capture side hands it over. `grey` is a *borrowed*
// 8-bit single-channel view that is valid only during the callback that
// delivers the frame; a stage that keeps it longer copies it.
struct Frame {
	uint64_t sequence = 0;      // driver's sequence number, increasing
	int64_t timestampNs = 0;    // CLOCK_MONOTONIC
	PixelFormat format = PixelFormat::Grey; // format the device delivered
	cv::Mat grey;               // CV_8UC1, borrowed
	std::string name;           // source frame name: file name for replay, "seq:N" for live
};

} // namespace calibd
