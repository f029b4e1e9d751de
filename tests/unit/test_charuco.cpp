// ChArUco patterns and detection: the spec, the marker layouts, corners on
// rendered views against the truth, and the real caliscope frames against
// OpenCV 4.6's own ChArUco pipeline.
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <random>
#include <thread>

#include <opencv2/aruco/charuco.hpp>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgcodecs.hpp>

#include "board_print.h"
#include "charuco.h"
#include "detector.h"
#include "marker_board.h"
#include "renderer.h"
#include "test_support.h"

using namespace calibd;

namespace {

CameraModel camera()
{
	return CameraModel::fromOpenCv(cv::Matx33d(900.0, 0.0, 642.3, 0.0, 903.5, 358.7, 0.0, 0.0, 1.0),
				       { -0.08, 0.02, 0.0, 0.0, 0.0 }, cv::Size(1280, 720));
}

// The board's centre at camera point (x, y, z), rotated by Euler angles in degrees.
RtCamBoard poseAt(const PatternSpec &p, double rxDeg, double ryDeg, double rzDeg, double x, double y, double z)
{
	const double d = CV_PI / 180.0;
	cv::Matx33d Rx, Ry, Rz;
	cv::Rodrigues(cv::Vec3d(rxDeg * d, 0, 0), Rx);
	cv::Rodrigues(cv::Vec3d(0, ryDeg * d, 0), Ry);
	cv::Rodrigues(cv::Vec3d(0, 0, rzDeg * d), Rz);
	const cv::Matx33d R = Rz * Ry * Rx;
	const cv::Vec3d centre(0.5 * (p.cols - 1) * p.squareSize, 0.5 * (p.rows - 1) * p.squareSize, 0.0);
	RtCamBoard pose;
	cv::Rodrigues(R, pose.rvec);
	pose.tvec = cv::Vec3d(x, y, z) - R * centre;
	return pose;
}

struct Errors {
	double max = 0, meanX = 0, meanY = 0;
};

Errors errorsAgainstTruth(const CharucoDetection &det, const RenderedView &view)
{
	Errors e;
	for (size_t i = 0; i < det.ids.size(); ++i) {
		const cv::Point2f d = det.corners[i] - view.corners[det.ids[i]];
		e.max = std::max(e.max, static_cast<double>(std::hypot(d.x, d.y)));
		e.meanX += d.x / det.ids.size();
		e.meanY += d.y / det.ids.size();
	}
	return e;
}

} // namespace

// A corner's window must stay clear of the markers: its half-size is the
// Chebyshev distance to their outlines, the least max(|dx|, |dy|) over the
// segment's points (here against 20001 points along each segment).
TEST(MarkerGeometry, ChebyshevDistanceToASegmentIsTheLeastOverItsPoints)
{
	EXPECT_DOUBLE_EQ(chebyshevToSegment({ 0, 5 }, { -10, 0 }, { 10, 0 }), 5.0);
	EXPECT_DOUBLE_EQ(chebyshevToSegment({ 0, 0 }, { 1, 3 }, { 3, 1 }), 2.0); // in the middle, not at an end
	EXPECT_DOUBLE_EQ(chebyshevToSegment({ 2, 1 }, { 0, 0 }, { 4, 2 }), 0.0); // on it
	EXPECT_DOUBLE_EQ(chebyshevToSegment({ -3, 1 }, { 0, 0 }, { 0, 0 }), 3.0); // a point
	std::mt19937 rng(7);
	std::uniform_real_distribution<double> u(-20.0, 20.0);
	for (int i = 0; i < 300; ++i) {
		const cv::Point2d p(u(rng), u(rng)), a(u(rng), u(rng));
		const cv::Point2d b = i % 10 == 0 ? a + cv::Point2d(0, u(rng)) : cv::Point2d(u(rng), u(rng)); // some upright
		double brute = HUGE_VAL;
		constexpr int kSteps = 20000;
		for (int k = 0; k <= kSteps; ++k) {
			const cv::Point2d d = a + (b - a) * (double(k) / kSteps) - p;
			brute = std::min(brute, std::max(std::abs(d.x), std::abs(d.y)));
		}
		const double d = chebyshevToSegment(p, a, b);
		const double spacing = std::max(std::abs(b.x - a.x), std::abs(b.y - a.y)) / kSteps;
		EXPECT_LE(d, brute + 1e-12) << p << " " << a << " " << b;
		EXPECT_GE(d, brute - spacing - 1e-12) << p << " " << a << " " << b;
	}
}

TEST(CharucoPattern, ParsesAndPrintsBack)
{
	const PatternSpec p = parsed("charuco:4x5:0.054:0.0405:DICT_4X4_1000:inverted");
	EXPECT_TRUE(p.isCharuco());
	EXPECT_EQ(p.cols, 3);
	EXPECT_EQ(p.rows, 4);
	EXPECT_EQ(p.cornerCount(), 12);
	EXPECT_DOUBLE_EQ(p.markerSize, 0.0405);
	EXPECT_EQ(p.dictionaryId, cv::aruco::DICT_4X4_1000);
	EXPECT_TRUE(p.inverted);
	EXPECT_FALSE(p.legacy);
	EXPECT_EQ(p.markerCount(), 10);
	EXPECT_EQ(p.toString(), "charuco:4x5:0.054:0.0405:DICT_4X4_1000:inverted");
	EXPECT_EQ(parsed("charuco:6x6:0.02:0.015:DICT_APRILTAG_36h11:legacy").toString(),
		  "charuco:6x6:0.02:0.015:DICT_APRILTAG_36h11:legacy");
	// Corner id k = q * cols + p is board point k.
	const auto pts = p.boardPoints();
	EXPECT_DOUBLE_EQ(pts[5].x, 2 * 0.054);
	EXPECT_DOUBLE_EQ(pts[5].y, 1 * 0.054);
}

TEST(CharucoPattern, RejectsBadSpecsClearly)
{
	struct Case {
		const char *spec, *needle;
	};
	for (const Case &c : { Case{ "charuco:4x5:0.054:0.0405", "needs size" },
			       Case{ "charuco:4x5:0.054:0.06:DICT_4X4_50", "smaller than the square" },
			       Case{ "charuco:4x5:0.054:0.04:DICT_9X9_50", "unknown dictionary" },
			       Case{ "charuco:2x5:0.054:0.04:DICT_4X4_50", "between 3 and 101" },
			       Case{ "charuco:4x5:abc:0.04:DICT_4X4_50", "must be numbers" },
			       Case{ "charuco:4x5:0.05:0.04:DICT_4X4_50:shiny", "unknown or repeated option" },
			       Case{ "charuco:20x20:0.01:0.008:DICT_APRILTAG_16h5", "only 30" },
			       Case{ "square:9x6:0.02", "unknown pattern kind" } }) {
		std::string err;
		EXPECT_FALSE(PatternSpec::parse(c.spec, &err)) << c.spec;
		EXPECT_NE(err.find(c.needle), std::string::npos) << err;
		EXPECT_NE(err.find("expected"), std::string::npos) << err;
	}
	// The chessboard's messages are unchanged.
	std::string err;
	EXPECT_FALSE(PatternSpec::parse("chessboard:6x6:0.02", &err));
	EXPECT_EQ(err, "pattern 'chessboard:6x6:0.02': a square board (6x6) is ambiguous under rotation; use one with "
		       "COLS != ROWS (expected chessboard:COLSxROWS:SQUARE_METRES, e.g. chessboard:9x6:0.025)");
}

// The layout calibd draws is the one OpenCV 4.6 detects; the legacy layout
// differs exactly for an even number of rows.
TEST(CharucoPattern, MarkerLayoutMatchesOpenCv)
{
	for (const char *spec : { "charuco:4x5:1:0.75:DICT_4X4_50", "charuco:5x6:1:0.75:DICT_4X4_50",
				  "charuco:5x6:1:0.75:DICT_4X4_50:legacy", "charuco:4x5:1:0.75:DICT_4X4_50:legacy" }) {
		const PatternSpec p = parsed(spec);
		const auto board = makeCharucoBoard(p);
		ASSERT_TRUE(board);
		ASSERT_EQ(static_cast<int>(board->objPoints.size()), p.markerCount()) << spec;
		int k = 0;
		for (int y = 0; y < p.squaresY(); ++y)
			for (int x = 0; x < p.squaresX(); ++x)
				if (p.squareHasMarker(x, y)) {
					const cv::Point3f c = board->objPoints[k][0];
					EXPECT_EQ(static_cast<int>(c.x), x) << spec;
					EXPECT_EQ(static_cast<int>(c.y), y) << spec;
					EXPECT_EQ(board->ids[k], k);
					++k;
				}
		for (const auto &near : board->nearestMarkerIdx)
			EXPECT_GE(near.size(), 1u);
	}
	EXPECT_FALSE(parsed("charuco:5x6:1:0.75:DICT_4X4_50").squareHasMarker(0, 0));
	EXPECT_TRUE(parsed("charuco:5x6:1:0.75:DICT_4X4_50:legacy").squareHasMarker(0, 0));
	EXPECT_FALSE(parsed("charuco:5x5:1:0.75:DICT_4X4_50:legacy").squareHasMarker(0, 0));
}

class CharucoRendered : public ::testing::Test {
protected:
	CharucoRendered() : renderer_(camera(), options()) {}
	static RenderOptions options()
	{
		RenderOptions o;
		o.supersample = 4;
		o.blurSigma = 0.5;
		return o;
	}
	RenderedView render(const PatternSpec &p, const RtCamBoard &pose)
	{
		return renderer_.renderTexture(drawBoard(p, 160), p, pose, 7);
	}
	Renderer renderer_;
};

TEST_F(CharucoRendered, EveryCornerWithinATenthOfAPixel)
{
	for (const char *spec : { "charuco:8x6:0.03:0.022:DICT_5X5_100", "charuco:8x6:0.03:0.022:DICT_5X5_100:legacy" }) {
		const PatternSpec p = parsed(spec);
		const RenderedView view = render(p, poseAt(p, 25, -20, 10, 0.02, -0.01, 0.55));
		ASSERT_TRUE(view.cornersInside);
		const CharucoDetection det = CharucoDetector(p).detect(view.image);
		ASSERT_TRUE(det.ok()) << spec << ": " << det.reason();
		EXPECT_EQ(static_cast<int>(det.ids.size()), p.cornerCount()) << spec;
		const Errors e = errorsAgainstTruth(det, view);
		printf("%s: %zu corners, max error %.3f px, mean (%.3f, %.3f)\n", spec, det.ids.size(), e.max, e.meanX,
		       e.meanY);
		EXPECT_LT(e.max, 0.1) << spec;
	}
}

// OpenCV 4.6 interpolates ChArUco corners half a pixel off the pixel-centre
// convention (pinned here: a later OpenCV that mends it shows up), and refines
// them in windows that may reach a marker. The detector interpolates its own
// starts from the markers' homographies: no offset.
TEST_F(CharucoRendered, InterpolatedCornersHaveNoHalfPixelOffset)
{
	const PatternSpec p = parsed("charuco:8x6:0.03:0.022:DICT_5X5_100");
	const RenderedView view = render(p, poseAt(p, -15, 20, -5, 0.0, 0.0, 0.5));
	CharucoOptions o;
	o.refine = false;
	const CharucoDetector detector(p, o);
	const CharucoDetection det = detector.detect(view.image);
	ASSERT_TRUE(det.ok()) << det.reason();
	const Errors e = errorsAgainstTruth(det, view);
	printf("unrefined: max error %.3f px, mean (%.3f, %.3f)\n", e.max, e.meanX, e.meanY);
	EXPECT_LT(std::abs(e.meanX), 0.15);
	EXPECT_LT(std::abs(e.meanY), 0.15);

	const CharucoMarkers markers = detector.findMarkers(view.image);
	CharucoDetection theirs;
	cv::aruco::interpolateCornersCharuco(markers.corners, markers.ids, view.image, makeCharucoBoard(p),
					     theirs.corners, theirs.ids);
	ASSERT_GE(theirs.ids.size(), 20u);
	const Errors o46 = errorsAgainstTruth(theirs, view);
	printf("interpolateCornersCharuco: max error %.3f px, mean (%.3f, %.3f)\n", o46.max, o46.meanX, o46.meanY);
	EXPECT_GT(o46.meanX, 0.35);
	EXPECT_GT(o46.meanY, 0.35);
	// The same corners refined by the detector: each within a tenth of a pixel.
	const CharucoDetection refined = CharucoDetector(p).detect(view.image);
	ASSERT_TRUE(refined.ok()) << refined.reason();
	EXPECT_LT(errorsAgainstTruth(refined, view).max, 0.1);
}

TEST_F(CharucoRendered, BoardPartlyOutOfViewStillGivesCorners)
{
	const PatternSpec p = parsed("charuco:8x6:0.03:0.022:DICT_5X5_100");
	// The board centre near the image's left edge: about half the board is out of view.
	const RenderedView view = render(p, poseAt(p, 10, 15, 5, -0.36, 0.05, 0.5));
	ASSERT_FALSE(view.cornersInside);
	CharucoOptions o;
	o.minCorners = 6;
	const CharucoDetection det = CharucoDetector(p, o).detect(view.image);
	ASSERT_TRUE(det.ok()) << det.reason();
	EXPECT_LT(static_cast<int>(det.ids.size()), p.cornerCount());
	EXPECT_GE(det.ids.size(), 6u);
	EXPECT_LT(errorsAgainstTruth(det, view).max, 0.1);
	for (const cv::Point2f &c : det.corners)
		EXPECT_TRUE(c.x >= 0 && c.y >= 0 && c.x < 1280 && c.y < 720);
	// The corners next to the edge, whose other marker is cut off by it,
	// come from the marker still in view.
	const double spacing = cv::norm(view.corners[1] - view.corners[0]);
	int nearEdge = 0;
	for (const cv::Point2f &c : det.corners)
		nearEdge += c.x < 0.75 * spacing ? 1 : 0;
	printf("%zu corners, %d within 0.75 of a square (%.0f px) of the edge\n", det.ids.size(), nearEdge, spacing);
	EXPECT_GE(nearEdge, 3);
}

// A board half out of view at an image corner of a 640x480 camera with
// strong barrel distortion, turned 40 degrees: its markers are 6-9 px across.
// Their homographies (from four corners a fraction of a pixel off) throw a
// neighbour's centre up to three times the layout check's half square; the
// view is read, not refused as a wrong layout, and every corner is true.
TEST(CharucoSmallMarkers, AreNotTakenForTheWrongLayout)
{
	const PatternSpec p = parsed("charuco:10x7:0.025:0.015:DICT_4X4_50");
	const CameraModel cam = CameraModel::fromOpenCv(cv::Matx33d(520.0, 0.0, 322.0, 0.0, 515.0, 238.0, 0.0, 0.0, 1.0),
							{ -0.28, 0.09, 0.0008, -0.0005, 0.0 }, cv::Size(640, 480));
	RenderOptions o;
	o.supersample = 4;
	o.blurSigma = 0.5;
	o.noiseSigma = 2.0;
	RtCamBoard pose;
	pose.rvec = cv::Vec3d(-0.0305, 0.6977, 0.0837);
	pose.tvec = cv::Vec3d(-0.3377, -0.2067, 0.4643);
	const RenderedView view = Renderer(cam, o).renderTexture(drawBoard(p, 96), p, pose, 7);
	ASSERT_FALSE(view.cornersInside);
	CharucoOptions co;
	co.minCorners = 6;
	const CharucoDetection det = CharucoDetector(p, co).detect(view.image);
	printf("%d markers, %d misplaced, %zu corners: %s\n", det.markers, det.misplacedMarkers, det.ids.size(),
	       det.reason().c_str());
	ASSERT_TRUE(det.ok()) << det.reason();
	EXPECT_GE(det.markers, 8);
	EXPECT_LT(errorsAgainstTruth(det, view).max, 0.1);
}

TEST_F(CharucoRendered, SaysWhyItFails)
{
	const PatternSpec p = parsed("charuco:8x6:0.03:0.022:DICT_5X5_100");
	const cv::Mat blank(720, 1280, CV_8UC1, cv::Scalar(128));
	EXPECT_EQ(CharucoDetector(p).detect(blank).failure, CharucoDetection::Failure::NoMarkers);
	EXPECT_EQ(CharucoDetector(p).detect(cv::Mat()).failure, CharucoDetection::Failure::NotCharuco);
	// A colour-inverted board is found only when the pattern says so.
	const RenderedView view = render(parsed("charuco:8x6:0.03:0.022:DICT_5X5_100:inverted"),
					 poseAt(p, 10, 10, 0, 0, 0, 0.5));
	EXPECT_EQ(CharucoDetector(p).detect(view.image).failure, CharucoDetection::Failure::NoMarkers);
	EXPECT_TRUE(CharucoDetector(parsed("charuco:8x6:0.03:0.022:DICT_5X5_100:inverted")).detect(view.image).ok());
	// Fewer corners than asked for.
	CharucoOptions o;
	o.minCorners = 36;
	const RenderedView part = render(p, poseAt(p, 10, 15, 5, -0.36, 0.05, 0.5));
	EXPECT_EQ(CharucoDetector(p, o).detect(part.image).failure, CharucoDetection::Failure::TooFewCorners);
}

// The marker search runs under the frame's deadline, as a chessboard's: a
// search that overruns is Timeout, and while it still runs the next frame is
// Timeout at once rather than a second search piling up; with time the same
// frame is found.
TEST_F(CharucoRendered, MarkerSearchKeepsToTheTimeBudget)
{
	const PatternSpec p = parsed("charuco:8x6:0.03:0.022:DICT_5X5_100");
	const RenderedView view = render(p, poseAt(p, 10, -15, 0, 0.0, 0.0, 0.5));
	DetectorOptions tight;
	tight.timeBudgetMs = 0.01; // far less than any search takes
	const Detector det(p, tight);
	const auto t0 = std::chrono::steady_clock::now();
	EXPECT_EQ(det.detect(view.image).failure, Detection::Failure::Timeout);
	EXPECT_TRUE(det.searching());
	const Detection second = det.detect(view.image);
	EXPECT_EQ(second.failure, Detection::Failure::Timeout);
	// (How soon it says so is a timing: bench_detect's, not this test's.)
	for (int i = 0; i < 1000 && det.searching(); ++i)
		std::this_thread::sleep_for(std::chrono::milliseconds(5));
	EXPECT_FALSE(det.searching());
	printf("abandoned search ended after %.1f ms\n",
	       std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());

	DetectorOptions roomy;
	roomy.timeBudgetMs = 5000.0;
	const Detection found = Detector(p, roomy).detect(view.image);
	ASSERT_TRUE(found.found) << detectionFailureName(found.failure);
	EXPECT_EQ(static_cast<int>(found.ids.size()), p.cornerCount());
}

// The real frames: at least as many boards as OpenCV 4.6's own pipeline
// (detectMarkers on the inverted image, then interpolateCornersCharuco).
TEST(CharucoReal, CaliscopeFramesAtLeastAsGoodAsOpenCv)
{
	const std::filesystem::path dir = std::filesystem::path(CALIBD_TEST_DATA) / "caliscope-charuco-720p";
	if (!std::filesystem::exists(dir / "frame_000.png"))
		GTEST_SKIP() << "no " << dir << " (tests/data/caliscope-charuco-720p)";
	const PatternSpec p = parsed("charuco:4x5:0.054:0.0405:DICT_4X4_1000:inverted");
	constexpr int kMinCorners = 6;  // of the 12 this small board has
	CharucoOptions o;
	o.minCorners = kMinCorners;
	const CharucoDetector detector(p, o);
	const auto board = makeCharucoBoard(p);

	int ours = 0, theirs = 0, frames = 0;
	double ms = 0;
	printf("frame        calibd(corners)  opencv(corners)\n");
	for (int i = 0; i <= 46; i += 2) {
		char name[32];
		snprintf(name, sizeof(name), "frame_%03d.png", i);
		const cv::Mat grey = cv::imread((dir / name).string(), cv::IMREAD_GRAYSCALE);
		ASSERT_FALSE(grey.empty()) << name;
		++frames;
		const auto t0 = std::chrono::steady_clock::now();
		const CharucoDetection det = detector.detect(grey);
		ms += std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();

		std::vector<std::vector<cv::Point2f>> mc, rejected;
		std::vector<int> mi, ci;
		std::vector<cv::Point2f> cc;
		cv::aruco::detectMarkers(255 - grey, board->dictionary, mc, mi, cv::aruco::DetectorParameters::create(),
					 rejected);
		if (!mi.empty())
			cv::aruco::interpolateCornersCharuco(mc, mi, grey, board, cc, ci);
		const bool cvOk = static_cast<int>(ci.size()) >= kMinCorners;
		ours += det.ok();
		theirs += cvOk;
		printf("%s  %-3s (%2zu)         %-3s (%2zu)%s%s\n", name, det.ok() ? "yes" : "no", det.ids.size(),
		       cvOk ? "yes" : "no", ci.size(), det.ok() ? "" : "  ", det.reason().c_str());
	}
	printf("boards found: calibd %d / %d, OpenCV %d / %d; %.1f ms per frame\n", ours, frames, theirs, frames,
	       ms / frames);
	EXPECT_GE(ours, theirs);
	EXPECT_GE(ours, 20);
}

// A marker misread as one of elsewhere on the board (a decode error: a bit of
// glare, a small marker) disagrees with every neighbour of the id it was read as.
// The view is kept with that marker left out, not refused as a wrong layout, and
// no corner takes a wrong id; beyond a few such markers the view is refused.
TEST(CharucoMisreadMarkers, AFewAreLeftOutAndTheViewKept)
{
	const PatternSpec p = parsed("charuco:10x7:0.025:0.018:DICT_4X4_50");
	RenderOptions o;
	o.supersample = 4;
	const RenderedView view = Renderer(camera(), o).renderTexture(drawBoard(p, 96), p, poseAt(p, 15, -20, 5, 0, 0, 0.5), 3);
	ASSERT_TRUE(view.cornersInside);
	const CharucoDetector detector(p);
	const CharucoMarkers markers = detector.findMarkers(view.image);
	ASSERT_GE(markers.ids.size(), 30u);
	const CharucoDetection clean = detector.cornersFrom(view.image, markers);
	ASSERT_TRUE(clean.ok()) << clean.reason();
	EXPECT_EQ(clean.misreadMarkers, 0);

	// Marker 12 read as marker 30 (rows apart), marker 30 itself not found.
	CharucoMarkers misread = markers;
	for (size_t i = 0; i < misread.ids.size(); ++i)
		if (misread.ids[i] == 30) {
			misread.ids.erase(misread.ids.begin() + long(i));
			misread.corners.erase(misread.corners.begin() + long(i));
			break;
		}
	for (int &id : misread.ids)
		if (id == 12)
			id = 30;
	const CharucoDetection det = detector.cornersFrom(view.image, misread);
	ASSERT_TRUE(det.ok()) << det.reason();
	EXPECT_EQ(det.misreadMarkers, 1);
	EXPECT_GE(det.ids.size() + 4, clean.ids.size()); // at most the corners next to the two markers lost
	EXPECT_LT(errorsAgainstTruth(det, view).max, 0.2) << "a corner with a wrong id";

	// A quarter of the markers read as others: no vote is to be trusted then.
	CharucoMarkers many = markers;
	for (size_t i = 0; i < many.ids.size(); i += 4)
		many.ids[i] = (many.ids[i] + 17) % p.markerCount();
	const CharucoDetection refused = detector.cornersFrom(view.image, many);
	EXPECT_EQ(refused.failure, CharucoDetection::Failure::WrongLayout) << refused.reason();
}
