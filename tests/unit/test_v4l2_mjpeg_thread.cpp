// The MJPEG decode thread of the V4L2 source, on replayed JPEG buffers: it
// delivers the newest frame, counts the ones it replaced and the corrupt ones,
// and stops cleanly. JPEGs are made and checked with libjpeg-turbo itself, not
// OpenCV's codecs, whose GDAL plugin trips TSan's lock-order check.
#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdlib>
#include <mutex>
#include <new>
#include <thread>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <turbojpeg.h>

#include "mjpeg_decode_thread.h"

using namespace calibd;

// Counts operator new on the calling thread, to check push() allocates nothing.
namespace {
thread_local uint64_t tlsAllocations = 0;
}

// GCC takes the free() in these replacements for a mismatch with the new above.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmismatched-new-delete"
void *operator new(std::size_t n)
{
	++tlsAllocations;
	if (void *p = std::malloc(n ? n : 1))
		return p;
	throw std::bad_alloc();
}

void operator delete(void *p) noexcept
{
	std::free(p);
}

void operator delete(void *p, std::size_t) noexcept
{
	std::free(p);
}
#pragma GCC diagnostic pop

namespace {

constexpr int kW = 320, kH = 240;

// Encodes BGR as a UVC camera does (4:2:2).
std::vector<uint8_t> encode(const cv::Mat &bgr, int quality = 90)
{
	tjhandle h = tjInitCompress();
	unsigned char *out = nullptr;
	unsigned long size = 0;
	std::vector<uint8_t> jpeg;
	if (h && tjCompress2(h, bgr.data, bgr.cols, static_cast<int>(bgr.step), bgr.rows, TJPF_BGR, &out, &size,
			     TJSAMP_422, quality, 0) == 0)
		jpeg.assign(out, out + size);
	tjFree(out);
	if (h)
		tjDestroy(h);
	return jpeg;
}

// The reference luma, decoded on this thread.
cv::Mat decodeGrey(const std::vector<uint8_t> &jpeg)
{
	cv::Mat grey(kH, kW, CV_8UC1);
	tjhandle h = tjInitDecompress();
	if (!h || tjDecompress2(h, jpeg.data(), jpeg.size(), grey.data, kW, kW, kH, TJPF_GRAY, 0) != 0)
		grey.release();
	if (h)
		tjDestroy(h);
	return grey;
}

// A colour JPEG whose luma is `level` with a bright square at (x, 40): frames
// told apart by brightness and by where the square is.
std::vector<uint8_t> jpegFrame(int level, int x = 40)
{
	cv::Mat img(kH, kW, CV_8UC3, cv::Scalar(level, level * 0.8, level * 1.2));
	cv::rectangle(img, cv::Rect(x, 40, 40, 40), cv::Scalar(250, 250, 250), cv::FILLED);
	return encode(img);
}

struct Received {
	uint64_t sequence;
	int64_t timestampNs;
	std::string name;
	PixelFormat format;
	cv::Mat grey; // a copy: the view is borrowed
};

// Collects delivered frames; optionally holds the decode thread inside the
// callback of the first frame until release().
class Sink {
public:
	explicit Sink(bool holdFirst = false) : hold_(holdFirst) {}

	FrameSource::FrameCallback callback()
	{
		return [this](const Frame &f) {
			std::unique_lock lock(mutex_);
			frames_.push_back({ f.sequence, f.timestampNs, f.name, f.format, f.grey.clone() });
			cv_.notify_all();
			if (hold_ && frames_.size() == 1)
				cv_.wait(lock, [this] { return released_; });
		};
	}

	bool waitFrames(size_t n, double seconds = 10.0)
	{
		std::unique_lock lock(mutex_);
		return cv_.wait_for(lock, std::chrono::duration<double>(seconds), [&] { return frames_.size() >= n; });
	}

	void release()
	{
		std::lock_guard lock(mutex_);
		released_ = true;
		cv_.notify_all();
	}

	std::vector<Received> frames()
	{
		std::lock_guard lock(mutex_);
		return frames_;
	}

private:
	std::mutex mutex_;
	std::condition_variable cv_;
	std::vector<Received> frames_;
	bool hold_;
	bool released_ = false;
};

// Polls the stats until pred holds (the decode thread has no other signal for
// frames it did not deliver).
template<typename Pred>
bool waitStats(const MjpegDecodeThread &t, Pred pred, double seconds = 10.0)
{
	const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
	while (!pred(t.stats())) {
		if (std::chrono::steady_clock::now() > deadline)
			return false;
		std::this_thread::sleep_for(std::chrono::milliseconds(2));
	}
	return true;
}

bool samePixels(const cv::Mat &a, const cv::Mat &b)
{
	return !a.empty() && a.size() == b.size() && cv::norm(a, b, cv::NORM_INF) == 0.0;
}

} // namespace

TEST(MjpegDecodeThread, DeliversTheDecodedLumaWithTheFrameData)
{
	const auto jpeg = jpegFrame(90);
	Sink sink;
	MjpegDecodeThread t;
	ASSERT_EQ(t.start(kW, kH, 64 * 1024, sink.callback(), "test"), 0);
	t.push(jpeg.data(), jpeg.size(), 17, 123456789);
	ASSERT_TRUE(sink.waitFrames(1));
	t.stop();

	const auto frames = sink.frames();
	ASSERT_EQ(frames.size(), 1u);
	const Received &f = frames[0];
	EXPECT_EQ(f.sequence, 17u);
	EXPECT_EQ(f.timestampNs, 123456789);
	EXPECT_EQ(f.name, "seq:17");
	EXPECT_EQ(f.format, PixelFormat::MJPEG);
	ASSERT_EQ(f.grey.size(), cv::Size(kW, kH));
	EXPECT_TRUE(samePixels(f.grey, decodeGrey(jpeg)));
	// And it is the luma: the bright square where it was drawn, the background darker.
	EXPECT_GT(f.grey.at<uint8_t>(60, 60), 230);
	EXPECT_LT(f.grey.at<uint8_t>(200, 200), 100);

	const MjpegDecodeThread::Stats s = t.stats();
	EXPECT_EQ(s.delivered, 1u);
	EXPECT_EQ(s.decoded, 1u);
	EXPECT_EQ(s.corrupt, 0u);
	EXPECT_EQ(s.replaced, 0u);
	EXPECT_GT(s.decodeNsTotal, 0u);
	EXPECT_LE(s.decodeNsMax, s.decodeNsTotal);
}

// While the decode thread is busy with frame 1, frames 2, 3 and 4 arrive: 4
// replaces 3 which replaced 2. Only 1 and 4 are decoded, with their own pixels.
TEST(MjpegDecodeThread, KeepsTheNewestFrameAndCountsTheReplacedOnes)
{
	const std::vector<std::vector<uint8_t>> jpegs = { jpegFrame(30, 20), jpegFrame(80, 80), jpegFrame(130, 140),
							  jpegFrame(180, 200) };
	Sink sink(true);
	MjpegDecodeThread t;
	ASSERT_EQ(t.start(kW, kH, 64 * 1024, sink.callback(), "test"), 0);
	t.push(jpegs[0].data(), jpegs[0].size(), 1, 1000);
	ASSERT_TRUE(sink.waitFrames(1)); // the decode thread now waits in the callback
	for (uint64_t i = 1; i < 4; ++i)
		t.push(jpegs[i].data(), jpegs[i].size(), i + 1, 1000 * int64_t(i + 1));
	EXPECT_EQ(t.stats().replaced, 2u);
	sink.release();
	ASSERT_TRUE(sink.waitFrames(2));
	// Nothing else is pending: no third frame comes.
	EXPECT_FALSE(sink.waitFrames(3, 0.2));
	t.stop();

	const auto frames = sink.frames();
	ASSERT_EQ(frames.size(), 2u);
	EXPECT_EQ(frames[0].sequence, 1u);
	EXPECT_EQ(frames[1].sequence, 4u);
	EXPECT_EQ(frames[1].timestampNs, 4000);
	EXPECT_TRUE(samePixels(frames[0].grey, decodeGrey(jpegs[0])));
	EXPECT_TRUE(samePixels(frames[1].grey, decodeGrey(jpegs[3])));

	const MjpegDecodeThread::Stats s = t.stats();
	EXPECT_EQ(s.delivered, 2u);
	EXPECT_EQ(s.replaced, 2u);
	EXPECT_EQ(s.corrupt, 0u);
}

// The slots rotate: a long run of frames, each waited for, arrives intact in order.
TEST(MjpegDecodeThread, SlotsRotateWithoutMixingFrames)
{
	std::vector<std::vector<uint8_t>> jpegs;
	std::vector<cv::Mat> refs;
	for (int i = 0; i < 5; ++i) {
		jpegs.push_back(jpegFrame(40 + 40 * i, 20 + 50 * i));
		refs.push_back(decodeGrey(jpegs.back()));
	}
	for (int i = 1; i < 5; ++i)
		ASSERT_FALSE(samePixels(refs[0], refs[i])); // the frames can be told apart
	Sink sink;
	MjpegDecodeThread t;
	ASSERT_EQ(t.start(kW, kH, 64 * 1024, sink.callback(), "test"), 0);
	for (size_t i = 0; i < 20; ++i) {
		t.push(jpegs[i % 5].data(), jpegs[i % 5].size(), i, 0);
		ASSERT_TRUE(sink.waitFrames(i + 1)) << "frame " << i;
	}
	t.stop();
	const auto frames = sink.frames();
	ASSERT_EQ(frames.size(), 20u);
	for (size_t i = 0; i < frames.size(); ++i) {
		EXPECT_EQ(frames[i].sequence, i);
		EXPECT_TRUE(samePixels(frames[i].grey, refs[i % 5])) << "frame " << i;
	}
	EXPECT_EQ(t.stats().replaced, 0u);
}

TEST(MjpegDecodeThread, CorruptFramesAreCountedAndSkipped)
{
	const auto good = jpegFrame(100);
	std::vector<uint8_t> garbage(4096);
	for (size_t i = 0; i < garbage.size(); ++i)
		garbage[i] = static_cast<uint8_t>(i * 2654435761u >> 24);
	const std::vector<uint8_t> wrongSize = encode(cv::Mat(120, 160, CV_8UC3, cv::Scalar(50, 50, 50)));

	Sink sink;
	MjpegDecodeThread t;
	ASSERT_EQ(t.start(kW, kH, 64 * 1024, sink.callback(), "test"), 0);
	uint64_t seq = 0;
	auto pushAndWaitCorrupt = [&](const uint8_t *d, size_t n, uint64_t expect) {
		t.push(d, n, seq++, 0);
		return waitStats(t, [&](const MjpegDecodeThread::Stats &s) { return s.corrupt >= expect; });
	};
	ASSERT_TRUE(pushAndWaitCorrupt(good.data(), good.size() / 2, 1)); // truncated mid-scan
	ASSERT_TRUE(pushAndWaitCorrupt(garbage.data(), garbage.size(), 2));
	ASSERT_TRUE(pushAndWaitCorrupt(wrongSize.data(), wrongSize.size(), 3));
	ASSERT_TRUE(pushAndWaitCorrupt(nullptr, 0, 4)); // an empty buffer
	// The decoder works on after them.
	t.push(good.data(), good.size(), seq++, 0);
	ASSERT_TRUE(sink.waitFrames(1));
	t.stop();

	const auto frames = sink.frames();
	ASSERT_EQ(frames.size(), 1u);
	EXPECT_EQ(frames[0].sequence, 4u);
	const MjpegDecodeThread::Stats s = t.stats();
	EXPECT_EQ(s.corrupt, 4u);
	EXPECT_EQ(s.delivered, 1u);
	EXPECT_EQ(s.decoded, 5u);
	EXPECT_EQ(s.replaced, 0u);
}

// A frame larger than a slot is refused on the capture side, not truncated.
TEST(MjpegDecodeThread, AFrameLargerThanTheSlotIsCountedNotTruncated)
{
	const auto jpeg = jpegFrame(100);
	Sink sink;
	MjpegDecodeThread t;
	ASSERT_EQ(t.start(kW, kH, jpeg.size() - 1, sink.callback(), "test"), 0);
	t.push(jpeg.data(), jpeg.size(), 1, 0);
	EXPECT_EQ(t.stats().corrupt, 1u);
	EXPECT_FALSE(sink.waitFrames(1, 0.2));
	t.stop();
	EXPECT_EQ(t.stats().decoded, 0u);
}

TEST(MjpegDecodeThread, PushAllocatesNothing)
{
	const auto jpeg = jpegFrame(100);
	Sink sink;
	MjpegDecodeThread t;
	ASSERT_EQ(t.start(kW, kH, 64 * 1024, sink.callback(), "test"), 0);
	const uint64_t before = tlsAllocations;
	for (uint64_t i = 0; i < 200; ++i)
		t.push(jpeg.data(), jpeg.size(), i, 0);
	const uint64_t allocations = tlsAllocations - before;
	EXPECT_EQ(allocations, 0u);
	ASSERT_TRUE(sink.waitFrames(1)); // the last one, or one before it, is decoded
	t.stop();
	// Every push was decoded, replaced, or still pending at stop.
	const MjpegDecodeThread::Stats s = t.stats();
	EXPECT_LE(s.delivered + s.replaced, 200u);
	EXPECT_GE(s.delivered + s.replaced, 199u);
	EXPECT_EQ(s.corrupt, 0u);
}

// stop() while the callback runs waits for it, drops what is pending, and the
// thread can be started again with fresh counters.
TEST(MjpegDecodeThread, StopsCleanlyAndRestarts)
{
	const auto jpeg = jpegFrame(100);
	{
		MjpegDecodeThread idle; // never started: stop() and the destructor do nothing
		idle.stop();
	}
	Sink sink(true);
	MjpegDecodeThread t;
	EXPECT_EQ(t.start(0, kH, 1024, sink.callback(), "test"), -EINVAL);
	ASSERT_EQ(t.start(kW, kH, 64 * 1024, sink.callback(), "test"), 0);
	EXPECT_EQ(t.start(kW, kH, 64 * 1024, sink.callback(), "test"), -EBUSY);
	t.push(jpeg.data(), jpeg.size(), 1, 0);
	ASSERT_TRUE(sink.waitFrames(1));
	t.push(jpeg.data(), jpeg.size(), 2, 0); // pending while the callback holds
	std::atomic<bool> stopped { false };
	std::thread releaser([&] {
		std::this_thread::sleep_for(std::chrono::milliseconds(100));
		EXPECT_FALSE(stopped.load()) << "stop() returned while the callback was running";
		sink.release();
	});
	t.stop();
	stopped = true;
	releaser.join();
	t.stop(); // twice is harmless
	EXPECT_EQ(sink.frames().size(), 1u) << "the pending frame was decoded after stop()";
	EXPECT_EQ(t.stats().delivered, 1u);

	Sink again;
	ASSERT_EQ(t.start(kW, kH, 64 * 1024, again.callback(), "test"), 0);
	EXPECT_EQ(t.stats().delivered, 0u);
	t.push(jpeg.data(), jpeg.size(), 3, 0);
	ASSERT_TRUE(again.waitFrames(1));
	EXPECT_EQ(again.frames()[0].sequence, 3u);
	// The destructor stops the running thread.
}
