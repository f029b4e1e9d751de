// MJPEG decoding straight to grey, and corrupt frames.
#include <gtest/gtest.h>

#include <cerrno>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "mjpeg_decoder.h"

using namespace calibd;

namespace {

cv::Mat chessboard(int w, int h)
{
	cv::Mat img(h, w, CV_8UC3);
	for (int y = 0; y < h; ++y)
		for (int x = 0; x < w; ++x) {
			const bool black = ((x / 40) + (y / 40)) % 2;
			img.at<cv::Vec3b>(y, x) = black ? cv::Vec3b(20, 30, 40) : cv::Vec3b(200, 220, 240);
		}
	return img;
}

std::vector<uint8_t> encode(const cv::Mat &img)
{
	std::vector<uint8_t> jpeg;
	cv::imencode(".jpg", img, jpeg, { cv::IMWRITE_JPEG_QUALITY, 90 });
	return jpeg;
}

} // namespace

TEST(MjpegDecoder, DecodesColourJpegToItsLuma)
{
	const cv::Mat img = chessboard(320, 240);
	const auto jpeg = encode(img);
	MjpegDecoder dec;
	ASSERT_TRUE(dec.isValid());
	cv::Mat grey(240, 320, CV_8UC1, cv::Scalar(0));
	ASSERT_EQ(dec.decodeToGrey(jpeg.data(), jpeg.size(), 320, 240, grey.data, grey.step), 0) << dec.lastError();
	const cv::Mat reference = cv::imdecode(jpeg, cv::IMREAD_GRAYSCALE);
	ASSERT_EQ(reference.size(), grey.size());
	EXPECT_LE(cv::norm(grey, reference, cv::NORM_INF), 1.0);
	// And it is the chessboard: dark and bright squares where they belong.
	EXPECT_LT(grey.at<uint8_t>(60, 20), 80);
	EXPECT_GT(grey.at<uint8_t>(20, 20), 180);
}

TEST(MjpegDecoder, HonoursTheDestinationStride)
{
	cv::Mat greyIn;
	cv::cvtColor(chessboard(160, 120), greyIn, cv::COLOR_BGR2GRAY);
	const auto jpeg = encode(greyIn);
	std::vector<uint8_t> buf(200 * 120, 0x55);
	MjpegDecoder dec;
	ASSERT_EQ(dec.decodeToGrey(jpeg.data(), jpeg.size(), 160, 120, buf.data(), 200), 0) << dec.lastError();
	for (int y = 0; y < 120; ++y)
		for (int x = 160; x < 200; ++x)
			ASSERT_EQ(buf[y * 200 + x], 0x55) << "padding overwritten at " << x << "," << y;
	const cv::Mat view(120, 160, CV_8UC1, buf.data(), 200);
	EXPECT_LE(cv::norm(view, cv::imdecode(jpeg, cv::IMREAD_GRAYSCALE), cv::NORM_INF), 1.0);
}

TEST(MjpegDecoder, CorruptFramesAreRefusedNotCrashed)
{
	const auto jpeg = encode(chessboard(320, 240));
	MjpegDecoder dec;
	std::vector<uint8_t> grey(320 * 240);

	// Truncated mid-scan.
	EXPECT_EQ(dec.decodeToGrey(jpeg.data(), jpeg.size() / 2, 320, 240, grey.data(), 320), -EINVAL);
	EXPECT_NE(dec.lastError().find("JPEG"), std::string::npos) << dec.lastError();

	// Not a JPEG at all.
	std::vector<uint8_t> garbage(4096);
	for (size_t i = 0; i < garbage.size(); ++i)
		garbage[i] = static_cast<uint8_t>(i * 2654435761u >> 24);
	EXPECT_EQ(dec.decodeToGrey(garbage.data(), garbage.size(), 320, 240, grey.data(), 320), -EINVAL);

	// Header destroyed after the SOI marker.
	std::vector<uint8_t> broken = jpeg;
	for (size_t i = 2; i < 64 && i < broken.size(); ++i)
		broken[i] = 0xff;
	EXPECT_EQ(dec.decodeToGrey(broken.data(), broken.size(), 320, 240, grey.data(), 320), -EINVAL);

	// A frame of another size than the stream.
	EXPECT_EQ(dec.decodeToGrey(jpeg.data(), jpeg.size(), 640, 480, grey.data(), 640), -EINVAL);
	EXPECT_NE(dec.lastError().find("320x240"), std::string::npos) << dec.lastError();

	EXPECT_EQ(dec.decodeToGrey(nullptr, 0, 320, 240, grey.data(), 320), -EINVAL);

	// And the decoder still works afterwards.
	EXPECT_EQ(dec.decodeToGrey(jpeg.data(), jpeg.size(), 320, 240, grey.data(), 320), 0) << dec.lastError();
}
