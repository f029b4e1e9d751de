#include "buffer_accounting.h"

#include <algorithm>

namespace calibd {

BufferAccounting::BufferAccounting(uint32_t buffers)
{
	reset(buffers);
}

void BufferAccounting::reset(uint32_t buffers)
{
	buffers_ = buffers;
	inDriver_ = buffers;
	queuedAt_.assign(buffers, 0);
	// Between the QBUF that gave a frame's buffer to the driver and the re-queue
	// after the next frame's DQBUF come at most buffers + 1 QBUFs.
	counts_.assign(size_t(buffers) + 2, 0);
	queues_ = 0;
	haveSeq_ = false;
	lastSeq_ = 0;
	pendingGap_.assign(buffers, 0);
	pendingSince_.assign(buffers, 0);
	prevQueuedAt_ = 0;
	deviceGaps_ = starvedGaps_ = 0;
	emptyMin_ = buffers;
}

uint32_t BufferAccounting::dequeued(uint32_t index, uint32_t sequence)
{
	if (inDriver_ > 0)
		--inDriver_;
	const uint32_t gap = haveSeq_ && sequence > lastSeq_ + 1 ? sequence - lastSeq_ - 1 : 0;
	haveSeq_ = true;
	lastSeq_ = sequence;
	// The span of this gap starts after the QBUF that gave the previous frame's
	// buffer to the driver.
	const uint64_t since = prevQueuedAt_;
	if (index >= queuedAt_.size())
		return gap; // not a buffer of this stream: counted, not charged
	prevQueuedAt_ = queuedAt_[index];
	pendingGap_[index] = gap;
	pendingSince_[index] = since;
	return gap;
}

BufferAccounting::Settled BufferAccounting::beforeQueue(uint32_t index, uint32_t empty)
{
	const uint64_t k = ++queues_;
	const size_t size = counts_.size();
	counts_[k % size] = empty;
	emptyMin_ = std::min(emptyMin_, empty);
	Settled s;
	if (index < pendingGap_.size() && pendingGap_[index] > 0) {
		// Counts before QBUFs pendingSince_ + 1 .. k (those still held: a driver
		// returning buffers out of order could make the span longer).
		const uint64_t from = std::max<uint64_t>(pendingSince_[index] + 1, k + 1 > size ? k + 1 - size : 1);
		uint32_t lowest = empty;
		for (uint64_t q = from; q <= k; ++q)
			lowest = std::min(lowest, counts_[q % size]);
		(lowest >= 1 ? s.deviceGaps : s.starvedGaps) = pendingGap_[index];
		deviceGaps_ += s.deviceGaps;
		starvedGaps_ += s.starvedGaps;
		pendingGap_[index] = 0;
	}
	if (index < queuedAt_.size())
		queuedAt_[index] = k;
	++inDriver_;
	return s;
}

} // namespace calibd
