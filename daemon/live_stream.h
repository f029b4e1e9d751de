#pragma once

#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include "pipeline.h"

namespace calibd {

// The live picture of every camera as JPEG, for the web page: one thread that
// takes each camera's newest processed frame (Pipeline::liveImage: downscaled,
// with the detection drawn), encodes it once with libjpeg-turbo and shares the
// encoded frame with every client that streams it. It works only while someone
// watches (a camera nobody asked for in `idleAfter` is left alone), at most `fps`
// frames a second, and only when the pipeline has processed a new frame.
//
// One lock, held only to swap frames and count demand: encoding, the pipeline's
// calls and the clients' socket writes all happen outside it, so a slow client
// holds nothing the encoder or a pipeline needs.
class LiveStream {
public:
	struct Options {
		int fps = 5;         // encoded frames per second and camera, at most
		int maxWidth = 640;  // the picture is downscaled to this width (px)
		int quality = 80;    // JPEG quality, 1..100
		// A camera whose picture nobody asked for this long is no longer encoded.
		std::chrono::milliseconds idleAfter{ 3000 };
		// How often the thread looks for new frames (bounds the added latency).
		std::chrono::milliseconds poll{ 15 };
	};
	struct Frame {
		uint64_t sequence = 0;    // the pipeline's frame sequence number
		int64_t timestampNs = 0;  // its capture time, CLOCK_MONOTONIC
		int64_t encodedNs = 0;    // when it was encoded, CLOCK_MONOTONIC
		int width = 0;
		int height = 0;
		std::string jpeg;
	};
	using FramePtr = std::shared_ptr<const Frame>;

	explicit LiveStream(Options options);
	LiveStream(const LiveStream &) = delete;
	LiveStream &operator=(const LiveStream &) = delete;
	~LiveStream(); // stop()

	// The cameras that can be streamed (the daemon's loop calls this on start and reload).
	void setCameras(const std::vector<std::pair<std::string, std::shared_ptr<Pipeline>>> &cameras);
	bool hasCamera(const std::string &name) const; // false once stopped
	// Waits up to `timeout` for a frame of `camera` other than sequence `after`
	// (0: any frame). nullptr on timeout, for an unknown camera, or once stopped.
	FramePtr next(const std::string &camera, uint64_t after, std::chrono::milliseconds timeout);
	// Wakes every waiting client (next() returns nullptr from then on) and joins the thread.
	void stop();

	uint64_t encodedFrames() const; // frames encoded so far, all cameras

private:
	struct Slot {
		std::shared_ptr<Pipeline> pipeline;
		FramePtr frame;
		std::chrono::steady_clock::time_point wanted;   // last time a client asked
		std::chrono::steady_clock::time_point encoded;  // last encode
		uint64_t processedHint = UINT64_MAX;            // frames.processed at the last look
	};
	struct Work {
		std::string name;
		std::shared_ptr<Pipeline> pipeline;
		uint64_t sequence = 0;
	};

	void run();
	std::vector<Work> due(std::chrono::steady_clock::time_point now);
	FramePtr encode(const Pipeline &pipeline, uint64_t lastSequence);

	const Options options_;
	mutable std::mutex mutex_;
	std::condition_variable changed_;
	std::map<std::string, Slot> slots_;
	bool stopping_ = false;
	uint64_t encodedFrames_ = 0;
	void *jpeg_ = nullptr; // tjhandle, used by the thread only
	std::thread thread_;
};

} // namespace calibd
