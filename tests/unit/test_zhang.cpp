#include <random>

#include <gtest/gtest.h>
#include <opencv2/calib3d.hpp>

#include "homography.h"
#include "renderer.h"
#include "zhang.h"

using namespace calibd;

namespace {

const cv::Matx33d kTrueK(900.0, 0.0, 645.5, 0.0, 905.0, 352.25, 0.0, 0.0, 1.0);

cv::Matx33d homographyOf(const cv::Matx33d &K, const RtCamBoard &pose)
{
	cv::Matx33d R;
	cv::Rodrigues(pose.rvec, R);
	const cv::Matx33d M(R(0, 0), R(0, 1), pose.tvec[0], R(1, 0), R(1, 1), pose.tvec[1], R(2, 0), R(2, 1),
			    pose.tvec[2]);
	return K * M;
}

std::vector<RtCamBoard> variedPoses(int n, uint32_t seed)
{
	const CameraModel cam = CameraModel::fromOpenCv(kTrueK, { 0, 0, 0, 0, 0 }, { 1280, 720 });
	PatternSpec pattern;
	pattern.cols = 9;
	pattern.rows = 6;
	pattern.squareSize = 0.025;
	return generatePoses(cam, pattern, n, seed);
}

void expectK(const cv::Matx33d &K, const cv::Matx33d &truth, double rel)
{
	EXPECT_NEAR(K(0, 0), truth(0, 0), rel * truth(0, 0));
	EXPECT_NEAR(K(1, 1), truth(1, 1), rel * truth(1, 1));
	EXPECT_NEAR(K(0, 2), truth(0, 2), rel * truth(0, 0));
	EXPECT_NEAR(K(1, 2), truth(1, 2), rel * truth(1, 1));
	EXPECT_NEAR(K(0, 1), truth(0, 1), rel * truth(0, 0));
	EXPECT_EQ(K(1, 0), 0.0);
	EXPECT_EQ(K(2, 2), 1.0);
}

} // namespace

TEST(Zhang, ExactRecoveryFromNoiselessHomographies)
{
	const auto poses = variedPoses(10, 1);
	ASSERT_EQ(poses.size(), 10u);
	std::vector<cv::Matx33d> Hs;
	for (const auto &p : poses) {
		cv::Matx33d H = homographyOf(kTrueK, p);
		Hs.push_back(H * (3.7 / H(2, 2))); // homographies are defined up to scale
	}
	std::string error;
	auto K = zhangIntrinsics(Hs, true, &error);
	ASSERT_TRUE(K) << error;
	expectK(*K, kTrueK, 1e-9);
	EXPECT_EQ((*K)(0, 1), 0.0);

	auto Kfree = zhangIntrinsics(Hs, false, &error);
	ASSERT_TRUE(Kfree) << error;
	expectK(*Kfree, kTrueK, 1e-9);
}

TEST(Zhang, RecoversSkewWhenFree)
{
	cv::Matx33d Ks = kTrueK;
	Ks(0, 1) = 3.5;
	std::vector<cv::Matx33d> Hs;
	for (const auto &p : variedPoses(8, 2))
		Hs.push_back(homographyOf(Ks, p));
	std::string error;
	auto K = zhangIntrinsics(Hs, false, &error);
	ASSERT_TRUE(K) << error;
	expectK(*K, Ks, 1e-9);
}

TEST(Zhang, TwoViewsSufficeWithFixedSkew)
{
	std::vector<cv::Matx33d> Hs;
	for (const auto &p : variedPoses(2, 3))
		Hs.push_back(homographyOf(kTrueK, p));
	std::string error;
	auto K = zhangIntrinsics(Hs, true, &error);
	ASSERT_TRUE(K) << error;
	expectK(*K, kTrueK, 1e-8);
	// Free skew needs three.
	EXPECT_FALSE(zhangIntrinsics(Hs, false, &error));
	EXPECT_EQ(error.rfind("degenerate:", 0), 0u) << error;
}

TEST(Zhang, FromEstimatedHomographies)
{
	const CameraModel cam = CameraModel::fromOpenCv(kTrueK, { 0, 0, 0, 0, 0 }, { 1280, 720 });
	PatternSpec pattern;
	pattern.cols = 9;
	pattern.rows = 6;
	pattern.squareSize = 0.025;
	std::vector<cv::Point2d> board;
	for (const auto &p : pattern.boardPoints())
		board.emplace_back(p.x, p.y);
	std::vector<cv::Matx33d> Hs;
	for (const auto &pose : variedPoses(12, 4)) {
		std::vector<cv::Point2d> img;
		const auto pts = projectBoard(cam, pattern, pose);
		for (const auto &p : pts)
			img.emplace_back(p.x, p.y);
		auto H = estimateHomography(board, img);
		ASSERT_TRUE(H);
		Hs.push_back(*H);
	}
	std::string error;
	auto K = zhangIntrinsics(Hs, true, &error);
	ASSERT_TRUE(K) << error;
	// Corners are stored as float: ~1e-4 px of rounding.
	expectK(*K, kTrueK, 1e-5);
}

TEST(Zhang, PoseFromHomography)
{
	for (const auto &pose : variedPoses(10, 5)) {
		const cv::Matx33d H = homographyOf(kTrueK, pose);
		for (double scale : { 1.0, -2.5, 1e-3 }) {
			const RtCamBoard p = poseFromHomography(kTrueK, H * scale);
			EXPECT_GT(p.tvec[2], 0.0);
			EXPECT_LT(cv::norm(p.rvec - pose.rvec), 1e-9);
			EXPECT_LT(cv::norm(p.tvec - pose.tvec), 1e-9);
		}
	}
}

TEST(Zhang, RefusesBoardsParallelToTheImagePlane)
{
	// Rotations about the optical axis only, at different places and distances.
	std::vector<cv::Matx33d> Hs;
	for (int i = 0; i < 8; ++i) {
		RtCamBoard p{ { 0.0, 0.0, 0.3 * i - 1.0 }, { -0.1 + 0.03 * i, -0.05 + 0.01 * i, 0.5 + 0.05 * i } };
		Hs.push_back(homographyOf(kTrueK, p));
	}
	for (bool fixSkew : { true, false }) {
		std::string error;
		EXPECT_FALSE(zhangIntrinsics(Hs, fixSkew, &error));
		EXPECT_EQ(error.rfind("degenerate:", 0), 0u) << error;
	}
}

TEST(Zhang, RefusesOnePoseRepeated)
{
	const auto poses = variedPoses(1, 6);
	ASSERT_EQ(poses.size(), 1u);
	const std::vector<cv::Matx33d> Hs(6, homographyOf(kTrueK, poses[0]));
	for (bool fixSkew : { true, false }) {
		std::string error;
		EXPECT_FALSE(zhangIntrinsics(Hs, fixSkew, &error));
		EXPECT_EQ(error.rfind("degenerate:", 0), 0u) << error;
	}
}

TEST(Zhang, RefusesTooFewAndNonFinite)
{
	std::string error;
	EXPECT_FALSE(zhangIntrinsics({}, true, &error));
	EXPECT_FALSE(error.empty());
	const auto poses = variedPoses(4, 7);
	std::vector<cv::Matx33d> Hs;
	for (const auto &p : poses)
		Hs.push_back(homographyOf(kTrueK, p));
	Hs[2](1, 1) = NAN;
	EXPECT_FALSE(zhangIntrinsics(Hs, true, &error));
	EXPECT_EQ(error.rfind("degenerate:", 0), 0u) << error;
}
