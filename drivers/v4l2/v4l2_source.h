#pragma once

#include <atomic>
#include <cstdint>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "buffer_accounting.h"
#include "frame_source.h"
#include "mjpeg_decode_thread.h"
#include "unique_fd.h"
#include "v4l2_device.h"
#include "v4l2_options.h"

namespace calibd {

// Frame counters of one capture session (reset by start()).
struct V4l2Counters {
	uint64_t frames = 0;         // delivered to the callback
	uint64_t errorFrames = 0;    // V4L2_BUF_FLAG_ERROR or too short; skipped
	uint64_t corruptFrames = 0;  // MJPEG that did not decode; skipped
	uint64_t replacedFrames = 0; // MJPEG replaced by a newer frame before it was decoded (not a driver drop)
	uint64_t sequenceGaps = 0;   // frames the driver dropped (holes in the sequence)
	// The same holes by whose loss they are (BufferAccounting, buffer_accounting.h):
	uint64_t deviceGaps = 0;     // the driver had an empty buffer all along: the device's loss
	uint64_t starvedGaps = 0;    // at some moment it had none: calibd's (late to re-queue or dequeue)
	uint64_t emptyBuffersMin = 0; // the fewest empty buffers the driver had at a re-queue
	uint64_t stalls = 0;         // Event::Stall reported
	// Time from a dequeued buffer to it being queued again, ns: wrap, convert and
	// callback; for MJPEG the copy into the decode slot only.
	uint64_t handlingNsTotal = 0;
	uint64_t handlingNsMax = 0;
	uint64_t handled = 0;        // buffers the two figures above cover
	// MJPEG on the decode thread: decode and callback per frame taken, ns.
	uint64_t decodeNsTotal = 0;
	uint64_t decodeNsMax = 0;
	uint64_t decoded = 0;        // frames the two figures above cover
};

// A V4L2 capture device through direct ioctls and mmap streaming.
class V4l2Source : public FrameSource {
public:
	// rest: the URI after "v4l2:". Returns nullptr and says why in *error.
	static std::unique_ptr<FrameSource> create(const std::string &rest, std::string *error);

	explicit V4l2Source(V4l2Options options);
	~V4l2Source() override;

	int open() override;
	int start(FrameCallback onFrame, EventCallback onEvent) override;
	void stop() override;
	void close() override;

	SourceIdentity identity() const override;
	bool isVideo() const override { return true; }
	std::string describe() const override;
	std::map<std::string, std::string> provenance() const override;

	// Control locks from the configuration ("focus", "exposure", "wb", "gain" or a
	// device control name), merged over the URI's; applied on start(), and at once
	// when the device is open.
	void setControls(const std::map<std::string, std::string> &controls) override;
	// Find this camera again by identity on open() (what the pipeline knew before a replug).
	void setExpectedIdentity(const SourceIdentity &identity);

	V4l2Counters v4l2Counters() const;
	std::map<std::string, uint64_t> counters() const override;
	// The node actually opened (after identity matching).
	std::string devicePath() const;
	const V4l2Options &options() const { return options_; }

private:
	struct Buffer {
		void *data = nullptr;
		size_t length = 0;
	};

	int resolveAndOpen();
	int openNode(const std::string &path, V4l2Caps *caps);
	int configureFormat();
	void applyControls();
	int allocateBuffers();
	void releaseBuffers();
	void captureLoop();
	// The parts of captureLoop(): dequeue the buffer poll() announced, then
	// hand it over (the first after STREAMON is dropped, sequence gaps and
	// error-flagged buffers are counted) and re-queue it.
	enum class Dequeued { Buffer, Again, Stop };
	Dequeued dequeue(short revents, v4l2_buffer *buf);
	bool handleBuffer(const v4l2_buffer &buf, int64_t dequeuedNs, bool *first); // false: stop
	// Re-queues buffer `index`, first counting the driver's empty buffers for the
	// sequence gaps' accounting; false (after an event) when QBUF fails.
	bool requeue(uint32_t index);
	// The driver's buffers that hold no frame yet (QUERYBUF), `held` aside.
	uint32_t emptyBuffers(uint32_t held) const;
	// Converts buffer `index` (bytesused bytes) and calls the callback, or for MJPEG
	// hands a copy to the decode thread; false when skipped.
	bool deliver(const v4l2_buffer &buf);
	bool isMjpeg() const;
	void emit(Event e, const std::string &message);
	int fail(int err, const std::string &message);

	V4l2Options options_;
	V4l2Device device_;
	V4l2Caps caps_;
	SourceIdentity identity_;
	SourceIdentity expected_;
	bool haveExpected_ = false;

	// Negotiated stream.
	std::vector<FormatDesc> offered_;
	uint32_t fourcc_ = 0;
	uint32_t width_ = 0, height_ = 0, bytesPerLine_ = 0;
	double fps_ = 0.0;

	std::vector<Buffer> buffers_;
	std::vector<uint8_t> grey_; // YUYV conversion target
	Frame frame_;
	// MJPEG is decoded on its own thread so the capture thread re-queues at once.
	MjpegDecodeThread mjpeg_;

	mutable std::mutex mutex_; // controls_, controlValues_, counters snapshot
	std::map<std::string, std::string> controlValues_; // final values, for provenance

	UniqueFd wakeFd_; // eventfd to stop the capture thread
	std::thread thread_;
	std::atomic<bool> running_{ false };
	FrameCallback onFrame_;
	EventCallback onEvent_;

	std::atomic<uint64_t> frames_{ 0 }, errorFrames_{ 0 }, gaps_{ 0 }, stalls_{ 0 };
	std::atomic<uint64_t> handlingNsTotal_{ 0 }, handlingNsMax_{ 0 }, handled_{ 0 };
	// Whose loss each sequence gap is; the capture thread's alone (reset by start()),
	// its figures published through the three atomics.
	BufferAccounting accounting_;
	std::atomic<uint64_t> deviceGaps_{ 0 }, starvedGaps_{ 0 }, emptyMin_{ 0 };
};

} // namespace calibd
