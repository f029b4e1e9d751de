// Per-frame cost of the capture path on replayed 1280x720 buffers (the kernel
// guest measures the live path on vivid, see tests/kernel), beside what an OpenCV
// cv::VideoCapture read costs for the same buffers (YUYV -> BGR -> grey, imdecode).
// Target: <= 1 ms per 720p frame on the capture thread.
//
//   YUYV, NV12     what the capture thread does after DQBUF: convert (YUYV) or
//                  wrap (NV12), hand the borrowed view to the callback.
//   MJPEG capture  what the capture thread does for MJPEG: copy the compressed
//                  frame into the decode thread's slot and hand it over (the
//                  decode thread runs meanwhile, as it does live).
//   MJPEG decode   what the decode thread does per frame: decode to grey, wrap,
//                  call the callback. Beside it, the same decode with the fast
//                  integer IDCT and to BGR (the cost of chroma, which the grey
//                  decode skips).
//
// The MJPEG frame stands for what a UVC webcam sends at 720p: colour, sensor
// noise, 4:2:2 chroma subsampling, quality 85 (80 and 90 for the decode too).
// Medians: --benchmark_repetitions=9 --benchmark_report_aggregates_only=true.

#include <benchmark/benchmark.h>

#include <cstdlib>
#include <filesystem>
#include <functional>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <turbojpeg.h>

#include "frame.h"
#include "mjpeg_decode_thread.h"
#include "mjpeg_decoder.h"
#include "v4l2_format.h"

using namespace calibd;

namespace {

constexpr int kW = 1280, kH = 720;

// A 720p grey frame from the bundled chessboard images (resized), or a synthetic board.
cv::Mat sourceGrey()
{
	const char *env = std::getenv("CALIBD_TEST_DATA"); // the kernel guest has its own copy
	const std::string dir = env ? env : CALIBD_TEST_DATA;
	cv::Mat g = cv::imread(dir + "/opencv-left/left01.jpg", cv::IMREAD_GRAYSCALE);
	if (g.empty()) {
		g.create(kH, kW, CV_8UC1);
		for (int y = 0; y < kH; ++y)
			for (int x = 0; x < kW; ++x)
				g.at<uint8_t>(y, x) = ((x / 64 + y / 64) % 2) ? 30 : 220;
		return g;
	}
	cv::Mat out;
	cv::resize(g, out, cv::Size(kW, kH), 0, 0, cv::INTER_LINEAR);
	return out;
}

std::vector<uint8_t> yuyvBuffer()
{
	const cv::Mat g = sourceGrey();
	std::vector<uint8_t> buf(size_t(kW) * kH * 2);
	for (int y = 0; y < kH; ++y)
		for (int x = 0; x < kW; ++x) {
			buf[(size_t(y) * kW + x) * 2] = g.at<uint8_t>(y, x);
			buf[(size_t(y) * kW + x) * 2 + 1] = 128;
		}
	return buf;
}

// The grey board as a webcam sees it: a colour cast that changes across the frame
// (so the chroma planes carry something) and sensor noise in every channel (what
// makes a real frame cost more to entropy-decode than a clean rendering).
const cv::Mat &webcamBgr()
{
	static const cv::Mat bgr = [] {
		cv::Mat grey;
		sourceGrey().convertTo(grey, CV_32F);
		cv::Mat gx(kH, kW, CV_32F), gy(kH, kW, CV_32F);
		for (int y = 0; y < kH; ++y)
			for (int x = 0; x < kW; ++x) {
				gx.at<float>(y, x) = float(x) / kW;
				gy.at<float>(y, x) = float(y) / kH;
			}
		std::vector<cv::Mat> ch = { grey.mul(0.85 + 0.1 * gy), grey.clone(), grey.mul(1.05 + 0.1 * gx) };
		cv::RNG rng(20240601);
		for (cv::Mat &c : ch) {
			cv::Mat noise(kH, kW, CV_32F);
			rng.fill(noise, cv::RNG::NORMAL, 0.0, 1.5);
			c += noise;
		}
		cv::Mat merged, out;
		cv::merge(ch, merged);
		merged.convertTo(out, CV_8UC3);
		return out;
	}();
	return bgr;
}

// libjpeg-turbo encodes as UVC cameras do (4:2:2); OpenCV 4.6's imencode offers only 4:2:0.
std::vector<uint8_t> mjpegBuffer(int quality = 85)
{
	const cv::Mat &bgr = webcamBgr();
	tjhandle h = tjInitCompress();
	unsigned char *out = nullptr;
	unsigned long size = 0;
	std::vector<uint8_t> jpeg;
	if (h && tjCompress2(h, bgr.data, kW, static_cast<int>(bgr.step), kH, TJPF_BGR, &out, &size, TJSAMP_422,
			     quality, 0) == 0)
		jpeg.assign(out, out + size);
	tjFree(out);
	if (h)
		tjDestroy(h);
	return jpeg;
}

void jpegCounters(benchmark::State &state, const std::vector<uint8_t> &jpeg, int quality)
{
	state.counters["jpeg_kB"] = static_cast<double>(jpeg.size()) / 1000.0;
	state.counters["q"] = quality;
}

// What the driver does after DQBUF: convert into the preallocated buffer, wrap a
// borrowed view into the preallocated Frame, hand it to the callback.
void BM_CalibdYuyv720p(benchmark::State &state)
{
	const auto buf = yuyvBuffer();
	std::vector<uint8_t> grey(size_t(kW) * kH);
	Frame frame;
	uint64_t sum = 0;
	std::function<void(const Frame &)> callback = [&](const Frame &f) { sum += f.grey.data[0]; };
	for (auto _ : state) {
		yuyvToGrey(buf.data(), kW * 2, kW, kH, grey.data());
		frame.grey = cv::Mat(kH, kW, CV_8UC1, grey.data(), kW);
		frame.format = PixelFormat::YUYV;
		callback(frame);
	}
	benchmark::DoNotOptimize(sum);
}
BENCHMARK(BM_CalibdYuyv720p)->Unit(benchmark::kMicrosecond);

void BM_CalibdNv12View720p(benchmark::State &state)
{
	std::vector<uint8_t> nv12(size_t(kW) * kH * 3 / 2, 128);
	Frame frame;
	uint64_t sum = 0;
	std::function<void(const Frame &)> callback = [&](const Frame &f) { sum += f.grey.data[0]; };
	for (auto _ : state) {
		frame.grey = cv::Mat(kH, kW, CV_8UC1, nv12.data(), kW);
		callback(frame);
	}
	benchmark::DoNotOptimize(sum);
}
BENCHMARK(BM_CalibdNv12View720p)->Unit(benchmark::kMicrosecond);

// The MJPEG capture thread's share: copy into the decode slot and hand over, with
// the decode thread decoding the newest frame meanwhile. Pushed back to back, far
// faster than 30 fps, so most frames are replaced before they are decoded; the
// counters say how many of each. The slot is as large as a uvcvideo MJPEG buffer
// at 720p (width x height x 2).
void BM_CalibdMjpegCapture720p(benchmark::State &state)
{
	const auto jpeg = mjpegBuffer();
	// Four buffers, as the driver queues, so the copy does not always read from cache.
	const size_t bufferBytes = size_t(kW) * kH * 2;
	std::vector<std::vector<uint8_t>> v4l2Buffers(4, std::vector<uint8_t>(bufferBytes));
	for (auto &b : v4l2Buffers)
		std::copy(jpeg.begin(), jpeg.end(), b.begin());
	MjpegDecodeThread decodeThread;
	uint64_t sum = 0;
	if (decodeThread.start(kW, kH, bufferBytes, [&](const Frame &f) { sum += f.grey.data[0]; }, "bench") < 0) {
		state.SkipWithError("decode thread did not start");
		return;
	}
	uint64_t sequence = 0;
	for (auto _ : state) {
		decodeThread.push(v4l2Buffers[sequence % 4].data(), jpeg.size(), sequence, 0);
		++sequence;
	}
	decodeThread.stop();
	const MjpegDecodeThread::Stats st = decodeThread.stats();
	if (st.corrupt)
		state.SkipWithError("corrupt frames on the decode thread");
	benchmark::DoNotOptimize(sum);
	state.counters["decoded"] = static_cast<double>(st.decoded);
	state.counters["replaced"] = static_cast<double>(st.replaced);
	jpegCounters(state, jpeg, 85);
}
BENCHMARK(BM_CalibdMjpegCapture720p)->Unit(benchmark::kMicrosecond);

// The MJPEG decode thread's work per frame: decode to grey (chroma skipped), wrap, callback.
void BM_CalibdMjpegDecode720p(benchmark::State &state)
{
	const int quality = static_cast<int>(state.range(0));
	const auto jpeg = mjpegBuffer(quality);
	std::vector<uint8_t> grey(size_t(kW) * kH);
	MjpegDecoder dec;
	Frame frame;
	uint64_t sum = 0;
	std::function<void(const Frame &)> callback = [&](const Frame &f) { sum += f.grey.data[0]; };
	for (auto _ : state) {
		if (dec.decodeToGrey(jpeg.data(), jpeg.size(), kW, kH, grey.data(), kW) < 0) {
			state.SkipWithError(dec.lastError().c_str());
			break;
		}
		frame.grey = cv::Mat(kH, kW, CV_8UC1, grey.data(), kW);
		callback(frame);
	}
	benchmark::DoNotOptimize(sum);
	jpegCounters(state, jpeg, quality);
}
BENCHMARK(BM_CalibdMjpegDecode720p)->Arg(85)->Arg(80)->Arg(90)->Unit(benchmark::kMicrosecond);

// Decode variants on the same frame, to see what is left to gain in the decode:
// grey with the fast (less accurate) integer IDCT, and BGR, which decodes chroma too.
void BM_TurboJpegVariant720p(benchmark::State &state)
{
	const bool bgr = state.range(0) == 1;
	const auto jpeg = mjpegBuffer();
	std::vector<uint8_t> out(size_t(kW) * kH * 3);
	tjhandle h = tjInitDecompress();
	for (auto _ : state) {
		if (tjDecompress2(h, jpeg.data(), jpeg.size(), out.data(), kW, bgr ? kW * 3 : kW, kH,
				  bgr ? TJPF_BGR : TJPF_GRAY, bgr ? 0 : TJFLAG_FASTDCT) != 0) {
			state.SkipWithError(tjGetErrorStr2(h));
			break;
		}
		benchmark::DoNotOptimize(out.data());
	}
	tjDestroy(h);
	state.SetLabel(bgr ? "BGR, accurate IDCT" : "grey, fast IDCT");
	jpegCounters(state, jpeg, 85);
}
BENCHMARK(BM_TurboJpegVariant720p)->Arg(0)->Arg(1)->Unit(benchmark::kMicrosecond);

// cv::VideoCapture's default read of a YUYV device: YUYV -> BGR, then the caller's BGR -> grey.
void BM_OpenCvCaptureYuyv720p(benchmark::State &state)
{
	auto buf = yuyvBuffer();
	const cv::Mat yuyv(kH, kW, CV_8UC2, buf.data());
	cv::Mat bgr, grey;
	for (auto _ : state) {
		cv::cvtColor(yuyv, bgr, cv::COLOR_YUV2BGR_YUYV);
		cv::cvtColor(bgr, grey, cv::COLOR_BGR2GRAY);
		benchmark::DoNotOptimize(grey.data);
	}
}
BENCHMARK(BM_OpenCvCaptureYuyv720p)->Unit(benchmark::kMicrosecond);

// The cheapest OpenCV route to grey from YUYV, for comparison with ours.
void BM_OpenCvYuyvToGrey720p(benchmark::State &state)
{
	auto buf = yuyvBuffer();
	const cv::Mat yuyv(kH, kW, CV_8UC2, buf.data());
	cv::Mat grey;
	for (auto _ : state) {
		cv::cvtColor(yuyv, grey, cv::COLOR_YUV2GRAY_YUYV);
		benchmark::DoNotOptimize(grey.data);
	}
}
BENCHMARK(BM_OpenCvYuyvToGrey720p)->Unit(benchmark::kMicrosecond);

// cv::VideoCapture on an MJPEG device decodes to BGR; the caller converts to grey.
void BM_OpenCvCaptureMjpeg720p(benchmark::State &state)
{
	const auto jpeg = mjpegBuffer();
	cv::Mat grey;
	for (auto _ : state) {
		cv::Mat bgr = cv::imdecode(jpeg, cv::IMREAD_COLOR);
		cv::cvtColor(bgr, grey, cv::COLOR_BGR2GRAY);
		benchmark::DoNotOptimize(grey.data);
	}
	jpegCounters(state, jpeg, 85);
}
BENCHMARK(BM_OpenCvCaptureMjpeg720p)->Unit(benchmark::kMicrosecond);

// OpenCV's own decode straight to grey (libjpeg, also skips chroma).
void BM_OpenCvImdecodeGrey720p(benchmark::State &state)
{
	const auto jpeg = mjpegBuffer();
	cv::Mat grey;
	for (auto _ : state) {
		grey = cv::imdecode(jpeg, cv::IMREAD_GRAYSCALE);
		benchmark::DoNotOptimize(grey.data);
	}
	jpegCounters(state, jpeg, 85);
}
BENCHMARK(BM_OpenCvImdecodeGrey720p)->Unit(benchmark::kMicrosecond);

} // namespace

BENCHMARK_MAIN();
