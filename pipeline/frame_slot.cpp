#include "frame_slot.h"

#include <utility>

namespace calibd {

void FrameSlot::setReadyHook(ReadyHook hook)
{
	std::lock_guard lock(mutex_);
	ready_ = std::move(hook);
}

void FrameSlot::beginSource(bool isVideo, bool isLossless)
{
	std::lock_guard lock(mutex_);
	ended_ = false;
	drained_ = false;
	isVideo_ = isVideo;
	isLossless_ = isLossless;
	newSource_ = true;
}

void FrameSlot::put(const Frame &f)
{
	std::unique_lock lock(mutex_);
	counts_.delivered++;
	if (isLossless_)
		cv_.wait(lock, [this] { return !full_ || stopping_; });
	if (stopping_)
		return;
	const bool replacing = full_;
	if (replacing)
		counts_.skipped++; // the frame it replaces keeps its time: its place in a pool
	else
		waitingSince_ = Clock::now();
	f.grey.copyTo(image_);
	sequence_ = f.sequence;
	timestampNs_ = f.timestampNs;
	name_.assign(f.name);
	full_ = true;
	if (!replacing && ready_)
		ready_(waitingSince_);
	cv_.notify_all();
}

void FrameSlot::endOfStream()
{
	std::lock_guard lock(mutex_);
	if (stopping_)
		return;
	ended_ = true;
	if (ready_)
		ready_(full_ ? waitingSince_ : Clock::now());
	cv_.notify_all();
}

void FrameSlot::stop()
{
	std::lock_guard lock(mutex_);
	stopping_ = true;
	cv_.notify_all();
}

FrameSlot::Take FrameSlot::take(std::chrono::milliseconds timeout, cv::Mat *image, std::string *name,
				FrameContext *ctx)
{
	std::unique_lock lock(mutex_);
	cv_.wait_for(lock, timeout, [this] { return full_ || stopping_ || (ended_ && !drained_); });
	if (stopping_)
		return Take::Stopped;
	if (!full_) {
		if (ended_ && !drained_) {
			drained_ = true;
			return Take::Drained;
		}
		return Take::Idle;
	}
	std::swap(image_, *image);
	name->assign(name_);
	ctx->sequence = sequence_;
	ctx->timestampNs = timestampNs_;
	ctx->isVideo = isVideo_;
	ctx->isLossless = isLossless_;
	ctx->newSource = std::exchange(newSource_, false);
	full_ = false;
	if (ended_ && !drained_ && ready_)
		ready_(Clock::now()); // the end, still to be taken
	cv_.notify_all();
	return Take::Frame;
}

FrameSlot::Counts FrameSlot::counts() const
{
	std::lock_guard lock(mutex_);
	return counts_;
}

bool FrameSlot::workerStuck(Clock::time_point now, Clock::duration limit) const
{
	std::lock_guard lock(mutex_);
	return full_ && now - waitingSince_ > limit;
}

} // namespace calibd
