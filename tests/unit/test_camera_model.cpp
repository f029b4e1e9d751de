#include <chrono>
#include <random>

#include <gtest/gtest.h>
#include <opencv2/calib3d.hpp>

#include "camera_model.h"
#include "time_scale.h"

using namespace calibd;

namespace {

CameraModel randomModel(std::mt19937 &rng, bool withSkew)
{
	auto u = [&](double lo, double hi) { return std::uniform_real_distribution<double>(lo, hi)(rng); };
	CameraModel m;
	m.imageSize = { 1280, 720 };
	m.params[CameraModel::Fx] = u(300.0, 2000.0);
	m.params[CameraModel::Fy] = m.params[CameraModel::Fx] * u(0.95, 1.05);
	m.params[CameraModel::Cx] = u(500.0, 780.0);
	m.params[CameraModel::Cy] = u(260.0, 460.0);
	m.params[CameraModel::Skew] = withSkew ? u(-2.0, 2.0) : 0.0;
	m.params[CameraModel::K1] = u(-0.5, 0.5);
	m.params[CameraModel::K2] = u(-0.3, 0.3);
	m.params[CameraModel::P1] = u(-0.01, 0.01);
	m.params[CameraModel::P2] = u(-0.01, 0.01);
	m.params[CameraModel::K3] = u(-0.1, 0.1);
	return m;
}

// Realistic lenses: moderate barrel or pincushion whose radial curve keeps
// rising (slope > 0.3) out to beyond the image corners, as a real lens's does.
CameraModel realisticModel(std::mt19937 &rng)
{
	auto u = [&](double lo, double hi) { return std::uniform_real_distribution<double>(lo, hi)(rng); };
	for (;;) {
		CameraModel m = randomModel(rng, false);
		m.params[CameraModel::Fx] = u(700.0, 1400.0);
		m.params[CameraModel::Fy] = m.params[CameraModel::Fx] * u(0.98, 1.02);
		m.params[CameraModel::K1] = u(-0.35, 0.15);
		m.params[CameraModel::K2] = u(-0.05, 0.12);
		m.params[CameraModel::P1] = u(-0.002, 0.002);
		m.params[CameraModel::P2] = u(-0.002, 0.002);
		m.params[CameraModel::K3] = u(-0.02, 0.02);
		const double cornerR = 1.1 * std::hypot(std::max(m.cx(), 1280 - m.cx()) / m.fx(),
							 std::max(m.cy(), 720 - m.cy()) / m.fy());
		bool ok = true;
		for (double r = 0.0; ok; r += 0.005) {
			const double s = r * r;
			const double slope = 1 + s * (3 * m.params[CameraModel::K1] + s * (5 * m.params[CameraModel::K2] +
										 s * 7 * m.params[CameraModel::K3]));
			const double rd = r * (1 + s * (m.params[CameraModel::K1] +
							s * (m.params[CameraModel::K2] + s * m.params[CameraModel::K3])));
			ok = slope > 0.3;
			if (rd > cornerR)
				break;
		}
		if (ok)
			return m;
	}
}

} // namespace

TEST(CameraModel, OpenCvMatrixRoundTrip)
{
	const cv::Matx33d K(910.5, 0.7, 641.2, 0.0, 905.25, 359.5, 0.0, 0.0, 1.0);
	const CameraModel m = CameraModel::fromOpenCv(K, { -0.25, 0.08, 0.001, -0.0005, -0.01 }, { 1280, 720 });
	EXPECT_EQ(m.fx(), 910.5);
	EXPECT_EQ(m.fy(), 905.25);
	EXPECT_EQ(m.cx(), 641.2);
	EXPECT_EQ(m.cy(), 359.5);
	EXPECT_EQ(m.skew(), 0.7);
	const auto d = m.distortion();
	EXPECT_EQ(d[0], -0.25);
	EXPECT_EQ(d[1], 0.08);
	EXPECT_EQ(d[2], 0.001);
	EXPECT_EQ(d[3], -0.0005);
	EXPECT_EQ(d[4], -0.01);
	EXPECT_EQ(m.imageSize, cv::Size(1280, 720));
	const cv::Matx33d K2 = m.cameraMatrix();
	for (int i = 0; i < 9; ++i)
		EXPECT_EQ(K2.val[i], K.val[i]);
}

TEST(CameraModel, ProjectMatchesOpenCv)
{
	std::mt19937 rng(1);
	auto u = [&](double lo, double hi) { return std::uniform_real_distribution<double>(lo, hi)(rng); };
	double worst = 0.0;
	for (int trial = 0; trial < 200; ++trial) {
		const CameraModel m = randomModel(rng, false);
		std::vector<cv::Point3d> pts;
		for (int i = 0; i < 50; ++i) {
			const double z = u(0.3, 5.0);
			pts.emplace_back(u(-0.8, 0.8) * z, u(-0.6, 0.6) * z, z);
		}
		const auto d = m.distortion();
		std::vector<cv::Point2d> ref;
		cv::projectPoints(pts, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), m.cameraMatrix(),
				  std::vector<double>(d.begin(), d.end()), ref);
		for (size_t i = 0; i < pts.size(); ++i) {
			const cv::Point2d p = m.project(pts[i]);
			worst = std::max({ worst, std::abs(p.x - ref[i].x), std::abs(p.y - ref[i].y) });
		}
	}
	EXPECT_LT(worst, 1e-9);
}

TEST(CameraModel, SkewEntersAsInTheModel)
{
	std::mt19937 rng(2);
	const CameraModel m = randomModel(rng, true);
	CameraModel noSkew = m;
	noSkew.params[CameraModel::Skew] = 0.0;
	// u = fx xd + s yd + cx: the skew adds s * yd, and yd = (v - cy) / fy.
	const cv::Point2d a = m.projectNormalized({ 0.3, -0.2 });
	const cv::Point2d b = noSkew.projectNormalized({ 0.3, -0.2 });
	EXPECT_DOUBLE_EQ(a.y, b.y);
	EXPECT_NEAR(a.x - b.x, m.skew() * (a.y - m.cy()) / m.fy(), 1e-9);
	// project() of a camera point equals projectNormalized() of x/z, y/z.
	const cv::Point2d c = m.project({ 0.6, -0.4, 2.0 });
	EXPECT_NEAR(c.x, a.x, 1e-12);
	EXPECT_NEAR(c.y, a.y, 1e-12);
}

TEST(CameraModel, UndistortInvertsProjectOverTheImage)
{
	std::mt19937 rng(3);
	double worstXy = 0.0, worstPx = 0.0;
	int points = 0;
	for (int trial = 0; trial < 30; ++trial) {
		const CameraModel m = realisticModel(rng);
		for (int v = 0; v < m.imageSize.height; v += 20) {
			for (int u = 0; u < m.imageSize.width; u += 20) {
				cv::Point2d xy;
				ASSERT_TRUE(m.undistort({ double(u), double(v) }, &xy)) << "pixel " << u << "," << v;
				const cv::Point2d uv = m.projectNormalized(xy);
				worstPx = std::max({ worstPx, std::abs(uv.x - u), std::abs(uv.y - v) });
				cv::Point2d xy2;
				ASSERT_TRUE(m.undistort(uv, &xy2));
				worstXy = std::max({ worstXy, std::abs(xy2.x - xy.x), std::abs(xy2.y - xy.y) });
				++points;
			}
		}
		// And the other way: a normalized point that lands in the image comes back.
		for (int i = 0; i < 500; ++i) {
			cv::Point2d xy0;
			ASSERT_TRUE(m.undistort({ std::uniform_real_distribution<double>(0, 1279)(rng),
						  std::uniform_real_distribution<double>(0, 719)(rng) },
						&xy0));
			const cv::Point2d xyIn(xy0.x * 0.999, xy0.y * 1.001);
			cv::Point2d back;
			ASSERT_TRUE(m.undistort(m.projectNormalized(xyIn), &back));
			worstXy = std::max({ worstXy, std::abs(back.x - xyIn.x), std::abs(back.y - xyIn.y) });
		}
	}
	EXPECT_GT(points, 1000);
	EXPECT_LT(worstXy, 1e-9);
	EXPECT_LT(worstPx, 1e-7);
}

TEST(CameraModel, UndistortReportsFailureWithoutHanging)
{
	// Strong barrel: the radial curve r (1 + k1 r^2) peaks at r = 1/sqrt(3|k1|),
	// distorted radius 0.497; pixels farther out have no preimage.
	CameraModel m = CameraModel::fromOpenCv(cv::Matx33d(800, 0, 640, 0, 800, 360, 0, 0, 1), { -0.6, 0, 0, 0, 0 },
						{ 1280, 720 });
	const double rdMax = (1.0 / std::sqrt(1.8)) * (1.0 - 0.6 / 1.8);
	const auto t0 = std::chrono::steady_clock::now();
	int refused = 0, total = 0;
	for (double r = rdMax * 1.05; r < 3.0; r += 0.05) {
		for (int k = 0; k < 16; ++k) {
			const double a = k * 2.0 * M_PI / 16.0;
			cv::Point2d xy;
			const bool ok = m.undistort({ 640 + 800 * r * std::cos(a), 360 + 800 * r * std::sin(a) }, &xy);
			refused += ok ? 0 : 1;
			++total;
		}
	}
	const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
	EXPECT_EQ(refused, total);
	EXPECT_LT(ms, calibd::test::scaled(5000.0)); // bounded iterations: no hang
	// Inside the invertible region it still works.
	cv::Point2d xy;
	EXPECT_TRUE(m.undistort({ 640 + 800 * 0.3, 360 }, &xy));

	// Garbage in: refused.
	EXPECT_FALSE(m.undistort({ NAN, 10.0 }, &xy));
	EXPECT_FALSE(m.undistort({ 10.0, INFINITY }, &xy));
	CameraModel zero = m;
	zero.params[CameraModel::Fx] = 0.0;
	EXPECT_FALSE(zero.undistort({ 10.0, 10.0 }, &xy));
}
