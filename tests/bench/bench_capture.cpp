// Per-frame cost of the capture path's conversion step on replayed 1280x720
// buffers (the kernel guest measures the live path on vivid, see tests/kernel):
// YUYV -> grey and MJPEG -> grey as calibd does them, beside what an OpenCV
// cv::VideoCapture read costs for the same buffers (YUYV -> BGR -> grey, imdecode).
// Target: <= 1 ms per 720p frame.

#include <benchmark/benchmark.h>

#include <cstdlib>
#include <filesystem>
#include <functional>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "frame.h"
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

std::vector<uint8_t> mjpegBuffer()
{
	cv::Mat bgr;
	cv::cvtColor(sourceGrey(), bgr, cv::COLOR_GRAY2BGR); // webcams send colour JPEG
	std::vector<uint8_t> jpeg;
	cv::imencode(".jpg", bgr, jpeg, { cv::IMWRITE_JPEG_QUALITY, 85 });
	return jpeg;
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
	state.SetLabel("us/frame = real_time");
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

void BM_CalibdMjpeg720p(benchmark::State &state)
{
	const auto jpeg = mjpegBuffer();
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
	state.counters["jpeg_bytes"] = static_cast<double>(jpeg.size());
}
BENCHMARK(BM_CalibdMjpeg720p)->Unit(benchmark::kMicrosecond);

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
}
BENCHMARK(BM_OpenCvCaptureMjpeg720p)->Unit(benchmark::kMicrosecond);

} // namespace

BENCHMARK_MAIN();
