// Printable boards: the SVG is to scale, and a printed board rendered back
// through a camera (perspective, blur, noise) is detected with the right ids.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <regex>
#include <sstream>

#include <opencv2/calib3d.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "aprilgrid.h"
#include "board_print.h"
#include "charuco.h"
#include "renderer.h"
#include "test_support.h"

using namespace calibd;

namespace {

std::string slurp(const std::string &path)
{
	std::ifstream in(path, std::ios::binary);
	std::stringstream ss;
	ss << in.rdbuf();
	return ss.str();
}

std::string tempPath(const std::string &name)
{
	return (std::filesystem::temp_directory_path() / ("calibd_board_print_" + std::to_string(getpid()) + name)).string();
}

// The PNG page printBoard() writes for `o`, read back (the file removed); empty,
// with a test failure, when it was not written.
cv::Mat printedPage(const PrintOptions &o)
{
	std::string err;
	EXPECT_EQ(printBoard(o, &err), 0) << err;
	const cv::Mat page = cv::imread(o.output, cv::IMREAD_GRAYSCALE);
	std::filesystem::remove(o.output);
	return page;
}

// The camera that sees the printed boards: 1280x720 with barrel distortion,
// blur (sigma px) and noise (sigma grey levels).
Renderer printViewer(double blur, double noise)
{
	RenderOptions ro;
	ro.supersample = 3;
	ro.blurSigma = blur;
	ro.noiseSigma = noise;
	return Renderer(CameraModel::fromOpenCv(cv::Matx33d(900.0, 0.0, 642.3, 0.0, 903.5, 358.7, 0.0, 0.0, 1.0),
						{ -0.1, 0.03, 0.0, 0.0, 0.0 }, cv::Size(1280, 720)),
			ro);
}

} // namespace

TEST(BoardPrint, SvgSquaresAreToScaleAndCentred)
{
	for (const char *spec : { "charuco:5x7:0.03:0.022:DICT_5X5_100", "chessboard:6x4:0.025" }) {
		const PatternSpec p = parsed(spec);
		std::string err;
		const std::string svg = boardSvg(p, "a4", &err);
		ASSERT_FALSE(svg.empty()) << err;
		EXPECT_NE(svg.find("width=\"210.000mm\" height=\"297.000mm\""), std::string::npos);
		EXPECT_NE(svg.find(p.toString()), std::string::npos);  // the caption
		const std::regex rect("class=\"square\" x=\"([0-9.]+)\" y=\"([0-9.]+)\" width=\"([0-9.]+)\" height=\"([0-9.]+)\"");
		int n = 0;
		double maxX = 0;
		for (auto it = std::sregex_iterator(svg.begin(), svg.end(), rect); it != std::sregex_iterator(); ++it, ++n) {
			EXPECT_NEAR(std::stod((*it)[3]), p.squareSize * 1000.0, 1e-3) << spec;
			EXPECT_NEAR(std::stod((*it)[4]), p.squareSize * 1000.0, 1e-3) << spec;
			maxX = std::max(maxX, std::stod((*it)[1]) + std::stod((*it)[3]));
		}
		const int squares = p.squaresX() * p.squaresY();
		EXPECT_EQ(n, p.isCharuco() ? squares - p.markerCount() : (squares + 1) / 2) << spec;
		EXPECT_NEAR(maxX, p.squaresX() * p.squareSize * 1000.0, 1e-3) << spec;
		const std::smatch m = [&] {
			std::smatch mm;
			std::regex_search(svg, mm, std::regex("translate\\(([0-9.]+) "));
			return mm;
		}();
		ASSERT_EQ(m.size(), 2u);
		EXPECT_NEAR(std::stod(m[1]) * 2 + maxX, 210.0, 1e-3) << "centred";
	}
}

TEST(BoardPrint, RejectsWhatDoesNotFit)
{
	std::string err;
	EXPECT_TRUE(boardSvg(parsed("charuco:12x9:0.03:0.022:DICT_5X5_100"), "a4", &err).empty());
	EXPECT_NE(err.find("does not fit"), std::string::npos) << err;
	EXPECT_FALSE(boardSvg(parsed("charuco:12x8:0.03:0.022:DICT_5X5_100"), "a3", &err).empty()) << err;
	EXPECT_TRUE(boardSvg(parsed("chessboard:9x6:0.02"), "a5", &err).empty());
	EXPECT_NE(err.find("unknown paper"), std::string::npos);
	EXPECT_EQ(printBoard({ "charuco:4x5:0.03:0.02:DICT_4X4_50", "/tmp/x.pdf" }, &err), -1);
	EXPECT_NE(err.find(".svg or .png"), std::string::npos);
	EXPECT_EQ(printBoard({ "charuco:4x5:0.03", "/tmp/x.svg" }, &err), -1);
	EXPECT_NE(err.find("pattern 'charuco:4x5:0.03'"), std::string::npos);
}

TEST(BoardPrint, PngPageIsPaperSizedAtTheDpi)
{
	PrintOptions o;
	o.pattern = "charuco:5x7:0.03:0.022:DICT_5X5_100:legacy";
	o.output = tempPath(".png");
	o.paper = "letter";
	o.dpi = 150;
	const cv::Mat page = printedPage(o);
	ASSERT_FALSE(page.empty());
	std::string err;
	EXPECT_EQ(page.cols, static_cast<int>(std::lround(215.9 / 25.4 * 150)));
	EXPECT_EQ(page.rows, static_cast<int>(std::lround(279.4 / 25.4 * 150)));

	o.output = tempPath(".svg");
	ASSERT_EQ(printBoard(o, &err), 0) << err;
	EXPECT_NE(slurp(o.output).find("<svg"), std::string::npos);
	std::filesystem::remove(o.output);
}

// drawBoard's raster, seen by a camera with distortion, blur and noise, is
// found with the ids the truth expects, in both layouts.
TEST(BoardPrint, PrintedBoardRenderedBackIsDetected)
{
	const Renderer renderer = printViewer(0.9, 3.0);
	for (const char *spec : { "charuco:7x10:0.025:0.018:DICT_4X4_100", "charuco:7x10:0.025:0.018:DICT_4X4_100:legacy" }) {
		const PatternSpec p = parsed(spec);
		RtCamBoard pose;
		pose.rvec = cv::Vec3d(0.45, -0.35, 1.4);  // strong perspective, rotated in the image
		cv::Matx33d R;
		cv::Rodrigues(pose.rvec, R);
		pose.tvec = cv::Vec3d(0.0, 0.0, 0.6) - R * cv::Vec3d(0.5 * (p.cols - 1) * p.squareSize,
								   0.5 * (p.rows - 1) * p.squareSize, 0.0);
		const RenderedView view = renderer.renderTexture(drawBoard(p, 120), p, pose, 11);
		ASSERT_TRUE(view.cornersInside) << spec;
		const CharucoDetection det = CharucoDetector(p).detect(view.image);
		ASSERT_TRUE(det.ok()) << spec << ": " << det.reason();
		EXPECT_GE(static_cast<int>(det.ids.size()), p.cornerCount() - 2) << spec;
		auto worstError = [&](const CharucoDetection &d) {
			double w = 0;
			for (size_t i = 0; i < d.ids.size(); ++i)
				w = std::max(w, static_cast<double>(cv::norm(d.corners[i] - view.corners[d.ids[i]])));
			return w;
		};
		const double worst = worstError(det);
		printf("%s: %zu / %d corners, worst %.3f px from the truth\n", spec, det.ids.size(), p.cornerCount(), worst);
		EXPECT_LT(worst, 0.3) << spec << ": an id maps to the wrong corner";

		// The other layout's detector does not give this board's corners: the layout option matters.
		PatternSpec other = p;
		other.legacy = !p.legacy;
		const CharucoDetection wrong = CharucoDetector(other).detect(view.image);
		printf("  read as the other layout: %s\n", wrong.reason().c_str());
		EXPECT_EQ(wrong.failure, CharucoDetection::Failure::WrongLayout) << spec;
	}
}

namespace {

// The rows and columns of a page's board: the first band of rows from the top
// that holds black (the caption is below it, past a white gap), and the
// columns of black within it. Pixel edges: [x0, x1) x [y0, y1).
cv::Rect boardOnPage(const cv::Mat &page)
{
	cv::Mat dark = page < 128;
	int y0 = 0;
	while (y0 < page.rows && cv::countNonZero(dark.row(y0)) == 0)
		++y0;
	int y1 = y0;
	while (y1 < page.rows && cv::countNonZero(dark.row(y1)) > 0)
		++y1;
	cv::Rect box = cv::boundingRect(dark.rowRange(y0, y1));
	box.y += y0;
	return box;
}

} // namespace

// --print-board's PNG of Kalibr's 6x6 grid, seen by a camera (perspective,
// distortion, blur, noise): every one of its 36 tags is read by OpenCV's
// AprilTag dictionary and all 144 corners are found, each where the board's
// geometry (PatternSpec::boardPoint) puts it: the page is drawn to scale.
TEST(BoardPrint, PrintedAprilgridRenderedBackIsDetectedWhole)
{
	PrintOptions o;
	o.pattern = "aprilgrid:6x6:0.02:0.3";
	o.output = tempPath("_aprilgrid.png");
	o.dpi = 300;
	const cv::Mat page = printedPage(o);
	ASSERT_FALSE(page.empty());

	const PatternSpec p = parsed(o.pattern);
	const double mpp = 0.0254 / o.dpi, spacing = p.tagSpacing * p.tagSize;
	const cv::Rect box = boardOnPage(page);
	const double extent = p.tagCols * (1.0 + p.tagSpacing) * p.tagSize + spacing;
	EXPECT_NEAR(box.width * mpp, extent, 2 * mpp);
	EXPECT_NEAR(box.height * mpp, extent, 2 * mpp);
	BoardImage texture;
	texture.image = page;
	texture.metresPerPixel = mpp;
	// The top-left black square starts a spacing before the top-left corner.
	texture.origin = { -spacing - box.x * mpp, -spacing - box.y * mpp };

	RtCamBoard pose;
	pose.rvec = cv::Vec3d(0.3, -0.25, 0.2);
	cv::Matx33d R;
	cv::Rodrigues(pose.rvec, R);
	const cv::Point3d c = 0.5 * (p.boardPoint(0) + p.boardPoint(p.cornerCount() - 1));
	pose.tvec = cv::Vec3d(0.0, 0.0, 0.33) - R * cv::Vec3d(c.x, c.y, 0.0);
	const RenderedView view = printViewer(0.7, 2.0).renderTexture(texture, p, pose, 5);
	ASSERT_TRUE(view.cornersInside);

	const AprilgridDetector detector(p);
	EXPECT_EQ(detector.findMarkers(view.image).ids.size(), 36u);
	const AprilgridDetection det = detector.detect(view.image);
	ASSERT_TRUE(det.ok()) << det.reason();
	EXPECT_EQ(det.ids.size(), 144u);
	double worst = 0.0;
	for (size_t i = 0; i < det.ids.size(); ++i)
		worst = std::max(worst, static_cast<double>(cv::norm(det.corners[i] - view.corners[det.ids[i]])));
	printf("printed AprilGrid: %zu / 144 corners, worst %.3f px from the truth\n", det.ids.size(), worst);
	EXPECT_LT(worst, 0.3) << "an id maps to the wrong corner, or the page is not to scale";
}
