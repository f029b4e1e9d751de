#pragma once

#include <cstdint>
#include <mutex>
#include <optional>
#include <string>

#include <opencv2/core/mat.hpp>

#include "detection.h"

namespace calibd {

// What became of the last processed frame: the status's "last_frame".
struct FrameOutcome {
	uint64_t sequence = 0;
	bool found = false;
	std::string decision; // the gate's reason, a name of gateReasonNames()
};

// The last processed frame: its outcome always, and (for the live picture and
// `snapshot`) a copy of its image and detection, buffers reused. The worker
// only copies here; drawing happens when a picture is asked for. One lock.
class LatestFrame {
public:
	// The outcome alone (one-shot runs keep no image).
	void note(const Detection &det, const std::string &decision);
	// The outcome, the image and the detection.
	void update(const cv::Mat &grey, const Detection &det, const std::string &decision);
	// False when no image has been kept yet.
	bool copy(cv::Mat *grey, Detection *det, std::string *decision = nullptr) const;
	// nullopt before the first frame.
	std::optional<FrameOutcome> outcome() const;

private:
	void noteLocked(const Detection &det, const std::string &decision);

	mutable std::mutex mutex_;
	cv::Mat image_;
	Detection detection_;
	FrameOutcome outcome_;
	bool haveOutcome_ = false;
};

} // namespace calibd
