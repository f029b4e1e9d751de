#pragma once

#include <sys/stat.h>

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <deque>
#include <cstdint>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include <opencv2/core/mat.hpp>
#include <opencv2/core/types.hpp>

#include "frame_source.h"

namespace cv {
class VideoCapture;
}

namespace calibd {

// Replays recorded images or a video file as a FrameSource.
//
// URI (after "replay:"): PATH[?fps=N][&loop=1][&realtime=0][&clock=recording][&cache=MB]
// where PATH is
//   - a directory: its files with an image extension, in natural order (left2 < left10);
//   - a glob pattern (*, ?, [...]) expanded with glob(3), natural order;
//   - a single image file;
//   - a video file (anything else cv::VideoCapture opens); frames are named "<file>#<index>".
// Without fps, images are independent stills delivered as fast as the consumer
// takes them (isVideo() false, isLossless() true: the callback may block). With
// fps=N frames are paced at N per second on the steady clock and the source acts
// as a live video stream (isVideo() true, isLossless() false). A video file is
// always isVideo(); unpaced it is lossless. loop=1 repeats the sequence forever.
// realtime=0 (with fps=N) replays a recorded video session deterministically:
// the frames are a video stream (isVideo(), timestamps N per second apart) but
// are delivered as fast as the consumer takes them (isLossless()), so the
// result does not depend on how busy the machine is.
//
// A paced replay is a camera: frame K of the run is due K periods after start()
// (a fixed grid, never re-anchored; its timestamp is that time), and the thread
// decodes up to kDecodeAhead frames ahead while it waits for the next slot. The
// decoded frames are its buffers, as a V4L2 driver's queue of kDecodeAhead: a
// frame not delivered within kDecodeAhead periods of its slot (the machine too
// busy, the callback too slow) is dropped as that driver would drop it: its
// sequence number is left out, the next frame is the file of the next slot, and
// it is counted (droppedFrames(), "sequence_gaps" in counters(), as V4L2's holes).
// A replay that has fallen behind with nothing decoded steps over the frames
// whose slots passed more than a period ago (dropped alike) rather than decode
// them only to find them too late.
//
// cache=MB (default kDefaultCacheMb): a looping replay of image files keeps
// its decoded frames in memory when all of them fit within MB megabytes
// (width x height bytes each), so later passes decode nothing; cache=0 never
// keeps them. The memory is the process's (it counts in its RSS); a sequence
// that does not fit is decoded again on every pass.
//
// Frames are 8-bit grey (decoded straight to grey; colour files are converted).
// A frame whose size differs from the first one, and a file that cannot be read or decoded, is skipped with
// a warning and counted (skippedSize(), skippedFiles(), also in provenance()).
// EndOfStream is reported when a finite sequence is done; stop() interrupts the
// pacing wait and joins the thread; a later start() resumes where it stopped
// (from the beginning once the sequence had ended).
class ReplaySource : public FrameSource {
	// Only create() can make the key, so only create() constructs a source.
	struct Key {
		explicit Key() = default;
	};

public:
	// Decoded frames a paced replay holds ahead of their slots; it drops a
	// frame this many periods late.
	static constexpr size_t kDecodeAhead = 3;
	// The default cache= budget, MB.
	static constexpr uint64_t kDefaultCacheMb = 64;

	explicit ReplaySource(Key);

	// rest: the URI after "replay:". Returns nullptr and says why in *error.
	static std::unique_ptr<FrameSource> create(const std::string &rest, std::string *error);

	~ReplaySource() override;

	int open() override;
	int start(FrameCallback onFrame, EventCallback onEvent) override;
	void stop() override;
	void close() override;

	SourceIdentity identity() const override;
	bool isVideo() const override { return fps_ > 0.0 || isVideoFile_; }
	bool isLossless() const override { return !paced(); }
	std::string describe() const override;
	std::map<std::string, std::string> provenance() const override;

	// Files (or video frames) that could not be read or decoded.
	uint64_t skippedFiles() const { return skippedFiles_.load(); }
	// Frames skipped because their size differs from the first frame's.
	uint64_t skippedSize() const { return skippedSize_.load(); }
	uint64_t delivered() const { return delivered_.load(); }
	// Paced frames that missed their slot (left out of the sequence numbers).
	uint64_t droppedFrames() const { return dropped_.load(); }
	// Files (or video frames) read and decoded, every pass counted.
	uint64_t decodedFrames() const { return decoded_.load(); }
	// True once the decoded frames are kept in memory (cache=).
	bool cachingFrames() const { return cacheOn_.load(); }
	std::map<std::string, uint64_t> counters() const override
	{
		return { { "frames", delivered() },
			 { "skipped_files", skippedFiles() },
			 { "skipped_size", skippedSize() },
			 { "sequence_gaps", droppedFrames() } };
	}
	// The image files to replay, in order (empty for a video file).
	const std::vector<std::string> &files() const { return files_; }
	double fps() const { return fps_; }

private:
	// The parts of create(): the URI's options, then what its path names
	// (`st` its stat) or its glob matches. False with the reason in *why.
	bool parseOptions(const std::string &query, std::string *why);
	bool openPath(const std::string &path, const struct stat &st, std::string *why);
	bool openGlob(const std::string &pattern, std::string *why);

	// One frame read from the sequence: its grey image (empty when it was not
	// decoded), name and index (file index, or video frame index).
	struct Pending {
		cv::Mat grey;
		std::string name;
		size_t index = 0;
	};
	enum class Next {
		Frame, // *out holds the next frame
		Skip,  // unreadable or of another size: counted, try the next
		End,   // the pass is over
	};

	void run(FrameCallback onFrame, EventCallback onEvent);
	// The sequence delivered as fast as the consumer takes it, or paced on the
	// slot grid; true when it ended, false when stopped.
	bool runUnpaced(const FrameCallback &onFrame);
	bool runPaced(const FrameCallback &onFrame);
	// Stopped with frames decoded ahead: the next run starts at the first of them.
	void resumeAt(const std::deque<Pending> &ahead);
	// Waits until `t`; false when stopped meanwhile.
	bool waitUntil(std::chrono::steady_clock::time_point t);
	bool stopping();
	// The next frame of the pass; decode false only steps over it.
	Next nextFrame(Pending *out, bool decode, bool firstPass);
	Next nextFile(Pending *out, bool decode, bool firstPass);
	Next nextVideoFrame(Pending *out, bool decode, bool firstPass);
	// False (counted, logged) when `grey` differs in size from the first frame.
	bool sizeMatches(const cv::Mat &grey, const std::string &name);
	// Decides on the first decoded frame whether the sequence fits the cache.
	void decideCache(cv::Size size);
	void rewind();
	// Builds the Frame (the next sequence number) and calls back.
	// dueNs: when a paced frame was due (its timestamp); 0: now.
	void deliver(const cv::Mat &grey, const std::string &name, const FrameCallback &onFrame, int64_t dueNs);

	std::string uri_;
	std::string canonical_;          // canonical path (for a glob: canonical directory + pattern)
	std::vector<std::string> files_; // full paths, natural order
	bool isVideoFile_ = false;
	bool realtime_ = true;         // with fps_: pace on the steady clock
	int64_t firstTimestampNs_ = 0; // realtime=0: the first frame's timestamp
	// clock=recording: frame N is stamped N periods after a fixed epoch, whenever it
	// is delivered, so that the replays of a rig's cameras (same rate, same frame
	// order) stamp the same instant alike however far apart they started.
	bool recordingClock_ = false;

	bool paced() const { return fps_ > 0.0 && realtime_; }
	double fps_ = 0.0;
	bool loop_ = false;
	uint64_t cacheBudgetBytes_ = kDefaultCacheMb << 20;
	bool cacheDecided_ = false;
	std::atomic<bool> cacheOn_{ false };
	std::vector<cv::Mat> cache_; // by file index; empty until decoded
	std::vector<uint8_t> readBuffer_; // the file being decoded, reused

	std::unique_ptr<cv::VideoCapture> video_;
	int64_t videoIndex_ = 0;
	size_t position_ = 0;            // next file to deliver
	bool ended_ = false;
	cv::Size firstSize_;
	uint64_t sequence_ = 0;

	std::thread thread_;
	std::mutex mutex_;
	std::condition_variable wake_;
	bool stop_ = false;

	std::atomic<uint64_t> skippedFiles_{ 0 };
	std::atomic<uint64_t> skippedSize_{ 0 };
	std::atomic<uint64_t> delivered_{ 0 };
	std::atomic<uint64_t> dropped_{ 0 };
	std::atomic<uint64_t> decoded_{ 0 };
};

} // namespace calibd
