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
// levels; 4x4 samples a pixel. With a slant h (1/px) the board is seen in
// perspective: the image offset p from the corner shows board point
// M p / (1 + h.p), M the turn and scale.
Drawn draw(double square, double angle, double blur, cv::Vec2d slant = {})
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
				const double w = square * (1.0 + slant[0] * px + slant[1] * py);
				sum += boardAt((c * px + s * py) / w, (-s * px + c * py) / w);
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
		ASSERT_TRUE(fitPointSymmetry(d.image, d.dirP, d.dirQ, {}, zoneFor(60.0), 15.0, &at, &fit)) << blur;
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
	fitPointSymmetry(edge, { 40.0, 0.0 }, { 0.0, 40.0 }, {}, 0.2, 10.0, &at, &fit);
	EXPECT_GT(fit.asymmetry, 1.5);
}

TEST(PointSymmetry, SaysABarOfWhiteIsIllPosed)
{
	// The white between a marker and a square, away from the corner: the image
	// is symmetric about every point of the bar's middle line.
	const Drawn d = draw(60.0, 0.0, 1.0);
	cv::Point2f at(static_cast<float>(d.corner.x - 25.0), static_cast<float>(d.corner.y - 0.5 * kMargin * 60.0));
	PointSymmetry fit;
	fitPointSymmetry(d.image, d.dirP, d.dirQ, {}, 0.12, 1.0, &at, &fit);
	EXPECT_LT(fit.conditioning, 0.05);
}

TEST(PointSymmetry, RefusesARegionOutsideTheImage)
{
	const Drawn d = draw(60.0, 0.3, 1.0);
	cv::Point2f at(5.0f, 80.0f);
	PointSymmetry fit;
	EXPECT_FALSE(fitPointSymmetry(d.image, d.dirP, d.dirQ, {}, zoneFor(60.0), 5.0, &at, &fit));
	EXPECT_EQ(at, cv::Point2f(5.0f, 80.0f));
}

// The board-to-image homography of draw()'s slanted board, corner at board (0, 0).
cv::Matx33d slantedHomography(const Drawn &d, double square, double angle, cv::Vec2d slant)
{
	const double c = std::cos(angle) / square, s = std::sin(angle) / square;
	const cv::Matx33d toBoard(c, s, 0.0, -s, c, 0.0, slant[0], slant[1], 1.0);
	const cv::Matx33d shift(1.0, 0.0, -d.corner.x, 0.0, 1.0, -d.corner.y, 0.0, 0.0, 1.0);
	return (toBoard * shift).inv();
}

TEST(PointSymmetry, PerspectiveGradientPairsTheOffsets)
{
	const cv::Matx33d H(1.2, 0.1, 30.0, -0.2, 0.9, 40.0, 0.004, -0.003, 1.0);
	const cv::Point2d b(5.0, -3.0);
	const cv::Vec2d g = perspectiveGradient(H, b);
	auto map = [&](cv::Point2d p) {
		const cv::Vec3d q = H * cv::Vec3d(p.x, p.y, 1.0);
		return cv::Point2d(q[0] / q[2], q[1] / q[2]);
	};
	const cv::Point2d c = map(b);
	for (const cv::Point2d x : { cv::Point2d(0.7, 0.2), cv::Point2d(-0.4, 0.9), cv::Point2d(2.0, -1.5) }) {
		const cv::Point2d dPlus = map(b + x) - c, dMinus = map(b - x) - c;
		// The pair of fitPointSymmetry: one offset from the other.
		// dPlus = d / (1 + g.d): d = dPlus / (1 - g.dPlus).
		const cv::Point2d d = dPlus * (1.0 / (1.0 - (g[0] * dPlus.x + g[1] * dPlus.y)));
		EXPECT_LT(cv::norm(dMinus - (-d * (1.0 / (1.0 - (g[0] * d.x + g[1] * d.y))))), 1e-9);
	}
}

TEST(PointSymmetry, SlantedCornerFoundWithItsPerspective)
{
	constexpr double kSquare = 30.0, kAngle = 0.3;
	const cv::Vec2d slant(0.008, 0.004); // the square's scale changes by a quarter across it
	const Drawn d = draw(kSquare, kAngle, 1.0, slant);
	const cv::Vec2d g = perspectiveGradient(slantedHomography(d, kSquare, kAngle, slant), { 0.0, 0.0 });
	auto errorWith = [&](cv::Vec2d perspective) {
		cv::Point2f at(static_cast<float>(d.corner.x + 1.0), static_cast<float>(d.corner.y - 0.5));
		PointSymmetry fit;
		EXPECT_TRUE(fitPointSymmetry(d.image, d.dirP, d.dirQ, perspective, zoneFor(kSquare), 5.0, &at, &fit));
		return cv::norm(cv::Point2d(at) - d.corner);
	};
	const double with = errorWith(g), without = errorWith({});
	printf("slanted corner: error %.4f px with the perspective, %.4f px without\n", with, without);
	EXPECT_LT(with, 0.03);
	EXPECT_LT(with, 0.75 * without);
}
