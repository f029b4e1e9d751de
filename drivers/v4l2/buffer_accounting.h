#pragma once

#include <cstdint>
#include <vector>

namespace calibd {

// Whose loss a V4L2 sequence gap is: the device's, or calibd's for not giving the
// device a buffer in time.
//
// What calibd can know. Each mmap buffer is calibd's (from its DQBUF to its QBUF)
// or the driver's; of the driver's, QUERYBUF tells which are still empty
// (V4L2_BUF_FLAG_QUEUED without V4L2_BUF_FLAG_DONE: queued, or being filled) and
// which hold a finished frame waiting for calibd's DQBUF. A capture driver fills
// its empty buffers in the order they were queued and hands them back in that
// order. The number of empty buffers only falls between two QBUFs (the device
// fills them; a DQBUF takes a finished one) and rises only at a QBUF, so its
// lowest values are the ones just before each QBUF: calibd counts them there
// (beforeQueue()), one count per re-queue.
//
// The rule. The frames missing between a dequeued sequence `a` and the next one
// dequeued, `b`, were due after the device filled `a` and before it filled `b`:
// after the QBUF that gave it `a`'s buffer and before `b`'s DQBUF. The counts taken
// at the QBUFs after that one, up to the one taken just before `b`'s buffer goes
// back, cover that span (the last one is taken after `b`'s DQBUF, when the count
// can only have fallen). If each of them saw at least one empty buffer, the device
// had somewhere to write all along and did not: the frames are the device's loss
// (`deviceGaps`, e.g. vivid's capture thread, late, stepping its sequence over the
// frames it missed). If any saw none — calibd held every buffer, or left the
// finished ones undequeued — they are charged to calibd (`starvedGaps`).
//
// Limits. The span is known only as a whole: a frame the device dropped while it
// had empty buffers is charged to calibd when, at another moment of the same span,
// it had none (the rule never blames the device for calibd's loss, but may blame
// calibd for the device's). The count is taken after the DQBUF, so a frame
// finished while calibd counts makes it lower, never higher. Where QUERYBUF does
// not answer, the count is that of the buffers calibd has queued, finished or not:
// a frame lost while all of them held finished frames waiting for calibd would
// then count as the device's. The buffers queued before STREAMON start the stream
// and are not counted (no frame is due before it).
class BufferAccounting {
public:
	// What one re-queue settles of the gap found at the last dequeue.
	struct Settled {
		uint32_t deviceGaps = 0;
		uint32_t starvedGaps = 0;
	};

	// `buffers`: how many REQBUFS granted, all queued before STREAMON.
	explicit BufferAccounting(uint32_t buffers = 0);
	void reset(uint32_t buffers);

	// Buffer `index` dequeued holding frame `sequence`; the frames missing since the
	// previous dequeue (none for the first).
	uint32_t dequeued(uint32_t index, uint32_t sequence);
	// Just before buffer `index` is queued again: `empty` of the driver's buffers
	// hold no frame yet. Settles the gap dequeued() found for this buffer (calibd
	// may hold several, and re-queue them in any order).
	Settled beforeQueue(uint32_t index, uint32_t empty);

	// Buffers the driver has (queued by calibd and not dequeued since).
	uint32_t inDriver() const { return inDriver_; }
	uint64_t deviceGaps() const { return deviceGaps_; }
	uint64_t starvedGaps() const { return starvedGaps_; }
	// The fewest empty buffers seen at a re-queue; none seen yet: the buffer count.
	uint32_t emptyMin() const { return emptyMin_; }

private:
	uint32_t buffers_ = 0;
	uint32_t inDriver_ = 0;
	// Per buffer: the ordinal of the QBUF that gave it to the driver (0: before STREAMON).
	std::vector<uint64_t> queuedAt_;
	// The empty count taken before QBUF number k, at counts_[k % size].
	std::vector<uint32_t> counts_;
	uint64_t queues_ = 0; // QBUFs after STREAMON
	bool haveSeq_ = false;
	uint32_t lastSeq_ = 0;
	// Per buffer calibd holds: the gap its dequeue found, and after which QBUF its span starts.
	std::vector<uint32_t> pendingGap_;
	std::vector<uint64_t> pendingSince_;
	uint64_t prevQueuedAt_ = 0; // the QBUF ordinal of the last frame dequeued
	uint64_t deviceGaps_ = 0, starvedGaps_ = 0;
	uint32_t emptyMin_ = 0;
};

} // namespace calibd
