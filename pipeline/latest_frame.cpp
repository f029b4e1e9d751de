#include "latest_frame.h"

namespace calibd {

void LatestFrame::update(const cv::Mat &grey, const Detection &det)
{
	std::lock_guard lock(mutex_);
	grey.copyTo(image_);
	detection_ = det;
}

bool LatestFrame::copy(cv::Mat *grey, Detection *det) const
{
	std::lock_guard lock(mutex_);
	if (image_.empty())
		return false;
	image_.copyTo(*grey);
	*det = detection_;
	return true;
}

} // namespace calibd
