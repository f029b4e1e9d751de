#pragma once

#include <sys/stat.h>

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include <opencv2/core/types.hpp>

#include "frame_source.h"

namespace cv {
class VideoCapture;
}

namespace calibd {

// Replays recorded images or a video file as a FrameSource.
//
// URI (after "replay:"): PATH[?fps=N][&loop=1][&realtime=0] where PATH is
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
// Frames are 8-bit grey (colour files are converted). A frame whose size differs
// from the first one, and a file that cannot be read or decoded, is skipped with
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
	std::map<std::string, uint64_t> counters() const override
	{
		return { { "frames", delivered() }, { "skipped_files", skippedFiles() }, { "skipped_size", skippedSize() } };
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

	void run(FrameCallback onFrame, EventCallback onEvent);
	// Waits for the next paced slot; false when stopped meanwhile.
	bool pace(std::chrono::steady_clock::time_point *next, int64_t *dueNs);
	bool stopping();
	// Checks size, builds the Frame and calls back; false when the frame was skipped.
	// dueNs: when a paced frame was due (its timestamp); 0: now.
	bool deliver(const cv::Mat &grey, const std::string &name, const FrameCallback &onFrame, int64_t dueNs = 0);
	bool runFiles(const FrameCallback &onFrame, bool firstPass);
	bool runVideo(const FrameCallback &onFrame, bool firstPass);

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
};

} // namespace calibd
