// fitPointSymmetry on drawn corners of a dense ChArUco board (markers 0.8 of
// the square, 4x4 bits), turned and defocused: it finds the corner where a
// saddle model cannot (the white corner of a square is narrower than the
// blur), and says "not symmetric" on an edge and "ill-posed" on a white bar.

#include <cmath>
#include <cstdint>

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

#include "point_symmetry.h"

using namespace calibd;

namespace {

constexpr double kMargin = 0.1;            // white between marker and square edge, squares
constexpr double kBorder = 0.8 / 6.0;      // marker border (one bit of 4 + 2), squares
constexpr double kZone = kMargin + kBorder; // symmetric out to here

// The board around one corner at the origin (u, v in squares): white squares
// with a marker at u*v > 0, black squares at u*v < 0, each marker's bits
// different (a bit pattern from the quadrant and the cell).
double boardAt(double u, double v)
{
	if (u * v < 0.0)
		return 30.0;
	const double a = std::abs(u), b = std::abs(v);
	if (a > 1.0 || b > 1.0)
		return 128.0;
	if (a < kMargin || b < kMargin || a > 1.0 - kMargin || b > 1.0 - kMargin)
		return 220.0;
	if (a < kZone || b < kZone || a > 1.0 - kZone || b > 1.0 - kZone)
		return 30.0;
	const int i = static_cast<int>((a - kZone) / kBorder), j = static_cast<int>((b - kZone) / kBorder);
	const uint32_t h = (static_cast<uint32_t>(i) * 73856093u) ^ (static_cast<uint32_t>(j) * 19349663u) ^
			   (u > 0.0 ? 83492791u : 0u);
	return (h >> 3) & 1u ? 220.0 : 30.0;
}

struct Drawn {
	cv::Mat image;
	cv::Point2d corner, dirP, dirQ;
};

// A 160x160 image of the corner at (80.3, 79.6), squares `square` px,
// turned by `angle`, blurred by a Gaussian of `blur` px, noise of 2 grey
// levels; 4x4 samples a pixel.
Drawn draw(double square, double angle, double blur)
{
	Drawn d;
	d.corner = { 80.3, 79.6 };
	const double c = std::cos(angle), s = std::sin(angle);
	d.dirP = { square * c, square * s };
	d.dirQ = { -square * s, square * c };
	cv::Mat f(160, 160, CV_32F);
	for (int y = 0; y < f.rows; ++y)
		for (int x = 0; x < f.cols; ++x) {
			double sum = 0.0;
			for (int k = 0; k < 16; ++k) {
				const double px = x + (k % 4 + 0.5) / 4.0 - 0.5 - d.corner.x;
				const double py = y + (k / 4 + 0.5) / 4.0 - 0.5 - d.corner.y;
				sum += boardAt((c * px + s * py) / square, (-s * px + c * py) / square);
			}
			f.at<float>(y, x) = static_cast<float>(sum / 16.0);
		}
	if (blur > 0.0)
		cv::GaussianBlur(f, f, cv::Size(0, 0), blur);
	cv::Mat noise(f.size(), CV_32F);
	cv::RNG(7).fill(noise, cv::RNG::NORMAL, 0.0, 2.0); // sensor noise, grey levels
	f += noise;
	f.convertTo(d.image, CV_8U);
	return d;
}

double zoneFor(double square)
{
	return kZone - 1.5 / square;
}

} // namespace

TEST(PointSymmetry, FindsADefocusedDenseChArUcoCorner)
{
	for (const double blur : { 0.8, 3.0, 6.0 }) {
		const Drawn d = draw(60.0, 0.5, blur);
		cv::Point2f at(static_cast<float>(d.corner.x + 3.0), static_cast<float>(d.corner.y - 2.0));
		PointSymmetry fit;
		ASSERT_TRUE(fitPointSymmetry(d.image, d.dirP, d.dirQ, zoneFor(60.0), 15.0, &at, &fit)) << blur;
		printf("blur %.1f px: error %.3f px, asymmetry %.3f, conditioning %.2f, contrast %.1f\n", blur,
		       cv::norm(cv::Point2d(at) - d.corner), fit.asymmetry, fit.conditioning, fit.contrast);
		EXPECT_LT(cv::norm(cv::Point2d(at) - d.corner), 0.05) << blur;
		EXPECT_LT(fit.asymmetry, 0.05) << blur;
		EXPECT_GT(fit.conditioning, 0.1) << blur;
	}
}

TEST(PointSymmetry, SaysAnEdgeIsNoCentre)
{
	cv::Mat edge(100, 100, CV_8U, cv::Scalar(30));
	edge.colRange(50, 100).setTo(220);
	cv::GaussianBlur(edge, edge, cv::Size(0, 0), 1.0);
	cv::Point2f at(49.5f, 50.0f);
	PointSymmetry fit;
	fitPointSymmetry(edge, { 40.0, 0.0 }, { 0.0, 40.0 }, 0.2, 10.0, &at, &fit);
	EXPECT_GT(fit.asymmetry, 1.5);
}

TEST(PointSymmetry, SaysABarOfWhiteIsIllPosed)
{
	// The white between a marker and a square, away from the corner: the image
	// is symmetric about every point of the bar's middle line.
	const Drawn d = draw(60.0, 0.0, 1.0);
	cv::Point2f at(static_cast<float>(d.corner.x - 25.0), static_cast<float>(d.corner.y - 0.5 * kMargin * 60.0));
	PointSymmetry fit;
	fitPointSymmetry(d.image, d.dirP, d.dirQ, 0.12, 1.0, &at, &fit);
	EXPECT_LT(fit.conditioning, 0.05);
}

TEST(PointSymmetry, RefusesARegionOutsideTheImage)
{
	const Drawn d = draw(60.0, 0.3, 1.0);
	cv::Point2f at(5.0f, 80.0f);
	PointSymmetry fit;
	EXPECT_FALSE(fitPointSymmetry(d.image, d.dirP, d.dirQ, zoneFor(60.0), 5.0, &at, &fit));
	EXPECT_EQ(at, cv::Point2f(5.0f, 80.0f));
}
