// Coverage for people (ROS-style bars, occupancy grid, tilts) and the ROS
// baseline gate.

#include <gtest/gtest.h>

#include "../gate/synthetic_views.h"
#include "coverage.h"
#include "ros_gate.h"

using namespace calibd;
using namespace calibd::testing;

namespace {

// An axis-aligned grid of corners: top-left at (x0, y0), spacing s.
std::vector<cv::Point2f> gridCorners(const PatternSpec &p, double x0, double y0, double s, double shear = 0.0)
{
	std::vector<cv::Point2f> c;
	for (int q = 0; q < p.rows; q++)
		for (int k = 0; k < p.cols; k++)
			c.emplace_back(static_cast<float>(x0 + k * s + shear * q * s), static_cast<float>(y0 + q * s));
	return c;
}

} // namespace

TEST(RosParams, FollowsCalibratorPy)
{
	const PatternSpec p = board9x6();
	const cv::Size size(640, 480);
	// 8 x 5 squares of 40 px centred in the image.
	const auto c = gridCorners(p, 320 - 160, 240 - 100, 40);
	const auto r = rosParams(p, c, size);
	ASSERT_TRUE(r);
	const double area = 320.0 * 200.0, border = std::sqrt(area);
	EXPECT_NEAR(r->size, std::sqrt(area / (640.0 * 480.0)), 1e-6);
	EXPECT_NEAR(r->x, (320 - border / 2) / (640 - border), 1e-6);
	EXPECT_NEAR(r->y, (240 - border / 2) / (480 - border), 1e-6);
	EXPECT_NEAR(r->skew, 0.0, 1e-6);

	// Shear the rows: the angle at the top-right corner leaves 90 degrees.
	const auto sheared = rosParams(p, gridCorners(p, 100, 100, 30, 0.3), size);
	ASSERT_TRUE(sheared);
	EXPECT_NEAR(sheared->skew, std::min(1.0, 2.0 * std::abs(M_PI / 2 - std::acos(-0.3 / std::hypot(1.0, 0.3)))),
		    1e-4);
	// Left of the image: x near 0.
	const auto left = rosParams(p, gridCorners(p, 2, 100, 30), size);
	ASSERT_TRUE(left);
	EXPECT_LT(left->x, 0.1); // a board wider than sqrt(area) cannot reach 0 inside the image
	EXPECT_NEAR(r->distance(*r), 0.0, 1e-12);
	EXPECT_NEAR(r->distance(*left), std::abs(r->x - left->x) + std::abs(r->y - left->y) +
						std::abs(r->size - left->size) + std::abs(r->skew - left->skew),
		    1e-12);

	EXPECT_FALSE(rosParams(p, std::vector<cv::Point2f>(10), size)); // wrong count
	EXPECT_FALSE(rosParams(p, std::vector<cv::Point2f>(54, { 5, 5 }), size)); // degenerate
}

// A partial view (some corners, by id) is described by the part of the board
// it holds: the rectangle of the grid around its corners.
TEST(RosParams, PartialViewByItsCornerIds)
{
	const PatternSpec p = board9x6();
	const cv::Size size(640, 480);
	const auto all = gridCorners(p, 320 - 160, 240 - 100, 40);
	// The left half of the board (columns 0..4 of every row) but the corner at (0, 0).
	std::vector<cv::Point2f> c;
	std::vector<int> ids;
	for (int k = 1; k < p.cornerCount(); ++k)
		if (k % p.cols <= 4) {
			c.push_back(all[k]);
			ids.push_back(k);
		}
	const auto r = rosParams(p, c, size, ids);
	ASSERT_TRUE(r);
	const double area = 160.0 * 200.0, border = std::sqrt(area);
	double mx = 0.0, my = 0.0;
	for (const auto &q : c) {
		mx += q.x / c.size();
		my += q.y / c.size();
	}
	EXPECT_NEAR(r->size, std::sqrt(area / (640.0 * 480.0)), 1e-6);
	EXPECT_NEAR(r->x, (mx - border / 2) / (640 - border), 1e-6);
	EXPECT_NEAR(r->y, (my - border / 2) / (480 - border), 1e-6);
	EXPECT_NEAR(r->skew, 0.0, 1e-6);
	// Without the ids the corners are no board; collinear or bad ids neither.
	EXPECT_FALSE(rosParams(p, c, size));
	EXPECT_FALSE(rosParams(p, { all[0], all[1], all[2], all[3] }, size, { 0, 1, 2, 3 }));
	EXPECT_FALSE(rosParams(p, { all[0], all[1], all[9], all[10] }, size, { 0, 1, 10, 9 }));

	// Coverage takes the partial view into its bars.
	Coverage cov(p, size);
	cov.add(c, nullptr, ids);
	EXPECT_GT(cov.progress()[2], 0.0);
}

TEST(Coverage, GridCornersAndBars)
{
	const PatternSpec p = board9x6();
	const cv::Size size(640, 480);
	Coverage cov(p, size);
	EXPECT_EQ(cov.occupiedCells(), 0);
	EXPECT_EQ(cov.missingImageCorners().size(), 4u);
	EXPECT_EQ(cov.progress()[0], 0.0);

	const auto centre = gridCorners(p, 200, 160, 30);
	EXPECT_GT(cov.newCells(centre), 0);
	cov.add(centre);
	EXPECT_EQ(cov.newCells(centre), 0);
	EXPECT_FALSE(cov.imageCornersCovered());

	// Boards in the four corners.
	cov.add(gridCorners(p, 2, 2, 20));
	cov.add(gridCorners(p, 640 - 3 - 160, 2, 20));
	cov.add(gridCorners(p, 2, 480 - 3 - 100, 20));
	EXPECT_EQ(cov.missingImageCorners(), std::vector<std::string>{ "bottom-right" });
	cov.add(gridCorners(p, 640 - 3 - 160, 480 - 3 - 100, 20));
	EXPECT_TRUE(cov.imageCornersCovered());
	EXPECT_EQ(cov.views(), 5);
	int total = 0;
	for (int n : cov.cells())
		total += n;
	EXPECT_EQ(total, 5 * p.cornerCount());

	// x and y spread from corner to corner fill their bars; size does not (all small).
	const auto bars = cov.progress();
	EXPECT_DOUBLE_EQ(bars[0], 1.0);
	EXPECT_DOUBLE_EQ(bars[1], 1.0);
	EXPECT_LT(bars[2], 1.0);
	EXPECT_FALSE(cov.rosComplete());

	EXPECT_EQ(cov.cells().size(), 48u);
	Tilt lo, hi;
	EXPECT_FALSE(cov.tiltRange(&lo, &hi)); // no poses given
	EXPECT_EQ(cov.cellOf({ -3, 10 }), -1);
	EXPECT_EQ(cov.cellOf({ 639.4f, 479.4f }), 47);
}

TEST(Coverage, TiltsFromPoses)
{
	const CameraModel m = trueCamera();
	const PatternSpec p = board9x6();
	// Bottom edge away: about the board's x axis, positive.
	const RtCamBoard bx = poseAt(m, p, { 320, 240 }, 0.4, 30, 0);
	const Tilt tx = boardTilt(bx);
	EXPECT_NEAR(tx.aboutX, 30.0, 1e-6);
	EXPECT_NEAR(tx.aboutY, 0.0, 1e-6);
	// Check the sign against the geometry: the bottom row is farther than the top row.
	cv::Matx33d R;
	cv::Rodrigues(bx.rvec, R);
	const cv::Vec3d top = R * cv::Vec3d(0, 0, 0) + bx.tvec;
	const cv::Vec3d bottom = R * cv::Vec3d(0, (p.rows - 1) * p.squareSize, 0) + bx.tvec;
	EXPECT_GT(bottom[2], top[2]);

	const Tilt ty = boardTilt(poseAt(m, p, { 320, 240 }, 0.4, 0, -25));
	EXPECT_NEAR(ty.aboutY, -25.0, 1e-6);

	Coverage cov(p, m.imageSize);
	cov.add(cornersAt(m, p, bx), &bx);
	const RtCamBoard by = poseAt(m, p, { 320, 240 }, 0.4, 0, -25);
	cov.add(cornersAt(m, p, by), &by);
	Tilt lo, hi;
	ASSERT_TRUE(cov.tiltRange(&lo, &hi));
	EXPECT_NEAR(lo.aboutX, 0.0, 1e-6);
	EXPECT_NEAR(hi.aboutX, 30.0, 1e-6);
	EXPECT_NEAR(lo.aboutY, -25.0, 1e-6);
}

// Corners of an axis-aligned board whose ROS (x, y) are (nx, ny), squares of s px.
std::vector<cv::Point2f> rosPlaced(const PatternSpec &p, cv::Size size, double nx, double ny, double s)
{
	const double border = s * std::sqrt((p.cols - 1) * (p.rows - 1.0));
	const double mx = nx * (size.width - border) + border / 2, my = ny * (size.height - border) + border / 2;
	return gridCorners(p, mx - (p.cols - 1) * s / 2, my - (p.rows - 1) * s / 2, s);
}

TEST(RosGate, L1RuleAndFortySamples)
{
	const PatternSpec p = board9x6();
	const cv::Size size(640, 480);
	RosGate gate(p);
	const auto first = rosPlaced(p, size, 0.5, 0.5, 30);
	EXPECT_TRUE(gate.consider(detectionOf(first, size, 1), nullptr));
	// The same view, shifted by 5 px: far below 0.2 in L1.
	auto shifted = first;
	for (auto &c : shifted)
		c.x += 5;
	EXPECT_FALSE(gate.consider(detectionOf(shifted, size, 2), nullptr));
	// At the left edge: new.
	EXPECT_TRUE(gate.consider(detectionOf(rosPlaced(p, size, 0.08, 0.5, 30), size, 3), nullptr));
	// A corner outside the image, or no board: never.
	auto outside = rosPlaced(p, size, 1.0, 0.0, 30);
	outside[0].y = -3;
	EXPECT_FALSE(gate.consider(detectionOf(outside, size, 4), nullptr));
	Detection none;
	EXPECT_FALSE(gate.consider(none, nullptr));
	EXPECT_EQ(gate.samples().size(), 2u);
	EXPECT_FALSE(gate.done());

	// Fill it: 5 x 4 positions x 2 sizes, all > 0.2 apart (x from 0.08: see above).
	RosGate full(p);
	int offered = 0;
	for (double s : { 15.0, 35.0 })
		for (int i = 0; i < 5; i++)
			for (int j = 0; j < 4; j++) {
				const bool kept = full.consider(detectionOf(rosPlaced(p, size, 0.08 + 0.205 * i, j / 3.0, s), size, offered), nullptr);
				EXPECT_TRUE(kept) << i << "," << j << "," << s;
				offered++;
			}
	EXPECT_EQ(full.samples().size(), 40u);
	EXPECT_TRUE(full.done());
	// Axis-aligned boards have no skew: done by the sample count, not the bars.
	EXPECT_LT(full.progress()[3], 1.0);
	EXPECT_FALSE(full.consider(detectionOf(rosPlaced(p, size, 0.1, 0.1, 60), size, 99), nullptr));
}

TEST(RosGate, OptionalSpeedLimit)
{
	const PatternSpec p = board9x6();
	const cv::Size size(640, 480);
	RosGateOptions o;
	o.maxMotionPxPerFrame = 1.0;
	RosGate gate(p, o);
	const auto c = rosPlaced(p, size, 0.5, 0.5, 30);
	auto moved = c;
	for (auto &q : moved)
		q.x += 3;
	const Detection prev = detectionOf(c, size, 10);
	EXPECT_FALSE(gate.consider(detectionOf(moved, size, 11), &prev));
	EXPECT_TRUE(gate.consider(detectionOf(c, size, 11), &prev));
}
