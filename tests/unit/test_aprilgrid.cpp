// AprilGrid targets: the spec and Kalibr's target file, corners numbered and
// placed as Kalibr places them, and detection on rendered views against the
// truth (beside a chessboard rendered the same way).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>

#include <opencv2/aruco/dictionary.hpp>
#include <opencv2/calib3d.hpp>

#include "aprilgrid.h"
#include "board_print.h"
#include "detector.h"
#include "renderer.h"
#include "test_support.h"

using namespace calibd;

namespace {

std::string writeTemp(const std::string &name, const std::string &text)
{
	const auto path = std::filesystem::temp_directory_path() / ("calibd_aprilgrid_" + std::to_string(getpid()) + name);
	std::ofstream(path) << text;
	return path.string();
}

CameraModel camera()
{
	return CameraModel::fromOpenCv(cv::Matx33d(900.0, 0.0, 642.3, 0.0, 903.5, 358.7, 0.0, 0.0, 1.0),
				       { -0.08, 0.02, 0.0, 0.0, 0.0 }, cv::Size(1280, 720));
}

// A grid facing the camera (its z axis away from it), centred at (x, y, z), tilted about x and y.
RtCamBoard gridPose(const PatternSpec &p, double rxDeg, double ryDeg, double x, double y, double z)
{
	const double d = CV_PI / 180.0;
	cv::Matx33d Rx, Ry;
	cv::Rodrigues(cv::Vec3d(rxDeg * d, 0, 0), Rx);
	cv::Rodrigues(cv::Vec3d(0, ryDeg * d, 0), Ry);
	const cv::Matx33d R = Ry * Rx;
	const cv::Point3d c = 0.5 * (p.boardPoint(0) + p.boardPoint(p.cornerCount() - 1));
	RtCamBoard pose;
	cv::Rodrigues(R, pose.rvec);
	pose.tvec = cv::Vec3d(x, y, z) - R * cv::Vec3d(c.x, c.y, c.z);
	return pose;
}

} // namespace

TEST(Aprilgrid, SpecParsesWithKalibrsDefaults)
{
	const PatternSpec p = parsed("aprilgrid:6x6:0.088:0.3");
	EXPECT_TRUE(p.isAprilgrid());
	EXPECT_TRUE(p.hasMarkers());
	EXPECT_EQ(p.tagCols, 6);
	EXPECT_EQ(p.tagRows, 6);
	EXPECT_EQ(p.cols, 12);
	EXPECT_EQ(p.rows, 12);
	EXPECT_EQ(p.cornerCount(), 144);
	EXPECT_EQ(p.markerCount(), 36);
	EXPECT_EQ(p.dictionary, "DICT_APRILTAG_36h11");
	EXPECT_EQ(p.dictionaryId, cv::aruco::DICT_APRILTAG_36h11);
	EXPECT_DOUBLE_EQ(p.tagSize, 0.088);
	EXPECT_DOUBLE_EQ(p.tagSpacing, 0.3);
	EXPECT_EQ(p.toString(), "aprilgrid:6x6:0.088:0.3");
	EXPECT_EQ(parsed(p.toString()).toString(), p.toString());
	const PatternSpec q = parsed("aprilgrid:4x3:0.05:0.25:DICT_APRILTAG_25h9");
	EXPECT_EQ(q.dictionary, "DICT_APRILTAG_25h9");
	EXPECT_EQ(q.toString(), "aprilgrid:4x3:0.05:0.25:DICT_APRILTAG_25h9");
}

TEST(Aprilgrid, BadSpecsAreRefused)
{
	for (const char *spec : { "aprilgrid:6x6:0.088", "aprilgrid:6x6:0.088:0.3:DICT_APRILTAG_36h11:x", "aprilgrid:6:0.088:0.3",
				  "aprilgrid:1x6:0.088:0.3", "aprilgrid:6x6:-0.088:0.3", "aprilgrid:6x6:0:0.3",
				  "aprilgrid:6x6:0.088:0", "aprilgrid:6x6:0.088:1.5", "aprilgrid:6x6:abc:0.3",
				  "aprilgrid:6x6:0.088:0.3:DICT_4X4_50", "aprilgrid:6x6:0.088:0.3:DICT_APRILTAG_16h5" }) {
		std::string err;
		EXPECT_FALSE(PatternSpec::parse(spec, &err)) << spec;
		EXPECT_NE(err.find(spec), std::string::npos) << err;
	}
}

// Kalibr's GridCalibrationTargetAprilgrid: point r*cols + c at
// ((c/2)(1+s)t + (c%2)t, (r/2)(1+s)t + (r%2)t), y up the print, tag i's
// corners from baseId = (i / tagCols) * 2 cols + (i % tagCols) * 2. The board
// frame is a chessboard's: Kalibr's y is Y - y, Y the top row's, z is -z.
TEST(Aprilgrid, CornersArePlacedAndNumberedAsKalibrDoes)
{
	const PatternSpec p = parsed("aprilgrid:6x6:0.088:0.3");
	const double t = 0.088, pitch = 1.3 * 0.088, top = 5 * pitch + t;
	auto kalibr = [&](int k) {
		const cv::Point3d b = p.boardPoint(k);
		EXPECT_EQ(b.z, 0.0);
		return cv::Point2d(b.x, top - b.y);
	};
	EXPECT_EQ(p.boardPoint(132), cv::Point3d(0, 0, 0)); // the top-left corner: the chessboard's origin
	EXPECT_NEAR(cv::norm(kalibr(0) - cv::Point2d(0, 0)), 0.0, 1e-15);
	EXPECT_NEAR(cv::norm(kalibr(1) - cv::Point2d(t, 0)), 0.0, 1e-15);
	EXPECT_NEAR(kalibr(2).x, pitch, 1e-15);
	EXPECT_NEAR(kalibr(12).y, t, 1e-15);
	EXPECT_NEAR(kalibr(24).y, pitch, 1e-15);
	const cv::Point2d last = kalibr(143);
	EXPECT_NEAR(last.x, 5 * pitch + t, 1e-12);
	EXPECT_NEAR(last.y, 5 * pitch + t, 1e-12);
	for (int tag : { 0, 7, 35 }) {
		const int base = (tag / 6) * 2 * 12 + (tag % 6) * 2;
		// OpenCV's order on a tag printed as Kalibr prints it (turned by 180°):
		// bottom-right, bottom-left, top-left, top-right of the printed tag.
		EXPECT_EQ(aprilgridTagCornerIds(p, tag), (std::vector<int>{ base + 1, base, base + 12, base + 13 })) << tag;
	}
	EXPECT_FALSE(p.cornersCollinear({ 0, 1, 12 }));
	EXPECT_TRUE(p.cornersCollinear({ 0, 1, 2, 3 }));
	EXPECT_TRUE(p.cornersCollinear({ 0, 13, 26 })); // the diagonal: x = y on the board
	EXPECT_FALSE(p.cornersCollinear({ 0, 13, 27 }));
}

// Kalibr prints tag i of t36h11 with code bit 35 - (6 r + c) at data row r
// (from the top), column c, a set bit white (kalibr_create_target_pdf: bits
// drawn from the code's low bits, then turned by 180°). That is OpenCV's tag
// turned by 180°, so OpenCV's first corner is the printed tag's bottom-right
// (aprilgridTagCornerIds), and drawBoard draws the tags as Kalibr prints them.
TEST(Aprilgrid, TagsArePrintedAsKalibrPrintsThem)
{
	const PatternSpec p = parsed("aprilgrid:6x6:0.03:0.3");
	const auto dict = cv::aruco::getPredefinedDictionary(cv::aruco::DICT_APRILTAG_36h11);
	const BoardImage board = drawBoard(p, 10, 2.0);
	const double bit = 0.003, mpp = board.metresPerPixel;
	const std::pair<int, uint64_t> kalibr[] = { { 0, 0xd5d628584ULL }, { 1, 0xd97f18b49ULL }, { 35, 0x686d7002aULL } };
	for (const auto &[id, code] : kalibr) {
		cv::Mat opencv = cv::aruco::Dictionary::getBitsFromByteList(dict->bytesList.rowRange(id, id + 1), 6);
		cv::rotate(opencv, opencv, cv::ROTATE_180);
		// The tag's top-left corner on the board (y down), then each data cell's centre in the raster.
		const cv::Point3d bottomLeft = p.boardPoint(aprilgridTagCornerIds(p, id)[1]);
		for (int r = 0; r < 6; ++r)
			for (int c = 0; c < 6; ++c) {
				const unsigned white = (code >> (35 - (6 * r + c))) & 1u;
				EXPECT_EQ(opencv.at<uint8_t>(r, c), white) << "tag " << id << " bit " << r << "," << c;
				const double x = bottomLeft.x + (2 + c + 0.5) * bit, y = bottomLeft.y - 0.03 + (2 + r + 0.5) * bit;
				const int u = static_cast<int>((x - board.origin.x) / mpp), v = static_cast<int>((y - board.origin.y) / mpp);
				EXPECT_EQ(board.image.at<uint8_t>(v, u) > 128, white == 1u) << "drawn tag " << id << " bit " << r << "," << c;
			}
	}
}

TEST(Aprilgrid, KalibrTargetFileGivesTheSamePattern)
{
	// Kalibr's documentation, "Calibration targets".
	const std::string path = writeTemp("april_6x6.yaml", "target_type: 'aprilgrid' #gridtype\n"
							     "tagCols: 6               #number of apriltags\n"
							     "tagRows: 6               #number of apriltags\n"
							     "tagSize: 0.088           #size of apriltag, edge to edge [m]\n"
							     "tagSpacing: 0.3          #ratio of space between tags to tagSize\n");
	const PatternSpec file = parsed("kalibr:" + path);
	const PatternSpec spec = parsed("aprilgrid:6x6:0.088:0.3");
	EXPECT_EQ(file.toString(), spec.toString());
	EXPECT_EQ(file.kind, spec.kind);
	EXPECT_EQ(file.tagSize, spec.tagSize);
	EXPECT_EQ(file.tagSpacing, spec.tagSpacing);
	EXPECT_EQ(file.boardPoints(), spec.boardPoints());
	std::filesystem::remove(path);

	const std::string chess = writeTemp("checker.yaml", "target_type: 'checkerboard' #gridtype\n"
							    "targetCols: 6               #number of internal chessboard corners\n"
							    "targetRows: 7               #number of internal chessboard corners\n"
							    "rowSpacingMeters: 0.06      #size of one chessboard square [m]\n"
							    "colSpacingMeters: 0.06      #size of one chessboard square [m]\n");
	EXPECT_EQ(parsed("kalibr:" + chess).toString(), parsed("chessboard:6x7:0.06").toString());
	std::filesystem::remove(chess);
}

TEST(Aprilgrid, MalformedTargetFilesAreRefusedWithFileAndKey)
{
	const std::string good = "target_type: aprilgrid\ntagCols: 6\ntagRows: 6\ntagSize: 0.088\ntagSpacing: 0.3\n";
	struct Case {
		std::string text, key;
	};
	const Case cases[] = {
		{ "tagCols: 6\n", "target_type" },
		{ "target_type: circlegrid\n", "target_type" },
		{ "target_type: aprilgrid\ntagRows: 6\ntagSize: 0.088\ntagSpacing: 0.3\n", "tagCols" },
		{ "target_type: aprilgrid\ntagCols: six\ntagRows: 6\ntagSize: 0.088\ntagSpacing: 0.3\n", "tagCols" },
		{ "target_type: aprilgrid\ntagCols: 6.5\ntagRows: 6\ntagSize: 0.088\ntagSpacing: 0.3\n", "tagCols" },
		{ "target_type: aprilgrid\ntagCols: 6\ntagRows: -6\ntagSize: 0.088\ntagSpacing: 0.3\n", "tagRows" },
		{ "target_type: aprilgrid\ntagCols: 6\ntagRows: 6\ntagSize: [1]\ntagSpacing: 0.3\n", "tagSize" },
		{ "target_type: aprilgrid\ntagCols: 6\ntagRows: 6\ntagSize: -0.088\ntagSpacing: 0.3\n", "tag size" },
		{ "target_type: aprilgrid\ntagCols: 6\ntagRows: 6\ntagSize: 0.088\ntagSpacing: 0\n", "spacing" },
		{ "target_type: checkerboard\ntargetCols: 6\ntargetRows: 7\nrowSpacingMeters: 0.06\ncolSpacingMeters: 0.05\n",
		  "colSpacingMeters" },
		{ "target_type: checkerboard\ntargetCols: 6\ntargetRows: 7\nrowSpacingMeters: 0.06\n", "colSpacingMeters" },
		{ "target_type: [aprilgrid\n", "not YAML" },
	};
	ASSERT_TRUE(PatternSpec::parse("kalibr:" + writeTemp("good.yaml", good), nullptr));
	for (const Case &c : cases) {
		const std::string path = writeTemp("bad.yaml", c.text);
		std::string err;
		EXPECT_FALSE(PatternSpec::parse("kalibr:" + path, &err)) << c.text;
		EXPECT_NE(err.find(path), std::string::npos) << err;
		EXPECT_NE(err.find(c.key), std::string::npos) << err;
		std::filesystem::remove(path);
	}
	std::string err;
	EXPECT_FALSE(PatternSpec::parse("kalibr:/nonexistent/april.yaml", &err));
	EXPECT_NE(err.find("/nonexistent/april.yaml"), std::string::npos) << err;
}

namespace {

struct CornerErrors {
	double sumSq = 0.0, worst = 0.0;
	int n = 0;
	double rms() const { return n ? std::sqrt(sumSq / n) : 0.0; }
};

void addErrors(const Detection &d, const RenderedView &view, CornerErrors *e)
{
	for (size_t i = 0; i < d.corners.size(); ++i) {
		const int k = d.ids.empty() ? static_cast<int>(i) : d.ids[i];
		const double err = cv::norm(d.corners[i] - view.corners[k]);
		e->sumSq += err * err;
		e->worst = std::max(e->worst, err);
		++e->n;
	}
}

} // namespace

TEST(Aprilgrid, RenderedGridIsFoundWholeWithKalibrsIds)
{
	const PatternSpec p = parsed("aprilgrid:6x6:0.03:0.3");
	RenderOptions ro;
	ro.blurSigma = 0.7;
	ro.noiseSigma = 2.0;
	const Renderer renderer(camera(), ro);
	const RenderedView view = renderer.render(p, gridPose(p, 20.0, -25.0, 0.0, 0.0, 0.45), 3);
	ASSERT_TRUE(view.cornersInside);
	const Detector det(p, stillOptions());
	const Detection d = det.detect(view.image);
	ASSERT_TRUE(d.found) << detectionFailureName(d.failure);
	EXPECT_GE(d.ids.size(), 140u); // the noise may cost a corner's saddle fit here and there
	CornerErrors e;
	addErrors(d, view, &e);
	printf("whole grid: %zu corners, RMS %.4f px, worst %.4f px from the truth\n", d.ids.size(), e.rms(), e.worst);
	EXPECT_LT(e.worst, 0.25) << "an id maps to the wrong corner";
}

TEST(Aprilgrid, PartialViewKeepsTheCornersItSees)
{
	const PatternSpec p = parsed("aprilgrid:6x6:0.03:0.3");
	const Renderer renderer(camera());
	// Shifted left: the left third of the grid is out of the image.
	const RenderedView view = renderer.render(p, gridPose(p, 10.0, 15.0, -0.34, 0.0, 0.5));
	ASSERT_FALSE(view.cornersInside);
	const Detection d = Detector(p, stillOptions()).detect(view.image);
	ASSERT_TRUE(d.found) << detectionFailureName(d.failure);
	EXPECT_LT(d.ids.size(), 144u);
	EXPECT_GE(d.ids.size(), 48u);
	std::string why;
	EXPECT_TRUE(p.validCornerIds(d.ids, d.corners.size(), &why)) << why;
	CornerErrors e;
	addErrors(d, view, &e);
	EXPECT_LT(e.worst, 0.25);
}

// A tag decoded with another tag's id lands away from where its neighbours put
// it: the view is refused rather than given corners with wrong ids.
TEST(Aprilgrid, WrongDecodeIsRefused)
{
	const PatternSpec p = parsed("aprilgrid:6x6:0.03:0.3");
	const RenderedView view = Renderer(camera()).render(p, gridPose(p, 15.0, 10.0, 0.0, 0.0, 0.45));
	const AprilgridDetector det(p);
	CharucoMarkers tags = det.findMarkers(view.image);
	ASSERT_EQ(tags.ids.size(), 36u);
	ASSERT_TRUE(det.cornersFrom(view.image, tags).ok());
	for (int &id : tags.ids)
		if (id == 14)
			id = 3; // tag 14's neighbours are not tag 3's
		else if (id == 3)
			id = 14;
	const AprilgridDetection wrong = det.cornersFrom(view.image, tags);
	EXPECT_EQ(wrong.failure, AprilgridDetection::Failure::Misplaced) << wrong.reason();

	// Tags two apart, one misread as a tag next to another: refused, or at
	// least none of the misread tag's corners kept.
	CharucoMarkers sparse;
	for (size_t i = 0; i < tags.ids.size(); ++i) {
		const int id = tags.ids[i], row = id / 6, col = id % 6;
		if (row % 2 == 0 && col % 2 == 0) {
			sparse.ids.push_back(id == 14 ? 15 : id);
			sparse.corners.push_back(tags.corners[i]);
		}
	}
	const AprilgridDetection checked = det.cornersFrom(view.image, sparse);
	const std::vector<int> misread = aprilgridTagCornerIds(p, 15);
	for (int k : checked.ids)
		EXPECT_TRUE(std::find(misread.begin(), misread.end(), k) == misread.end()) << "corner " << k << " kept";
	printf("sparse tags, one misread: %s\n", checked.ok() ? "corners kept" : checked.reason().c_str());
}

// The same renderer, lens, blur and noise, a set of poses each: the grid's
// corners are at least as close to the truth as the chessboard's.
TEST(Aprilgrid, CornerRmsIsNoWorseThanTheChessboards)
{
	RenderOptions ro;
	ro.blurSigma = 0.8;
	ro.noiseSigma = 2.0;
	const Renderer renderer(camera(), ro);
	auto rmsOver = [&](const PatternSpec &p) {
		CornerErrors e;
		const Detector det(p, stillOptions());
		int views = 0;
		for (const RtCamBoard &pose : generatePoses(camera(), p, 6, 17)) {
			const RenderedView view = renderer.render(p, pose, 100 + views);
			const Detection d = det.detect(view.image);
			views += d.found ? 1 : 0;
			if (d.found)
				addErrors(d, view, &e);
		}
		printf("%s: %d views, %d corners, RMS %.4f px, worst %.4f px\n", p.toString().c_str(), views, e.n, e.rms(),
		       e.worst);
		EXPECT_GE(views, 5) << p.toString();
		return e.rms();
	};
	const double april = rmsOver(parsed("aprilgrid:6x6:0.03:0.3"));
	const double chess = rmsOver(parsed("chessboard:9x6:0.025"));
	EXPECT_LE(april, chess);
}
