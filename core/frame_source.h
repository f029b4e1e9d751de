#pragma once

#include <algorithm>
#include <array>
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <string>
#include <string_view>

#include "frame.h"

namespace calibd {

// What stays the same about a camera when it is unplugged and plugged back
// (it may come back as another /dev/videoN).
struct SourceIdentity {
	std::string driver;        // "v4l2:uvcvideo", "libcamera", "replay"
	std::string card;          // human name
	std::string busInfo;       // "usb-0000:00:14.0-3", "platform:vivid-000"
	std::string vendorProduct; // "046d:0825" where known
	std::string serial;        // where known

	// A stable, file-name-safe key built from the fields above (for the state directory).
	std::string key() const;
	bool sameCamera(const SourceIdentity &o) const;
};

// The keys of FrameSource::provenance(): one set for every driver, each
// leaving out what it does not know. The camera's identity (driver, card, bus,
// vendor:product, serial) is not among them: whoever records provenance takes
// it from identity(). The output's provenance has each as `source_<key>`.
namespace provenance_key {
inline constexpr const char *kDevice = "device";    // what was opened: /dev/videoN, a libcamera id, a replay path
inline constexpr const char *kFormat = "format";    // pixel format delivered (YUYV, MJPG, NV12, ...)
inline constexpr const char *kWidth = "width";      // pixels
inline constexpr const char *kHeight = "height";    // pixels
inline constexpr const char *kFps = "fps";          // frame rate asked of the device or of the replay ("unpaced")
inline constexpr const char *kLoop = "loop";        // "1" when a replay starts over at its end
inline constexpr const char *kRealtime = "realtime"; // "1" when a replay is paced in real time
inline constexpr const char *kFiles = "files";      // image files in a replayed directory
inline constexpr const char *kFramesDelivered = "frames_delivered";
inline constexpr const char *kSkippedUnreadable = "skipped_unreadable"; // replay files that did not decode
inline constexpr const char *kSkippedSize = "skipped_size"; // replay files of another image size
inline constexpr const char *kLibraryVersion = "library_version"; // the camera stack's version (libcamera)
// A device control's value when capture started: kControlPrefix + its name.
inline constexpr std::string_view kControlPrefix = "control_";

inline constexpr std::array<std::string_view, 12> kAll = {
	kDevice, kFormat, kWidth, kHeight, kFps, kLoop, kRealtime, kFiles, kFramesDelivered, kSkippedUnreadable,
	kSkippedSize, kLibraryVersion,
};

// True for a key of the list above or a control.
inline bool isKnown(std::string_view key)
{
	return std::find(kAll.begin(), kAll.end(), key) != kAll.end() ||
	       (key.size() > kControlPrefix.size() && key.substr(0, kControlPrefix.size()) == kControlPrefix);
}
} // namespace provenance_key

// The seam every driver implements. Life cycle: open() -> start() -> stop() -> close(),
// start/stop may repeat. Methods return 0 or -errno; the message is in lastError().
//
// Frames are delivered on the driver's own thread through the FrameCallback; the
// callback must not block for long (the pipeline copies into a latest-frame slot).
// When the source is not live (replay of stills, or a video file replayed as fast
// as possible) the callback may block: that is the back-pressure that makes an
// offline run see every frame.
class FrameSource {
public:
	enum class Event {
		EndOfStream,   // a finite source is done (replay)
		Disconnected,  // the device went away (ENODEV, POLLHUP, camera removed)
		Error,         // something else; message says what
		Stall,         // no frame for longer than expected; still open
	};
	using FrameCallback = std::function<void(const Frame &)>;
	using EventCallback = std::function<void(Event, const std::string &message)>;

	FrameSource() = default;
	FrameSource(const FrameSource &) = delete;
	FrameSource &operator=(const FrameSource &) = delete;
	virtual ~FrameSource() = default;

	virtual int open() = 0;
	virtual int start(FrameCallback onFrame, EventCallback onEvent) = 0;
	virtual void stop() = 0;
	virtual void close() = 0;

	virtual SourceIdentity identity() const = 0;
	// True when consecutive frames are consecutive in time (a camera, a paced
	// replay), so corner motion between them means the board moved.
	virtual bool isVideo() const = 0;
	// True when the source drops nothing and waits for the consumer (offline replay).
	virtual bool isLossless() const { return false; }
	virtual std::string describe() const = 0;
	// Settings worth recording in the output's provenance (format, size, fps,
	// controls), under the keys of provenance_key only.
	virtual std::map<std::string, std::string> provenance() const { return {}; }
	// The driver's own counters of this capture session (frames it delivered,
	// dropped, could not decode...), by name; safe to call from any thread
	// while capturing. In `calibctl status` as "source_counters".
	virtual std::map<std::string, uint64_t> counters() const { return {}; }
	// Device control locks from the configuration (name -> value, e.g. "focus",
	// "exposure", "wb"); drivers without controls ignore them.
	virtual void setControls(const std::map<std::string, std::string> &controls) { (void)controls; }

	const std::string &lastError() const { return lastError_; }

protected:
	std::string lastError_;
};

} // namespace calibd
