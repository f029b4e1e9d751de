#include "mjpeg_decode_thread.h"


#include <cerrno>
#include <charconv>
#include <cstring>

#include "component_log.h"

namespace calibd {

MjpegDecodeThread::~MjpegDecodeThread()
{
	stop();
}

int MjpegDecodeThread::start(uint32_t width, uint32_t height, size_t capacity, FrameSource::FrameCallback onFrame,
			     std::string label)
{
	if (thread_.joinable())
		return -EBUSY;
	if (!width || !height || !capacity)
		return -EINVAL;
	// All per-stream memory is taken here, so push() and decode() never allocate.
	for (Slot &s : slots_) {
		s.bytes.resize(capacity);
		s.size = 0;
	}
	grey_.assign(size_t(width) * height, 0);
	frame_.name.reserve(32);
	frame_.format = PixelFormat::MJPEG;
	width_ = width;
	height_ = height;
	onFrame_ = std::move(onFrame);
	label_ = std::move(label);
	delivered_ = corrupt_ = replaced_ = decoded_ = decodeNsTotal_ = decodeNsMax_ = 0;
	pendingFull_ = false;
	stopping_ = false;
	thread_ = std::thread([this] { run(); });
	return 0;
}

void MjpegDecodeThread::stop()
{
	if (!thread_.joinable())
		return;
	{
		std::lock_guard lock(mutex_);
		stopping_ = true;
	}
	wake_.notify_all();
	thread_.join();
	std::lock_guard lock(mutex_);
	pendingFull_ = false;
}

void MjpegDecodeThread::push(const uint8_t *data, size_t size, uint64_t sequence, int64_t timestampNs)
{
	Slot *slot = back_;
	if (size > slot->bytes.size()) {
		// Cannot happen with slots sized from the V4L2 buffers; refuse rather than truncate.
		const uint64_t n = corrupt_.fetch_add(1, std::memory_order_relaxed);
		if (n < 3 || n % 100 == 0)
			logs::v4l2().warn("{}: frame {} skipped: {} bytes do not fit the {}-byte slot", label_,
				          sequence, size, slot->bytes.size());
		return;
	}
	if (size)
		std::memcpy(slot->bytes.data(), data, size);
	slot->size = size;
	slot->sequence = sequence;
	slot->timestampNs = timestampNs;
	{
		std::lock_guard lock(mutex_);
		std::swap(back_, pending_);
		if (pendingFull_)
			replaced_.fetch_add(1, std::memory_order_relaxed);
		pendingFull_ = true;
	}
	wake_.notify_one();
}

void MjpegDecodeThread::run()
{
	for (;;) {
		{
			std::unique_lock lock(mutex_);
			wake_.wait(lock, [this] { return pendingFull_ || stopping_; });
			if (stopping_)
				return;
			std::swap(front_, pending_);
			pendingFull_ = false;
		}
		decode(*front_);
	}
}

void MjpegDecodeThread::decode(const Slot &slot)
{
	const int64_t t0 = monotonicNs();
	if (decoder_.decodeToGrey(slot.bytes.data(), slot.size, width_, height_, grey_.data(), width_) < 0) {
		const uint64_t n = corrupt_.fetch_add(1, std::memory_order_relaxed);
		if (n < 3 || n % 100 == 0)
			logs::v4l2().warn("{}: frame {} skipped: {} ({} so far)", label_, slot.sequence,
				          decoder_.lastError(), n + 1);
	} else {
		frame_.grey = cv::Mat(static_cast<int>(height_), static_cast<int>(width_), CV_8UC1, grey_.data(),
				      width_);
		frame_.sequence = slot.sequence;
		frame_.timestampNs = slot.timestampNs;
		char name[32] = "seq:";
		const auto res = std::to_chars(name + 4, name + sizeof(name), slot.sequence);
		frame_.name.assign(name, res.ptr);
		// Counted before the call, so a callback that reads stats() sees itself.
		delivered_.fetch_add(1, std::memory_order_relaxed);
		if (onFrame_)
			onFrame_(frame_);
	}
	const uint64_t spent = static_cast<uint64_t>(monotonicNs() - t0);
	decodeNsTotal_.fetch_add(spent, std::memory_order_relaxed);
	if (spent > decodeNsMax_.load(std::memory_order_relaxed))
		decodeNsMax_.store(spent, std::memory_order_relaxed);
	decoded_.fetch_add(1, std::memory_order_relaxed);
}

MjpegDecodeThread::Stats MjpegDecodeThread::stats() const
{
	Stats s;
	s.delivered = delivered_.load();
	s.corrupt = corrupt_.load();
	s.replaced = replaced_.load();
	s.decoded = decoded_.load();
	s.decodeNsTotal = decodeNsTotal_.load();
	s.decodeNsMax = decodeNsMax_.load();
	return s;
}

} // namespace calibd
