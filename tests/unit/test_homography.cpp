#include <random>

#include <gtest/gtest.h>
#include <opencv2/calib3d.hpp>

#include "homography.h"

using namespace calibd;

namespace {

std::vector<cv::Point2d> boardGrid()
{
	std::vector<cv::Point2d> pts;
	for (int q = 0; q < 6; ++q)
		for (int p = 0; p < 9; ++p)
			pts.emplace_back(0.025 * p, 0.025 * q);
	return pts;
}

cv::Point2d apply(const cv::Matx33d &H, const cv::Point2d &p)
{
	const cv::Vec3d r = H * cv::Vec3d(p.x, p.y, 1.0);
	return { r[0] / r[2], r[1] / r[2] };
}

// A homography of a tilted board seen by a 900 px camera.
cv::Matx33d randomHomography(std::mt19937 &rng)
{
	auto u = [&](double lo, double hi) { return std::uniform_real_distribution<double>(lo, hi)(rng); };
	const cv::Matx33d K(900, 0, 640, 0, 900, 360, 0, 0, 1);
	cv::Matx33d R;
	cv::Rodrigues(cv::Vec3d(u(-0.7, 0.7), u(-0.7, 0.7), u(-0.5, 0.5)), R);
	const cv::Vec3d t(u(-0.2, 0.1), u(-0.1, 0.05), u(0.4, 1.0));
	const cv::Matx33d M(R(0, 0), R(0, 1), t[0], R(1, 0), R(1, 1), t[1], R(2, 0), R(2, 1), t[2]);
	cv::Matx33d H = K * M;
	return H * (1.0 / H(2, 2));
}

double maxMappingError(const cv::Matx33d &A, const cv::Matx33d &B, const std::vector<cv::Point2d> &pts)
{
	double worst = 0.0;
	for (const auto &p : pts)
		worst = std::max(worst, cv::norm(apply(A, p) - apply(B, p)));
	return worst;
}

} // namespace

TEST(Homography, RecoversExactHomography)
{
	std::mt19937 rng(7);
	const auto board = boardGrid();
	for (int trial = 0; trial < 100; ++trial) {
		const cv::Matx33d Htrue = randomHomography(rng);
		std::vector<cv::Point2d> img;
		for (const auto &p : board)
			img.push_back(apply(Htrue, p));
		auto H = estimateHomography(board, img);
		ASSERT_TRUE(H);
		EXPECT_NEAR((*H)(2, 2), 1.0, 1e-12);
		for (int i = 0; i < 9; ++i)
			EXPECT_NEAR(H->val[i], Htrue.val[i], 1e-8 * std::max(1.0, std::abs(Htrue.val[i])));
		EXPECT_LT(maxMappingError(*H, Htrue, board), 1e-8);
	}
}

TEST(Homography, FourPointsSuffice)
{
	std::mt19937 rng(8);
	const cv::Matx33d Htrue = randomHomography(rng);
	const std::vector<cv::Point2d> board = { { 0, 0 }, { 0.2, 0 }, { 0.2, 0.125 }, { 0, 0.125 } };
	std::vector<cv::Point2d> img;
	for (const auto &p : board)
		img.push_back(apply(Htrue, p));
	auto H = estimateHomography(board, img);
	ASSERT_TRUE(H);
	EXPECT_LT(maxMappingError(*H, Htrue, boardGrid()), 1e-8);
}

TEST(Homography, NoisyCornersStayCloseAndAgreeWithOpenCv)
{
	std::mt19937 rng(9);
	std::normal_distribution<double> noise(0.0, 0.3);
	const auto board = boardGrid();
	for (int trial = 0; trial < 50; ++trial) {
		const cv::Matx33d Htrue = randomHomography(rng);
		std::vector<cv::Point2d> img;
		for (const auto &p : board)
			img.push_back(apply(Htrue, p) + cv::Point2d(noise(rng), noise(rng)));
		auto H = estimateHomography(board, img);
		ASSERT_TRUE(H);
		// Least squares over 54 points: the fit is much closer to the truth than the noise.
		EXPECT_LT(maxMappingError(*H, Htrue, board), 0.5);
		const cv::Mat Hcv = cv::findHomography(board, img, 0);
		ASSERT_FALSE(Hcv.empty());
		// OpenCV refines the DLT on the geometric error; the two agree well below the noise.
		EXPECT_LT(maxMappingError(*H, cv::Matx33d(Hcv), board), 0.15);
	}
}

TEST(Homography, NoiselessAgreesWithOpenCv)
{
	std::mt19937 rng(10);
	const auto board = boardGrid();
	const cv::Matx33d Htrue = randomHomography(rng);
	std::vector<cv::Point2d> img;
	for (const auto &p : board)
		img.push_back(apply(Htrue, p));
	auto H = estimateHomography(board, img);
	ASSERT_TRUE(H);
	const cv::Mat Hcv = cv::findHomography(board, img, 0);
	// OpenCV stops its refinement at ~1e-5 px; ours is exact to ~1e-9 px (above).
	EXPECT_LT(maxMappingError(*H, cv::Matx33d(Hcv), board), 1e-4);
}

TEST(Homography, RejectsBadInput)
{
	std::mt19937 rng(11);
	const cv::Matx33d Htrue = randomHomography(rng);
	auto board = boardGrid();
	std::vector<cv::Point2d> img;
	for (const auto &p : board)
		img.push_back(apply(Htrue, p));

	// Too few points.
	EXPECT_FALSE(estimateHomography({ board.begin(), board.begin() + 3 }, { img.begin(), img.begin() + 3 }));
	EXPECT_FALSE(estimateHomography({}, {}));
	// Size mismatch.
	EXPECT_FALSE(estimateHomography(board, { img.begin(), img.end() - 1 }));
	// Non-finite input.
	auto bad = img;
	bad[5].x = NAN;
	EXPECT_FALSE(estimateHomography(board, bad));
	bad = img;
	bad[7].y = INFINITY;
	EXPECT_FALSE(estimateHomography(board, bad));
	auto badBoard = board;
	badBoard[0].x = NAN;
	EXPECT_FALSE(estimateHomography(badBoard, img));
	// Collinear board points (one row of the board) and their images.
	std::vector<cv::Point2d> row(board.begin(), board.begin() + 9), rowImg(img.begin(), img.begin() + 9);
	EXPECT_FALSE(estimateHomography(row, rowImg));
	// Collinear image points for a proper board: no homography maps a plane onto a line.
	std::vector<cv::Point2d> lineImg;
	for (size_t i = 0; i < board.size(); ++i)
		lineImg.emplace_back(10.0 + i, 20.0 + 2.0 * i);
	EXPECT_FALSE(estimateHomography(board, lineImg));
	// All points coincident.
	EXPECT_FALSE(estimateHomography(board, std::vector<cv::Point2d>(board.size(), { 5.0, 5.0 })));
}
