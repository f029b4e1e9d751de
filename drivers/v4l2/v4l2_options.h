#pragma once

#include <map>
#include <optional>
#include <string>

#include "v4l2_format.h"

namespace calibd {

// Everything a "v4l2:" source URI can say. Parsed from the part after the scheme:
//   /dev/video0?width=1280&height=720&fps=30&format=YUYV&focus=30&exposure=200&wb=4600
struct V4l2Options {
	// Device node. Empty when the camera is named by bus info only.
	std::string device;
	// Select the capture node whose bus info is this ("?bus=usb-0000:00:14.0-3").
	std::string busInfo;
	// How to find the camera again after a replug: by identity (bus info, card,
	// driver; scans /dev/video*) or strictly by the node path.
	bool matchIdentity = true;

	FormatRequest format;
	// mmap buffers to request (the driver may grant more); 0: defaultBufferCount()
	// of the frame rate the device runs at.
	unsigned buffers = 0;
	// Report Event::Stall when no frame came for this long (ms); the effective
	// limit is at least 5 frame periods.
	unsigned stallMs = 2000;

	// Control locks: "focus", "exposure", "wb", "gain", or any device control by
	// its normalized name ("loop_video", "white_balance_temperature").
	std::map<std::string, std::string> controls;

	// Parses the URI remainder. On failure returns nullopt and says why in *error.
	static std::optional<V4l2Options> parse(const std::string &rest, std::string *error);
};

// The buffers asked for when the URI names none: enough for kBufferedSeconds of
// frames at `fps` (so a capture thread that much late to dequeue leaves the
// driver an empty buffer), at least 4, at most 8 (a 1920x1080 YUYV buffer is
// 4 MB); 8 when the rate is unknown (fps <= 0). Measured in the emulated kernel
// guest, two 1280x720 30 fps cameras under a busy daemon: with 4 buffers its
// capture threads were at times three frames late and the driver had none
// left in two runs of three; with 8, never.
inline constexpr double kBufferedSeconds = 0.25;
unsigned defaultBufferCount(double fps);

// "Focus, Absolute" -> "focus_absolute": how control names are matched.
std::string normalizeControlName(const std::string &name);

} // namespace calibd
