#pragma once

#include <mutex>

#include <opencv2/core/mat.hpp>

#include "detection.h"

namespace calibd {

// A copy of the latest processed frame and its detection, for `snapshot`
// (buffers reused). Not kept in one-shot runs. One lock.
class LatestFrame {
public:
	void update(const cv::Mat &grey, const Detection &det);
	// False when no frame has been processed yet.
	bool copy(cv::Mat *grey, Detection *det) const;

private:
	mutable std::mutex mutex_;
	cv::Mat image_;
	Detection detection_;
};

} // namespace calibd
