// Format selection against fake capability lists and the grey conversions.
#include <gtest/gtest.h>

#include <numeric>

#include "v4l2_format.h"

using namespace calibd;

namespace {

FrameSizeDesc discrete(uint32_t w, uint32_t h, std::vector<double> fps)
{
	FrameSizeDesc s;
	s.minWidth = s.maxWidth = w;
	s.minHeight = s.maxHeight = h;
	s.fps = std::move(fps);
	return s;
}

// Like a typical UVC webcam: raw YUYV is slow at high resolution, MJPEG is fast.
std::vector<FormatDesc> webcam()
{
	return {
		{ kFourccYuyv, "YUYV 4:2:2", { discrete(640, 480, { 30, 15 }), discrete(1280, 720, { 10 }),
					       discrete(1920, 1080, { 5 }) } },
		{ kFourccMjpeg, "Motion-JPEG", { discrete(640, 480, { 30 }), discrete(1280, 720, { 30 }),
						 discrete(1920, 1080, { 30 }) } },
		{ makeFourcc('U', 'Y', 'V', 'Y'), "UYVY", { discrete(640, 480, { 30 }) } },
	};
}

} // namespace

TEST(V4l2Fourcc, RoundTripsNames)
{
	EXPECT_EQ(fourccToString(kFourccYuyv), "YUYV");
	EXPECT_EQ(fourccFromString("yuyv"), kFourccYuyv);
	EXPECT_EQ(fourccFromString("GRAY"), kFourccGrey);
	EXPECT_EQ(fourccFromString("MJPEG"), kFourccMjpeg);
	EXPECT_EQ(fourccFromString("nv12"), kFourccNv12);
	EXPECT_EQ(fourccFromString("RGB3"), 0u);
	EXPECT_TRUE(isSupportedFourcc(kFourccJpeg));
	EXPECT_FALSE(isSupportedFourcc(makeFourcc('U', 'Y', 'V', 'Y')));
	EXPECT_EQ(*pixelFormatFor(kFourccNv12), PixelFormat::NV12);
}

TEST(V4l2SelectFormat, NoRequestPrefersRawAtLargestSize)
{
	std::string error;
	auto c = selectFormat(webcam(), {}, &error);
	ASSERT_TRUE(c) << error;
	EXPECT_EQ(c->fourcc, kFourccYuyv);
	EXPECT_EQ(c->width, 1920u);
	EXPECT_EQ(c->height, 1080u);
	EXPECT_DOUBLE_EQ(c->fps, 5.0);
}

TEST(V4l2SelectFormat, GreyBeatsYuyvAtTheSameSize)
{
	auto offered = webcam();
	offered.push_back({ kFourccGrey, "Greyscale", { discrete(1920, 1080, { 5 }) } });
	auto c = selectFormat(offered, {}, nullptr);
	ASSERT_TRUE(c);
	EXPECT_EQ(c->fourcc, kFourccGrey);
}

TEST(V4l2SelectFormat, ExactSizeTakesFirstFormatInPreference)
{
	FormatRequest r;
	r.width = 1280;
	r.height = 720;
	auto c = selectFormat(webcam(), r, nullptr);
	ASSERT_TRUE(c);
	EXPECT_EQ(c->fourcc, kFourccYuyv);
	EXPECT_EQ(c->width, 1280u);
	EXPECT_DOUBLE_EQ(c->fps, 10.0);
}

TEST(V4l2SelectFormat, RateOnlyMjpegOffersFallsBackToMjpeg)
{
	FormatRequest r;
	r.width = 1280;
	r.height = 720;
	r.fps = 30;
	auto c = selectFormat(webcam(), r, nullptr);
	ASSERT_TRUE(c);
	EXPECT_EQ(c->fourcc, kFourccMjpeg);
	EXPECT_DOUBLE_EQ(c->fps, 30.0);
}

TEST(V4l2SelectFormat, WidthBoundPicksLargestWithin)
{
	FormatRequest r;
	r.width = 1300;
	auto c = selectFormat(webcam(), r, nullptr);
	ASSERT_TRUE(c);
	EXPECT_EQ(c->fourcc, kFourccYuyv);
	EXPECT_EQ(c->width, 1280u);
	EXPECT_EQ(c->height, 720u);
}

TEST(V4l2SelectFormat, ExplicitFormatIsHonoured)
{
	FormatRequest r;
	r.fourcc = kFourccMjpeg;
	auto c = selectFormat(webcam(), r, nullptr);
	ASSERT_TRUE(c);
	EXPECT_EQ(c->fourcc, kFourccMjpeg);
	EXPECT_EQ(c->width, 1920u);
}

TEST(V4l2SelectFormat, UnofferedSizeSaysWhatWasAskedAndOffered)
{
	FormatRequest r;
	r.width = 1234;
	r.height = 567;
	std::string error;
	EXPECT_FALSE(selectFormat(webcam(), r, &error));
	EXPECT_NE(error.find("1234x567"), std::string::npos) << error;
	EXPECT_NE(error.find("640x480"), std::string::npos) << error;
	EXPECT_NE(error.find("MJPG"), std::string::npos) << error;
	EXPECT_NE(error.find("not convertible: UYVY"), std::string::npos) << error;
	EXPECT_EQ(error.find('\n'), std::string::npos);
}

TEST(V4l2SelectFormat, UnofferedOrUnconvertibleFormatIsRefused)
{
	FormatRequest r;
	r.fourcc = kFourccNv12;
	std::string error;
	EXPECT_FALSE(selectFormat(webcam(), r, &error));
	EXPECT_NE(error.find("NV12 not offered"), std::string::npos) << error;

	r.fourcc = makeFourcc('U', 'Y', 'V', 'Y');
	EXPECT_FALSE(selectFormat(webcam(), r, &error));
	EXPECT_NE(error.find("cannot be converted"), std::string::npos) << error;

	std::vector<FormatDesc> onlyUyvy = { webcam()[2] };
	EXPECT_FALSE(selectFormat(onlyUyvy, {}, &error));
	EXPECT_NE(error.find("no format"), std::string::npos) << error;
}

TEST(V4l2SelectFormat, UnofferedRateIsRefused)
{
	FormatRequest r;
	r.width = 640;
	r.height = 480;
	r.fps = 7;
	std::string error;
	EXPECT_FALSE(selectFormat(webcam(), r, &error));
	EXPECT_NE(error.find("@7fps"), std::string::npos) << error;
}

TEST(V4l2SelectFormat, StepwiseRangesAreSearched)
{
	FrameSizeDesc range;
	range.minWidth = 16;
	range.maxWidth = 4096;
	range.stepWidth = 2;
	range.minHeight = 16;
	range.maxHeight = 2160;
	range.stepHeight = 2;
	std::vector<FormatDesc> offered = { { kFourccNv12, "NV12", { range } } };

	FormatRequest r;
	r.width = 640;
	r.height = 480;
	auto c = selectFormat(offered, r, nullptr);
	ASSERT_TRUE(c);
	EXPECT_EQ(c->width, 640u);

	r.width = 641; // off the step
	EXPECT_FALSE(selectFormat(offered, r, nullptr));

	FormatRequest bound;
	bound.width = 1001;
	bound.height = 701;
	bound.width = 1001;
	c = selectFormat(offered, FormatRequest{ 1001, 0, 0, 0 }, nullptr);
	ASSERT_TRUE(c);
	EXPECT_EQ(c->width, 1000u); // aligned down to the step
	EXPECT_EQ(c->height, 2160u);
}

TEST(V4l2SelectFormat, UnenumeratedSizesUseTheRequestOrCurrent)
{
	std::vector<FormatDesc> offered = { { kFourccYuyv, "YUYV", {} } };
	auto c = selectFormat(offered, {}, nullptr, 800, 600);
	ASSERT_TRUE(c);
	EXPECT_EQ(c->width, 800u);
	FormatRequest r;
	r.width = 320;
	r.height = 240;
	c = selectFormat(offered, r, nullptr, 800, 600);
	ASSERT_TRUE(c);
	EXPECT_EQ(c->width, 320u);
}

TEST(V4l2Convert, YuyvTakesTheYBytesAndHonoursStride)
{
	const uint32_t w = 6, h = 3, stride = 2 * w + 4; // padded lines
	std::vector<uint8_t> src(stride * h, 0xee);
	for (uint32_t y = 0; y < h; ++y)
		for (uint32_t x = 0; x < w; ++x) {
			src[y * stride + 2 * x] = static_cast<uint8_t>(10 * y + x); // Y
			src[y * stride + 2 * x + 1] = 128;                          // U/V
		}
	std::vector<uint8_t> grey(w * h, 0);
	yuyvToGrey(src.data(), stride, w, h, grey.data());
	for (uint32_t y = 0; y < h; ++y)
		for (uint32_t x = 0; x < w; ++x)
			EXPECT_EQ(grey[y * w + x], 10 * y + x) << x << "," << y;
}

TEST(V4l2Convert, MinimumFrameBytes)
{
	EXPECT_EQ(minimumFrameBytes(kFourccYuyv, 1280 * 2, 720), 1280u * 2 * 720);
	EXPECT_EQ(minimumFrameBytes(kFourccGrey, 1280, 720), 1280u * 720);
	EXPECT_EQ(minimumFrameBytes(kFourccNv12, 1280, 720), 1280u * 720 * 3 / 2);
	EXPECT_EQ(minimumFrameBytes(kFourccMjpeg, 0, 720), 0u);
}
