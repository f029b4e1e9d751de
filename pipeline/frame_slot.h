#pragma once

#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <functional>
#include <mutex>
#include <string>

#include <opencv2/core/mat.hpp>

#include "frame.h"

namespace calibd {

// The latest-frame slot between a driver's capture thread and the detection
// worker. put() never blocks a live source: a frame that arrives while the
// previous one still waits replaces it and is counted as skipped. A lossless
// source (offline replay) waits instead (back-pressure), so every frame is seen.
// One lock; put() copies into a buffer reused once the size is known.
// The worker's thread may be one of a pool's (DetectionPool): the ready hook tells
// it when there is something to take, and since when it has waited.
class FrameSlot {
public:
	using Clock = std::chrono::steady_clock;
	// Called under the slot's lock when a frame starts to wait (a frame replacing
	// a waiting one keeps that one's time), when the source has ended and the
	// end has yet to be taken, and after a frame is taken while the end waits.
	// Must not block nor call back into the slot.
	using ReadyHook = std::function<void(Clock::time_point since)>;

	// What the worker takes with a frame: the source's kind as it was when the
	// frame was delivered (a reconnect may change it meanwhile).
	struct FrameContext {
		uint64_t sequence = 0;
		int64_t timestampNs = 0;
		bool isVideo = false;
		bool isLossless = false;
		bool newSource = false; // first frame taken since beginSource()
	};
	enum class Take {
		Frame,   // *image, *name and *ctx hold the frame
		Drained, // the source ended and every frame has been taken (reported once)
		Stopped, // stop() was called
		Idle,    // nothing within the timeout
	};
	struct Counts {
		uint64_t delivered = 0; // frames the source handed over
		uint64_t skipped = 0;   // replaced before the worker took them
	};

	FrameSlot() = default;
	FrameSlot(const FrameSlot &) = delete;
	FrameSlot &operator=(const FrameSlot &) = delete;

	// Set before the source delivers (start-up); nullptr for none.
	void setReadyHook(ReadyHook hook);
	// A new source is about to deliver: its kind, and the end of the previous one forgotten.
	void beginSource(bool isVideo, bool isLossless);
	void put(const Frame &f);        // the driver's thread
	void endOfStream();              // the source is done delivering
	void stop();                     // wakes and releases everyone, for good

	// The worker's wait (0: none, as a pool's step takes). Swaps the frame's buffer with *image (buffers are reused).
	Take take(std::chrono::milliseconds timeout, cv::Mat *image, std::string *name, FrameContext *ctx);

	Counts counts() const;
	// True when a frame has waited longer than `limit` (it, or the frames that replaced it).
	bool workerStuck(Clock::time_point now, Clock::duration limit) const;

private:
	mutable std::mutex mutex_;
	std::condition_variable cv_;
	cv::Mat image_;
	std::string name_;
	uint64_t sequence_ = 0;
	int64_t timestampNs_ = 0;
	bool full_ = false;
	bool stopping_ = false;
	bool ended_ = false;
	bool drained_ = false;
	bool isVideo_ = false;
	bool isLossless_ = false;
	bool newSource_ = false;
	Counts counts_;
	Clock::time_point waitingSince_{}; // while full_: since when a frame has waited
	ReadyHook ready_;
};

} // namespace calibd
