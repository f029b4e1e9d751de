#include "detector.h"

#include <dirent.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include <gtest/gtest.h>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

using namespace calibd;

namespace {

const char *const kLeft[] = { "left01.jpg", "left02.jpg", "left03.jpg", "left04.jpg", "left05.jpg",
			      "left06.jpg", "left07.jpg", "left08.jpg", "left09.jpg", "left11.jpg",
			      "left12.jpg", "left13.jpg", "left14.jpg" };

PatternSpec board9x6()
{
	std::string err;
	auto p = PatternSpec::parse("chessboard:9x6:0.025", &err);
	EXPECT_TRUE(p) << err;
	return *p;
}

// The machine running the tests is shared: give the search room, the time
// bound itself is tested separately (and measured in bench_detect).
DetectorOptions roomy()
{
	DetectorOptions o;
	o.timeBudgetMs = 5000.0;
	o.exhaustive = true; // searched as the pipeline searches stills
	return o;
}

cv::Mat loadLeft(const std::string &name)
{
	return cv::imread(std::string(CALIBD_TEST_DATA) + "/opencv-left/" + name, cv::IMREAD_GRAYSCALE);
}

double cross(cv::Point2d a, cv::Point2d b)
{
	return a.x * b.y - a.y * b.x;
}

// Row direction (corner 0 -> cols-1) and column direction (corner 0 -> last row) summed over the grid.
void gridDirections(const std::vector<cv::Point2f> &c, int cols, int rows, cv::Point2d *pdir, cv::Point2d *qdir)
{
	*pdir = {};
	*qdir = {};
	for (int q = 0; q < rows; ++q)
		*pdir += cv::Point2d(c[q * cols + cols - 1] - c[q * cols]);
	for (int p = 0; p < cols; ++p)
		*qdir += cv::Point2d(c[(rows - 1) * cols + p] - c[p]);
}

// Renders a chessboard seen through homography H (board square units -> pixels),
// antialiased by supersampling each pixel SxS. Inner corner (p, q) is at board
// (p, q); the squares span [-1, cols] x [-1, rows]; outside is white.
cv::Mat renderBoard(cv::Size imageSize, const cv::Matx33d &H, int cols, int rows, int S = 8,
		    double black = 30, double white = 220)
{
	const cv::Matx33d Hinv = H.inv();
	cv::Mat img(imageSize, CV_8UC1);
	for (int v = 0; v < imageSize.height; ++v) {
		for (int u = 0; u < imageSize.width; ++u) {
			double acc = 0.0;
			for (int j = 0; j < S; ++j) {
				for (int i = 0; i < S; ++i) {
					const double x = u - 0.5 + (i + 0.5) / S;
					const double y = v - 0.5 + (j + 0.5) / S;
					const cv::Vec3d b = Hinv * cv::Vec3d(x, y, 1.0);
					const double X = b[0] / b[2], Y = b[1] / b[2];
					bool isBlack = false;
					if (X >= -1.0 && X < cols && Y >= -1.0 && Y < rows)
						isBlack = ((static_cast<int>(std::floor(X)) + static_cast<int>(std::floor(Y))) & 1) == 0;
					acc += isBlack ? black : white;
				}
			}
			img.at<uint8_t>(v, u) = cv::saturate_cast<uint8_t>(acc / (S * S));
		}
	}
	return img;
}

std::vector<cv::Point2f> trueCorners(const cv::Matx33d &H, int cols, int rows)
{
	std::vector<cv::Point2f> pts;
	for (int q = 0; q < rows; ++q)
		for (int p = 0; p < cols; ++p) {
			const cv::Vec3d x = H * cv::Vec3d(p, q, 1.0);
			pts.emplace_back(static_cast<float>(x[0] / x[2]), static_cast<float>(x[1] / x[2]));
		}
	return pts;
}

// A homography for a board of `spacing` px squares, rotated by `angleDeg`, with
// some perspective, corner (0, 0) at `origin`.
cv::Matx33d boardHomography(cv::Point2d origin, double spacing, double angleDeg, double persp)
{
	const double a = angleDeg * CV_PI / 180.0;
	return cv::Matx33d(spacing * std::cos(a), -spacing * std::sin(a), origin.x,
			   spacing * std::sin(a), spacing * std::cos(a), origin.y,
			   persp, persp * 0.5, 1.0);
}

size_t threadCount()
{
	size_t n = 0;
	if (DIR *d = opendir("/proc/self/task")) {
		while (dirent *e = readdir(d))
			if (e->d_name[0] != '.')
				++n;
		closedir(d);
	}
	return n;
}

} // namespace

TEST(Detector, FindsAllOpenCvLeftImagesInOneCanonicalOrder)
{
	const PatternSpec pattern = board9x6();
	const Detector det(pattern, roomy());
	int landscapes = 0;
	for (const char *name : kLeft) {
		SCOPED_TRACE(name);
		const cv::Mat img = loadLeft(name);
		ASSERT_FALSE(img.empty());
		const Detection d = det.detect(img);
		ASSERT_TRUE(d.found) << detectionFailureName(d.failure);
		EXPECT_EQ(d.failure, Detection::Failure::None);
		ASSERT_EQ(d.corners.size(), 54u);
		EXPECT_EQ(d.imageSize, img.size());

		// The board is seen from the front (no mirrored order), rows run right or
		// up, hence columns run down or right.
		cv::Point2d pdir, qdir;
		gridDirections(d.corners, 9, 6, &pdir, &qdir);
		EXPECT_GT(cross(pdir, qdir), 0.0);
		const double angle = std::atan2(pdir.y, pdir.x) * 180.0 / CV_PI;
		EXPECT_GT(angle, -135.0);
		EXPECT_LE(angle, 45.0);
		// Landscape boards start at the top-left grid corner, portrait ones at the bottom-left.
		const cv::Point2f ends[] = { d.corners[0], d.corners[8], d.corners[45], d.corners[53] };
		const bool landscape = std::abs(angle) < 45.0;
		landscapes += landscape;
		for (int i = 1; i < 4; ++i) {
			if (landscape)
				EXPECT_LT(ends[0].x + ends[0].y, ends[i].x + ends[i].y);
			else
				EXPECT_LT(ends[0].x - ends[0].y, ends[i].x - ends[i].y);
		}
		// Neighbours in the order are neighbours in the image.
		for (int q = 0; q < 6; ++q)
			for (int p = 0; p + 1 < 9; ++p)
				EXPECT_LT(cv::norm(d.corners[q * 9 + p + 1] - d.corners[q * 9 + p]), 2.0 * d.cornerSpacing);
		EXPECT_GT(d.cornerSpacing, 15.0);
		EXPECT_LT(d.cornerSpacing, 80.0);
		EXPECT_GT(d.sharpness, 0.05);
		EXPECT_GT(d.timeMs, 0.0);
	}
	// The set has both kinds (4 landscape, 9 portrait boards).
	EXPECT_GT(landscapes, 0);
	EXPECT_LT(landscapes, 13);
}

TEST(Detector, CornersOnOpenCvLeftCalibrateToOpenCvAccuracy)
{
	// The acceptance bar: RMS <= 0.24 px with OpenCV's own solver on our corners
	// (a fixed 11x11 window gives 0.41 px because of left02.jpg's small squares).
	const PatternSpec pattern = board9x6();
	const Detector det(pattern, roomy());
	std::vector<std::vector<cv::Point3f>> objectPoints;
	std::vector<std::vector<cv::Point2f>> imagePoints;
	std::vector<cv::Point3f> board;
	for (const auto &p : pattern.boardPoints())
		board.emplace_back(static_cast<float>(p.x), static_cast<float>(p.y), 0.0f);
	cv::Size size;
	for (const char *name : kLeft) {
		const cv::Mat img = loadLeft(name);
		const Detection d = det.detect(img);
		ASSERT_TRUE(d.found) << name;
		size = img.size();
		imagePoints.push_back(d.corners);
		objectPoints.push_back(board);
	}
	cv::Mat K, D;
	std::vector<cv::Mat> rvecs, tvecs;
	const double rms = cv::calibrateCamera(objectPoints, imagePoints, size, K, D, rvecs, tvecs);
	RecordProperty("rms", std::to_string(rms));
	std::printf("opencv-left: calibrateCamera RMS on our corners = %.4f px, fx %.2f fy %.2f cx %.2f cy %.2f\n",
		    rms, K.at<double>(0, 0), K.at<double>(1, 1), K.at<double>(0, 2), K.at<double>(1, 2));
	EXPECT_LE(rms, 0.24);
	// Close to the references (A2 in SOURCE.md: 533.8 / 533.9 / 342.7 / 234.1;
	// Bouguet: 533.0 / 533.2 / 341.6 / 234.3).
	EXPECT_NEAR(K.at<double>(0, 0), 533.8, 3.0);
	EXPECT_NEAR(K.at<double>(1, 1), 533.9, 3.0);
	EXPECT_NEAR(K.at<double>(0, 2), 342.7, 3.0);
	EXPECT_NEAR(K.at<double>(1, 2), 234.1, 3.0);
}

TEST(Detector, SubPixelAccuracyOnRenderedBoard)
{
	const PatternSpec pattern = board9x6();
	const Detector det(pattern, roomy());
	struct Case {
		cv::Point2d origin;
		double spacing, angle, persp;
	};
	const Case cases[] = {
		{ { 150.3, 120.7 }, 38.0, 4.0, 0.0 },
		{ { 170.6, 110.2 }, 30.0, -12.0, 2e-4 },
		{ { 210.1, 160.9 }, 22.0, 25.0, -3e-4 },
	};
	for (const auto &c : cases) {
		SCOPED_TRACE(c.spacing);
		const cv::Matx33d H = boardHomography(c.origin, c.spacing, c.angle, c.persp);
		const cv::Mat img = renderBoard({ 640, 480 }, H, 9, 6);
		const auto truth = trueCorners(H, 9, 6);
		const Detection d = det.detect(img);
		ASSERT_TRUE(d.found) << detectionFailureName(d.failure);
		double maxErr = 0.0, sumErr = 0.0;
		for (size_t k = 0; k < truth.size(); ++k) {
			const double e = cv::norm(d.corners[k] - truth[k]);
			maxErr = std::max(maxErr, e);
			sumErr += e;
		}
		std::printf("rendered board spacing %.0f px: mean error %.4f px, max %.4f px\n", c.spacing,
			    sumErr / truth.size(), maxErr);
		EXPECT_LT(maxErr, 0.1);
		EXPECT_LT(sumErr / truth.size(), 0.05);
	}
}

TEST(Detector, DownscaledSearchRefinesAtFullResolution)
{
	const PatternSpec pattern = board9x6();
	const Detector det(pattern, roomy());
	const cv::Matx33d H = boardHomography({ 300.4, 250.8 }, 70.0, 6.0, 1e-4);
	const cv::Mat img = renderBoard({ 1280, 960 }, H, 9, 6, 4);
	const auto truth = trueCorners(H, 9, 6);
	const Detection d = det.detect(img);
	ASSERT_TRUE(d.found) << detectionFailureName(d.failure);
	double maxErr = 0.0;
	for (size_t k = 0; k < truth.size(); ++k)
		maxErr = std::max(maxErr, cv::norm(d.corners[k] - truth[k]));
	EXPECT_LT(maxErr, 0.1);
	EXPECT_NEAR(d.cornerSpacing, 70.0, 8.0);
}

TEST(Detector, BlankAndNoiseImagesHaveNoBoard)
{
	// A live budget: the quick check ends the search (adaptive thresholds take
	// seconds on uniform noise, and an exhaustive search would try them).
	DetectorOptions live = roomy();
	live.exhaustive = false;
	const Detector det(board9x6(), live);
	const cv::Mat blank(480, 640, CV_8UC1, cv::Scalar(128));
	Detection d = det.detect(blank);
	EXPECT_FALSE(d.found);
	EXPECT_EQ(d.failure, Detection::Failure::NoBoard);
	EXPECT_TRUE(d.corners.empty());

	cv::Mat noise(480, 640, CV_8UC1);
	cv::RNG rng(7);
	rng.fill(noise, cv::RNG::UNIFORM, 0, 256);
	d = det.detect(noise);
	EXPECT_FALSE(d.found);
	EXPECT_EQ(d.failure, Detection::Failure::NoBoard);

	// An exhaustive (stills) search of a blank frame ends as no board too.
	const Detector stills(board9x6(), roomy());
	d = stills.detect(blank);
	EXPECT_EQ(d.failure, Detection::Failure::NoBoard);
}

TEST(Detector, BadInputIsNoBoardNotACrash)
{
	const Detector det(board9x6(), roomy());
	EXPECT_EQ(det.detect(cv::Mat()).failure, Detection::Failure::NoBoard);
	EXPECT_EQ(det.detect(cv::Mat(480, 640, CV_32FC1, cv::Scalar(0.5))).failure, Detection::Failure::NoBoard);
	EXPECT_EQ(det.detect(cv::Mat(4, 4, CV_8UC1, cv::Scalar(0))).failure, Detection::Failure::NoBoard);
	EXPECT_EQ(det.detect(cv::Mat(480, 640, CV_8UC2, cv::Scalar(0, 0))).failure, Detection::Failure::NoBoard);
	// A colour frame is converted, not refused.
	cv::Mat colour;
	cv::cvtColor(loadLeft("left01.jpg"), colour, cv::COLOR_GRAY2BGR);
	EXPECT_TRUE(det.detect(colour).found);
	// A pattern that cannot be a board finds nothing.
	PatternSpec bad;
	bad.cols = 0;
	bad.rows = 0;
	EXPECT_EQ(Detector(bad, roomy()).detect(loadLeft("left01.jpg")).failure, Detection::Failure::NoBoard);
}

TEST(Detector, BoardAtTheBorderIsUsedWithWindowsThatFit)
{
	const PatternSpec pattern = board9x6();
	const Detector det(pattern, roomy());
	// Outer squares cut off by the left edge; the leftmost inner corners lie
	// 0.3 squares (12 px) from it: their windows shrink to fit, the board is used.
	const double spacing = 40.0;
	const cv::Matx33d H = boardHomography({ 12.0, 150.0 }, spacing, 0.0, 0.0);
	const Detection d = det.detect(renderBoard({ 640, 480 }, H, 9, 6, 4));
	ASSERT_TRUE(d.found) << detectionFailureName(d.failure);
	const auto truth = trueCorners(H, 9, 6);
	for (size_t k = 0; k < truth.size(); ++k)
		EXPECT_LT(cv::norm(d.corners[k] - truth[k]), 0.1) << k;

	// With a margin asked for, the same board is partial.
	DetectorOptions margin = roomy();
	margin.borderMarginSquares = 0.5;
	const Detection dm = Detector(pattern, margin).detect(renderBoard({ 640, 480 }, H, 9, 6, 4));
	EXPECT_FALSE(dm.found);
	EXPECT_EQ(dm.failure, Detection::Failure::Partial);
	EXPECT_TRUE(dm.corners.empty());

	// A real image cropped so that the board touches the edge: the same corners.
	const cv::Mat left01 = loadLeft("left01.jpg");
	const Detection full = det.detect(left01);
	ASSERT_TRUE(full.found);
	float minX = 1e9f;
	for (const auto &c : full.corners)
		minX = std::min(minX, c.x);
	const int cut = static_cast<int>(minX - 0.3 * full.cornerSpacing);
	ASSERT_GT(cut, 0);
	const cv::Mat cropped = left01(cv::Rect(cut, 0, left01.cols - cut, left01.rows)).clone();
	const Detection dc = det.detect(cropped);
	ASSERT_TRUE(dc.found) << detectionFailureName(dc.failure);
	double maxDiff = 0.0;
	for (size_t k = 0; k < full.corners.size(); ++k)
		maxDiff = std::max(maxDiff, cv::norm(dc.corners[k] + cv::Point2f(static_cast<float>(cut), 0.0f) -
						     full.corners[k]));
	std::printf("left01 cropped 0.3 squares from the board: corners within %.3f px of the uncropped ones\n", maxDiff);
	EXPECT_LT(maxDiff, 0.3);

	// Cropped through the outer column of corners: the board is cut off.
	const int through = static_cast<int>(minX + 1.0);
	const Detection cut2 = det.detect(left01(cv::Rect(through, 0, left01.cols - through, left01.rows)).clone());
	EXPECT_FALSE(cut2.found);
}

TEST(Detector, WrongPatternSizeIsNotFound)
{
	std::string err;
	const auto p86 = PatternSpec::parse("chessboard:8x6:0.025", &err);
	const auto p107 = PatternSpec::parse("chessboard:10x7:0.025", &err);
	ASSERT_TRUE(p86 && p107);
	const Detector det86(*p86, roomy()), det107(*p107, roomy());
	for (const char *name : kLeft) {
		SCOPED_TRACE(name);
		const cv::Mat img = loadLeft(name);
		EXPECT_FALSE(det86.detect(img).found);
		EXPECT_FALSE(det107.detect(img).found);
	}
}

TEST(Detector, RotatedImageFollowsTheSameCanonicalRule)
{
	const PatternSpec pattern = board9x6();
	const Detector det(pattern, roomy());
	for (const char *name : kLeft) {
		SCOPED_TRACE(name);
		const cv::Mat img = loadLeft(name);
		cv::Mat rot;
		cv::rotate(img, rot, cv::ROTATE_180);
		const Detection a = det.detect(img);
		const Detection b = det.detect(rot);
		ASSERT_TRUE(a.found);
		ASSERT_TRUE(b.found);
		cv::Point2d pdir, qdir;
		gridDirections(b.corners, 9, 6, &pdir, &qdir);
		EXPECT_GT(cross(pdir, qdir), 0.0);
		const double angle = std::atan2(pdir.y, pdir.x) * 180.0 / CV_PI;
		EXPECT_GT(angle, -135.0);
		EXPECT_LE(angle, 45.0);
		// Rotating the image by 180° maps corner k of the rotated image to corner
		// N-1-k of the original: the rule picks the other end of the board.
		const int n = static_cast<int>(a.corners.size());
		double maxErr = 0.0;
		for (int k = 0; k < n; ++k) {
			const cv::Point2f back(img.cols - 1 - b.corners[k].x, img.rows - 1 - b.corners[k].y);
			maxErr = std::max(maxErr, cv::norm(back - a.corners[n - 1 - k]));
		}
		EXPECT_LT(maxErr, 0.1);
	}
}

TEST(Detector, SectorBasedMethodFindsTheBoardsInTheSameOrder)
{
	const PatternSpec pattern = board9x6();
	DetectorOptions sbOptions;
	sbOptions.method = DetectorOptions::Method::SectorBased;
	sbOptions.timeBudgetMs = 5000.0;
	sbOptions.exhaustive = true;
	const Detector classic(pattern, roomy()), sb(pattern, sbOptions);
	int found = 0;
	for (const char *name : kLeft) {
		const cv::Mat img = loadLeft(name);
		const Detection a = classic.detect(img);
		const Detection b = sb.detect(img);
		if (!b.found)
			continue;
		++found;
		ASSERT_TRUE(a.found);
		double maxErr = 0.0;
		for (size_t k = 0; k < a.corners.size(); ++k)
			maxErr = std::max(maxErr, cv::norm(a.corners[k] - b.corners[k]));
		EXPECT_LT(maxErr, 0.5) << name;
	}
	EXPECT_GE(found, 11);
}

TEST(Detector, SharpnessFallsWithBlurAndIgnoresContrast)
{
	const PatternSpec pattern = board9x6();
	const Detector det(pattern, roomy());
	const cv::Matx33d H = boardHomography({ 150.0, 120.0 }, 40.0, 5.0, 0.0);
	const cv::Mat sharp = renderBoard({ 640, 480 }, H, 9, 6, 4);
	const cv::Mat lowContrast = renderBoard({ 640, 480 }, H, 9, 6, 4, 90, 160);
	cv::Mat blurred;
	cv::GaussianBlur(sharp, blurred, cv::Size(0, 0), 2.0);
	const Detection a = det.detect(sharp), b = det.detect(lowContrast), c = det.detect(blurred);
	ASSERT_TRUE(a.found && b.found && c.found);
	EXPECT_GT(a.sharpness, 1.5 * c.sharpness);
	EXPECT_NEAR(b.sharpness, a.sharpness, 0.15 * a.sharpness);
}

TEST(Detector, TimeoutDoesNotPileUpSearches)
{
	DetectorOptions options;
	options.timeBudgetMs = 0.01; // far less than any search takes
	const Detector det(board9x6(), options);
	const cv::Mat img = loadLeft("left01.jpg");
	// The first search starts the detector's worker and OpenCV's own thread pool;
	// count from when that search is over.
	EXPECT_EQ(det.detect(img).failure, Detection::Failure::Timeout);
	for (int i = 0; i < 1000 && det.searching(); ++i)
		std::this_thread::sleep_for(std::chrono::milliseconds(10));
	const size_t before = threadCount();
	for (int i = 0; i < 30; ++i) {
		const Detection d = det.detect(img);
		EXPECT_FALSE(d.found);
		EXPECT_EQ(d.failure, Detection::Failure::Timeout);
		EXPECT_TRUE(d.corners.empty());
	}
	// One worker thread at most, however many frames timed out.
	EXPECT_LE(threadCount(), before + 1);
}

namespace {

// The budget of the test below from this machine's speed: well above what the
// fast search takes here on FRAME (instrumented builds on a busy machine take many
// times the ~30 ms of an idle one), well below OpenCV's adaptive search's 100x that.
double budgetAboveTheFastSearch(const cv::Mat &frame)
{
	DetectorOptions fastOnly;
	fastOnly.adaptiveThreshold = false;
	fastOnly.fallbackToSB = false;
	fastOnly.timeBudgetMs = 60000.0;
	const Detector fast(board9x6(), fastOnly);
	double fastMs = 0.0;
	for (int i = 0; i < 3; ++i) { // the first one starts the thread pools
		const auto t0 = std::chrono::steady_clock::now();
		EXPECT_EQ(fast.detect(frame).failure, Detection::Failure::NoBoard);
		fastMs = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
	}
	std::printf("fast search %.0f ms\n", fastMs);
	return std::max(400.0, 8.0 * fastMs);
}

cv::Mat boardPartlyOutOfView()
{
	return cv::imread(std::string(CALIBD_TEST_DATA) + "/rendered/board_partly_out_of_view.png", cv::IMREAD_GRAYSCALE);
}

} // namespace

TEST(Detector, ASlowFallbackHoldsUpNoFastSearch)
{
	// A board partly out of view: the fast search gives up on it in a few
	// tens of ms; searched as a still, OpenCV's adaptive thresholds take
	// seconds (3-4 s measured here).
	const cv::Mat partial = boardPartlyOutOfView();
	ASSERT_FALSE(partial.empty());
	const cv::Mat board = loadLeft("left01.jpg");
	DetectorOptions options;
	options.timeBudgetMs = budgetAboveTheFastSearch(partial);
	options.fallbackToSB = false;
	options.exhaustive = true;
	const Detector det(board9x6(), options);

	const Detection first = det.detect(partial);
	EXPECT_EQ(first.failure, Detection::Failure::Timeout) << detectionFailureName(first.failure);
	ASSERT_TRUE(det.fallbackSearching()) << "the adaptive search ended within the budget";
	EXPECT_FALSE(det.searching());
	// The next frame with a whole board is found by the fast search meanwhile...
	const Detection next = det.detect(board);
	EXPECT_TRUE(next.found) << detectionFailureName(next.failure);
	EXPECT_EQ(next.corners.size(), 54u);
	// ...and one that would need the busy fallback is skipped, not queued.
	if (det.fallbackSearching()) {
		const Detection again = det.detect(partial);
		EXPECT_EQ(again.failure, Detection::Failure::Timeout);
	}
	for (int i = 0; i < 3000 && det.fallbackSearching(); ++i)
		std::this_thread::sleep_for(std::chrono::milliseconds(10));
	EXPECT_FALSE(det.fallbackSearching());
}

// The same board searched as a video frame: its local thresholds end within
// half the time OpenCV's adaptive search takes on it here (measured first, as
// a still: on an idle machine they take a hundredth of it, under TSan a
// seventh, allocating more), and leave no search running behind the frame.
TEST(Detector, AVideoFrameLeavesNoSlowSearchBehind)
{
	const cv::Mat partial = boardPartlyOutOfView();
	ASSERT_FALSE(partial.empty());
	DetectorOptions options;
	options.fallbackToSB = false;
	DetectorOptions still = options;
	still.exhaustive = true;
	still.timeBudgetMs = 60000.0;
	const auto t0 = std::chrono::steady_clock::now();
	EXPECT_EQ(Detector(board9x6(), still).detect(partial).failure, Detection::Failure::NoBoard);
	const double stillMs = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
	options.timeBudgetMs = stillMs / 2.0;
	std::printf("as a still %.0f ms; as a video frame, a budget of %.0f ms\n", stillMs, options.timeBudgetMs);
	const Detector det(board9x6(), options);
	for (int i = 0; i < 3; ++i) {
		const Detection d = det.detect(partial);
		EXPECT_EQ(d.failure, Detection::Failure::NoBoard) << detectionFailureName(d.failure);
		EXPECT_FALSE(det.fallbackSearching());
	}
}

TEST(Detector, AdaptiveThresholdsFindBoardsUnderUnevenLight)
{
	// Light falling to a fifth from the left edge to the right one.
	auto darken = [](const cv::Mat &img) {
		cv::Mat f;
		img.convertTo(f, CV_32F);
		for (int y = 0; y < f.rows; ++y)
			for (int x = 0; x < f.cols; ++x)
				f.at<float>(y, x) *= static_cast<float>(1.0 - 0.8 * x / f.cols);
		cv::Mat out;
		f.convertTo(out, CV_8U);
		return out;
	};
	// Searched as stills (OpenCV's adaptive search) and as video frames (the
	// local thresholds of their own).
	DetectorOptions fastOnly = roomy(), adaptive = roomy();
	fastOnly.adaptiveThreshold = false;
	fastOnly.fallbackToSB = false;
	adaptive.fallbackToSB = false;
	DetectorOptions video = adaptive;
	video.exhaustive = false;
	const Detector a(board9x6(), fastOnly), b(board9x6(), adaptive), c(board9x6(), video);
	int foundFast = 0, foundAdaptive = 0, foundVideo = 0;
	for (const char *name : kLeft) {
		const cv::Mat img = darken(loadLeft(name));
		foundFast += a.detect(img).found;
		foundAdaptive += b.detect(img).found;
		foundVideo += c.detect(img).found;
	}
	printf("light falling to a fifth: %d of 13 found by the fast stages, %d with adaptive thresholds, %d as video "
	       "frames\n",
	       foundFast, foundAdaptive, foundVideo);
	EXPECT_EQ(foundAdaptive, 13);
	EXPECT_EQ(foundVideo, 13);
	EXPECT_LT(foundFast, foundAdaptive);
}

TEST(Detector, FrameOverloadCarriesFrameIdentity)
{
	const Detector det(board9x6(), roomy());
	Frame f;
	f.sequence = 42;
	f.timestampNs = 123456789;
	f.name = "left01.jpg";
	f.grey = loadLeft("left01.jpg");
	const Detection d = det.detect(f);
	EXPECT_TRUE(d.found);
	EXPECT_EQ(d.sequence, 42u);
	EXPECT_EQ(d.timestampNs, 123456789);
	EXPECT_EQ(d.frameName, "left01.jpg");
}

TEST(Detector, OptionsValidation)
{
	std::string err;
	EXPECT_TRUE(DetectorOptions{}.isValid(&err)) << err;
	DetectorOptions o;
	o.timeBudgetMs = 0.0;
	EXPECT_FALSE(o.isValid(&err));
	EXPECT_EQ(err.rfind("detector.time_budget_ms: ", 0), 0u) << err; // the config's key
	o = {};
	o.maxSearchWidth = 10;
	EXPECT_FALSE(o.isValid(&err));
	o = {};
	o.borderMarginSquares = std::nan("");
	EXPECT_FALSE(o.isValid(&err));
	o = {};
	o.minHalfWindow = 12;
	EXPECT_FALSE(o.isValid(&err));
}

TEST(Detection, FailureNames)
{
	EXPECT_STREQ(detectionFailureName(Detection::Failure::None), "none");
	EXPECT_STREQ(detectionFailureName(Detection::Failure::NoBoard), "no-board");
	EXPECT_STREQ(detectionFailureName(Detection::Failure::Partial), "partial");
	EXPECT_STREQ(detectionFailureName(Detection::Failure::Timeout), "timeout");
}

TEST(Detector, StillsAreSearchedAtFullResolutionWhenTheDownscaledCopyFails)
{
	// A small board in a 1280x960 frame: 11 px squares, 5.5 px on the 640-wide
	// search copy, too small there.
	const cv::Matx33d H = boardHomography({ 500.3, 400.6 }, 11.0, 3.0, 0.0);
	const cv::Mat img = renderBoard({ 1280, 960 }, H, 9, 6, 2);
	const auto truth = trueCorners(H, 9, 6);
	DetectorOptions live = roomy();
	live.exhaustive = false; // the same budget, searched as a live frame
	const Detection a = Detector(board9x6(), live).detect(img);
	const Detection b = Detector(board9x6(), roomy()).detect(img);
	EXPECT_FALSE(a.found) << "the downscaled search found the board: the case tests nothing";
	ASSERT_TRUE(b.found) << detectionFailureName(b.failure);
	double maxErr = 0.0;
	for (size_t k = 0; k < truth.size(); ++k)
		maxErr = std::max(maxErr, cv::norm(b.corners[k] - truth[k]));
	EXPECT_LT(maxErr, 0.15);
}

// A live stream's detector leaves out the saddle refit and nothing else.
TEST(Detector, LiveStreamOptionsLeaveOutTheRefitAlone)
{
	DetectorOptions o;
	o.timeBudgetMs = 123.0;
	o.saddleFit = false;
	ASSERT_TRUE(o.refitSaddles);
	const DetectorOptions live = liveStreamOptions(o);
	EXPECT_FALSE(live.refitSaddles);
	EXPECT_EQ(live.timeBudgetMs, 123.0);
	EXPECT_FALSE(live.saddleFit);
	EXPECT_EQ(live.bentEdges, o.bentEdges);
}
