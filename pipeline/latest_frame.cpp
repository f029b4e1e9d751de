#include "latest_frame.h"

namespace calibd {

void LatestFrame::noteLocked(const Detection &det, const std::string &decision)
{
	outcome_.sequence = det.sequence;
	outcome_.found = det.found;
	outcome_.decision = decision; // the buffer is reused: no allocation once it has grown
	haveOutcome_ = true;
}

void LatestFrame::note(const Detection &det, const std::string &decision)
{
	std::lock_guard lock(mutex_);
	noteLocked(det, decision);
}

void LatestFrame::update(const cv::Mat &grey, const Detection &det, const std::string &decision)
{
	std::lock_guard lock(mutex_);
	grey.copyTo(image_);
	detection_ = det;
	noteLocked(det, decision);
}

bool LatestFrame::copy(cv::Mat *grey, Detection *det, std::string *decision) const
{
	std::lock_guard lock(mutex_);
	if (image_.empty())
		return false;
	image_.copyTo(*grey);
	*det = detection_;
	if (decision)
		*decision = outcome_.decision;
	return true;
}

std::optional<FrameOutcome> LatestFrame::outcome() const
{
	std::lock_guard lock(mutex_);
	if (!haveOutcome_)
		return std::nullopt;
	return outcome_;
}

} // namespace calibd
