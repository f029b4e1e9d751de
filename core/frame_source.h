#pragma once

#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <string>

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
	// Settings worth recording in the output's provenance (format, size, fps, controls).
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

// Creates the driver for a source URI ("replay:...", "v4l2:...", "libcamera:...").
// Defined in drivers/ (source_factory.cpp); returns nullptr and says why in *error.
std::unique_ptr<FrameSource> createFrameSource(const std::string &uri, std::string *error);

} // namespace calibd
