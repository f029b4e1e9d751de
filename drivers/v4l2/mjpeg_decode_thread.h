#pragma once

#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "frame_source.h"
#include "mjpeg_decoder.h"

namespace calibd {

// MJPEG decoding off the V4L2 capture thread.
//
// A 720p JPEG takes longer to decode than the capture thread may keep a V4L2
// buffer (see bench_capture), so the capture thread only copies the compressed
// bytes (push()) and queues its buffer again at once; this class's thread
// decodes the newest copy to grey and calls the frame callback with it, under the
// same borrowed-view contract as the other formats (the view lives until the
// callback returns).
//
// Three buffers, allocated by start(), rotate by pointer swaps under the mutex:
// the capture thread fills its own, then swaps it with the pending one; the
// decode thread swaps the pending one with the one it decodes from. Nothing is
// copied, allocated or decoded while the mutex is held, so push() never waits
// for a decode. A pending frame that a newer one replaces before the decode
// thread took it is counted in Stats::replaced: a deliberate skip to stay on the
// newest frame, not a frame the driver dropped.
class MjpegDecodeThread {
public:
	struct Stats {
		uint64_t delivered = 0;     // decoded and passed to the callback
		uint64_t corrupt = 0;       // did not decode (or larger than a slot); skipped
		uint64_t replaced = 0;      // overwritten by a newer frame before it was decoded
		uint64_t decoded = 0;       // frames the two figures below cover (delivered + corrupt)
		uint64_t decodeNsTotal = 0; // decode and callback, per frame taken
		uint64_t decodeNsMax = 0;
	};

	MjpegDecodeThread() = default;
	MjpegDecodeThread(const MjpegDecodeThread &) = delete;
	MjpegDecodeThread &operator=(const MjpegDecodeThread &) = delete;
	~MjpegDecodeThread();

	// Allocates three slots of `capacity` bytes (the largest compressed frame:
	// the V4L2 buffer size) and the width x height grey target, resets the stats
	// and starts the thread. `label` names the stream in log messages.
	// Returns 0, -EBUSY when already started, -EINVAL for a zero size.
	int start(uint32_t width, uint32_t height, size_t capacity, FrameSource::FrameCallback onFrame,
		  std::string label);
	// Wakes the decode thread and joins it; a frame still pending is dropped. A
	// callback in progress finishes first. Does nothing when not started.
	void stop();

	// Capture side, between start() and stop(), from one thread: copies the
	// compressed frame into the free slot and hands it over.
	void push(const uint8_t *data, size_t size, uint64_t sequence, int64_t timestampNs);

	// Counters since start(); callable from any thread, kept after stop().
	Stats stats() const;

private:
	struct Slot {
		std::vector<uint8_t> bytes; // capacity, allocated once by start()
		size_t size = 0;            // bytes of this frame
		uint64_t sequence = 0;
		int64_t timestampNs = 0;
	};

	void run();
	void decode(const Slot &slot);

	Slot slots_[3];
	Slot *back_ = &slots_[0];    // capture thread's, filled outside the mutex
	Slot *pending_ = &slots_[1]; // guarded by mutex_
	Slot *front_ = &slots_[2];   // decode thread's, read outside the mutex

	std::mutex mutex_;
	std::condition_variable wake_;
	bool pendingFull_ = false; // guarded by mutex_
	bool stopping_ = false;    // guarded by mutex_

	// Decode thread only.
	MjpegDecoder decoder_;
	std::vector<uint8_t> grey_;
	Frame frame_;
	uint32_t width_ = 0, height_ = 0;
	FrameSource::FrameCallback onFrame_;
	std::string label_;

	std::thread thread_;
	std::atomic<uint64_t> delivered_{ 0 }, corrupt_{ 0 }, replaced_{ 0 };
	std::atomic<uint64_t> decoded_{ 0 }, decodeNsTotal_{ 0 }, decodeNsMax_{ 0 };
};

} // namespace calibd
