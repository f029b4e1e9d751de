// The bundled real ChArUco sets, one case per camera: calibd's detector beside
// OpenCV 4.6's default pipeline (detectMarkers with default DetectorParameters,
// then interpolateCornersCharuco; on the inverted image for a board printed
// inverted) on the same images, a view counted when it has at least the
// corners the gate asks for (GateOptions::minCharucoCorners). calibd must find
// every board OpenCV finds; where both have a corner id they must agree to
// within a fraction of the grid spacing (a wrong id is a whole square off);
// calibd's RMS (its solver, the 5-coefficient model) must not be above
// calibrateCameraCharuco's (flags 0) on the same corners, and on the corner
// ids both find calibd's corners must fit no worse than OpenCV's (the same
// solver on both). calibd's own corners reach farther out on the dense board,
// where the residuals are larger; its solver on its corners beside OpenCV on
// OpenCV's is printed.
//   charuco-pycamset-1280 1/ 2/ 3/: a dense 20x20 board running off the edges;
//   charuco-photonvision-lifecam-legacy 640x480/ 1280x720/: the legacy layout.
// OpenCV 4.6 cannot make a legacy board with an even row count; as in the
// sets' SOURCE.md, a legacy WxH board is rows 1..H of a 4.6 Wx(H+1) board:
// marker id m is passed to OpenCV as m + W/2, and its corner id c is c - (W-1).

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <opencv2/aruco/charuco.hpp>
#include <opencv2/imgcodecs.hpp>

#include "calibrator.h"
#include "charuco.h"
#include "detector.h"
#include "pose_gate.h"

using namespace calibd;
namespace fs = std::filesystem;

namespace {

struct RealSet {
	const char *name;   // test name
	const char *folder; // under tests/data
	const char *camera; // sub-folder of one camera
	const char *board;  // the pattern (the set's board.txt)
};

void PrintTo(const RealSet &s, std::ostream *os)
{
	*os << s.folder << "/" << s.camera;
}

std::vector<std::string> imagesIn(const fs::path &dir)
{
	std::vector<std::string> names;
	if (!fs::is_directory(dir))
		return names;
	for (const auto &e : fs::directory_iterator(dir)) {
		const std::string ext = e.path().extension().string();
		if (ext == ".jpg" || ext == ".png")
			names.push_back(e.path().filename().string());
	}
	// cal2 before cal10: by length, then by name.
	std::sort(names.begin(), names.end(), [](const std::string &a, const std::string &b) {
		return a.size() != b.size() ? a.size() < b.size() : a < b;
	});
	return names;
}

// OpenCV 4.6's board for the pattern, and how ids map between them.
struct OpenCvBoard {
	cv::Ptr<cv::aruco::CharucoBoard> board;
	int markerShift = 0; // OpenCV's marker id = ours + markerShift
	int cornerShift = 0; // our corner id = OpenCV's - cornerShift

	explicit OpenCvBoard(const PatternSpec &p)
	{
		const int w = p.squaresX(), h = p.squaresY();
		const bool emulate = p.legacy && h % 2 == 0;
		board = cv::aruco::CharucoBoard::create(w, emulate ? h + 1 : h, static_cast<float>(p.squareSize),
							static_cast<float>(p.markerSize),
							cv::aruco::getPredefinedDictionary(p.dictionaryId));
		if (emulate) {
			markerShift = w / 2;
			cornerShift = w - 1;
		}
	}
};

struct View {
	std::string name;
	std::vector<cv::Point2f> corners;
	std::vector<int> ids; // calibd's ids
	double spacing = 0.0; // calibd's only
};

// OpenCV's default pipeline, its corner ids in calibd's numbering.
View openCvView(const std::string &name, const cv::Mat &grey, const PatternSpec &p, const OpenCvBoard &b)
{
	View v{ name, {}, {} };
	const cv::Mat search = p.inverted ? cv::Mat(255 - grey) : grey;
	std::vector<std::vector<cv::Point2f>> markers, rejected;
	std::vector<int> markerIds;
	cv::aruco::detectMarkers(search, b.board->dictionary, markers, markerIds,
				 cv::aruco::DetectorParameters::create(), rejected);
	std::vector<std::vector<cv::Point2f>> onBoard;
	std::vector<int> shifted;
	const int nMarkers = static_cast<int>(b.board->ids.size());
	for (size_t i = 0; i < markerIds.size(); ++i)
		if (markerIds[i] + b.markerShift < nMarkers) {
			onBoard.push_back(markers[i]);
			shifted.push_back(markerIds[i] + b.markerShift);
		}
	if (shifted.empty())
		return v;
	std::vector<cv::Point2f> corners;
	std::vector<int> ids;
	cv::aruco::interpolateCornersCharuco(onBoard, shifted, search, b.board, corners, ids);
	for (size_t i = 0; i < ids.size(); ++i) {
		if (ids[i] < b.cornerShift)
			continue;
		v.corners.push_back(corners[i]);
		v.ids.push_back(ids[i] - b.cornerShift);
	}
	return v;
}

double median(std::vector<double> v)
{
	if (v.empty())
		return 0.0;
	std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
	return v[v.size() / 2];
}

// Largest distance, over the ids both views have, in units of calibd's spacing.
double worstAgreement(const View &ours, const View &theirs, int *common)
{
	double worst = 0.0;
	*common = 0;
	for (size_t i = 0; i < theirs.ids.size(); ++i) {
		const auto it = std::find(ours.ids.begin(), ours.ids.end(), theirs.ids[i]);
		if (it == ours.ids.end())
			continue;
		++*common;
		const cv::Point2f a = ours.corners[it - ours.ids.begin()];
		worst = std::max(worst, cv::norm(a - theirs.corners[i]) / ours.spacing);
	}
	return worst;
}

const char *const kPycamset = "charuco-pycamset-1280";
const char *const kPycamsetBoard = "charuco:20x20:0.004:0.0032:DICT_4X4_1000";
const char *const kLifecam = "charuco-photonvision-lifecam-legacy";
const char *const kLifecamBoard = "charuco:8x8:0.0254:0.01905:DICT_4X4_1000:legacy";

// calibrateCameraCharuco (flags 0) on views in calibd's ids; prints its camera.
double openCvRms(const OpenCvBoard &b, cv::Size size, const std::vector<View> &views, const char *label,
		 cv::Matx33d *K = nullptr)
{
	std::vector<std::vector<cv::Point2f>> corners;
	std::vector<std::vector<int>> ids;
	for (const View &v : views) {
		corners.push_back(v.corners);
		ids.emplace_back();
		for (int id : v.ids)
			ids.back().push_back(id + b.cornerShift);
	}
	cv::Mat k, d;
	std::vector<cv::Mat> rvecs, tvecs;
	const double rms = cv::aruco::calibrateCameraCharuco(corners, ids, b.board, size, k, d, rvecs, tvecs, 0);
	printf("  calibrateCameraCharuco, %s (%zu views): RMS %.4f px, fx %.1f fy %.1f cx %.1f cy %.1f\n", label,
	       views.size(), rms, k.at<double>(0, 0), k.at<double>(1, 1), k.at<double>(0, 2), k.at<double>(1, 2));
	if (K)
		*K = k;
	return rms;
}

// The corners of `a` whose ids `b` has too, in the views both have (at least 6 each).
std::vector<View> commonCorners(const std::vector<View> &a, const std::vector<View> &b)
{
	std::vector<View> out;
	for (const View &v : a)
		for (const View &t : b) {
			if (t.name != v.name)
				continue;
			View c{ v.name, {}, {}, v.spacing };
			for (size_t i = 0; i < v.ids.size(); ++i)
				if (std::find(t.ids.begin(), t.ids.end(), v.ids[i]) != t.ids.end()) {
					c.corners.push_back(v.corners[i]);
					c.ids.push_back(v.ids[i]);
				}
			if (c.ids.size() >= 6)
				out.push_back(std::move(c));
		}
	return out;
}

// calibd's solver (robust pass on) on its views, and calibrateCameraCharuco on
// the same corners: the solver must fit them no worse. Then the corners each
// finds on the same images, and those both find, under the same solver: on
// the ids both have, calibd's corners must fit no worse than OpenCV's.
void compareCalibrations(const PatternSpec &pattern, const OpenCvBoard &b, cv::Size size,
			 const std::vector<View> &ours, const std::vector<View> &theirs)
{
	std::vector<ViewObservation> views;
	for (const View &v : ours)
		views.push_back({ v.name, v.corners, v.ids });
	CalibrationError err;
	const auto calib = Calibrator().calibrate(pattern, size, views, &err);
	ASSERT_TRUE(calib) << err.message;
	const CameraModel &m = calib->model;
	printf("calibd's solver on its %zu views: RMS %.4f px over %d corners (%d dropped, %zu views), fx %.1f fy "
	       "%.1f cx %.1f cy %.1f\n",
	       views.size(), calib->rms, calib->cornersUsed, calib->outliersDropped, calib->droppedViews.size(),
	       m.fx(), m.fy(), m.cx(), m.cy());
	const double cvOnOurs = openCvRms(b, size, ours, "calibd's corners");
	cv::Matx33d K;
	const double cvOnTheirs = openCvRms(b, size, theirs, "OpenCV's corners", &K);
	EXPECT_LE(calib->rms, cvOnOurs);
	EXPECT_LE(calib->outliersDropped, calib->cornersUsed / 20) << "the robust pass should drop a few corners";
	EXPECT_NEAR(m.fx(), K(0, 0), 0.03 * m.fx()) << "both fit the same camera";

	const std::vector<View> oursCommon = commonCorners(ours, theirs), theirsCommon = commonCorners(theirs, ours);
	ASSERT_GE(oursCommon.size(), 4u);
	const double a = openCvRms(b, size, oursCommon, "calibd's corners on the ids both find");
	const double c = openCvRms(b, size, theirsCommon, "OpenCV's corners on the ids both find");
	EXPECT_LE(a, c);
	printf("RMS: calibd %.4f px (its corners, its solver) vs OpenCV %.4f px (its corners, its solver); "
	       "same corners %.4f vs %.4f\n",
	       calib->rms, cvOnTheirs, a, c);
}

class RealCharucoSet : public ::testing::TestWithParam<RealSet> {};

TEST_P(RealCharucoSet, FindsEveryBoardOpenCvFindsAndFitsNoWorse)
{
	const RealSet &set = GetParam();
	const fs::path root = fs::path(CALIBD_TEST_DATA) / set.folder;
	const fs::path dir = root / set.camera;
	const std::vector<std::string> images = imagesIn(dir);
	if (images.empty())
		GTEST_SKIP() << "no images in " << dir << " (tests/data/" << set.folder << ")";
	std::string why;
	const auto pattern = PatternSpec::parse(set.board, &why);
	ASSERT_TRUE(pattern) << why;
	const int minCorners = GateOptions{}.minCharucoCorners;

	DetectorOptions options; // stills, as calibd --once on a directory
	options.timeBudgetMs = 10000.0;
	options.exhaustive = true;
	const Detector detector(*pattern, options);
	const OpenCvBoard cvBoard(*pattern);
	std::vector<View> ours, theirs;
	std::vector<double> ourCounts, theirCounts;
	cv::Size size;
	int missed = 0;
	double worst = 0.0;
	printf("%-16s calibd  OpenCV  common  worst/spacing\n", "image");
	for (const std::string &name : images) {
		const cv::Mat grey = cv::imread((dir / name).string(), cv::IMREAD_GRAYSCALE);
		ASSERT_FALSE(grey.empty()) << name;
		size = grey.size();
		const Detection d = detector.detect(grey);
		const View o{ name, d.corners, d.ids, d.cornerSpacing };
		View t = openCvView(name, grey, *pattern, cvBoard);
		const bool oursOk = d.found && static_cast<int>(o.ids.size()) >= minCorners;
		const bool theirsOk = static_cast<int>(t.ids.size()) >= minCorners;
		int common = 0;
		const double w = d.found ? worstAgreement(o, t, &common) : 0.0;
		worst = std::max(worst, w);
		printf("%-16.16s %6zu  %6zu  %6d  %.2f%s\n", name.c_str(), o.ids.size(), t.ids.size(), common, w,
		       theirsOk && !oursOk ? "  MISSED" : "");
		missed += theirsOk && !oursOk;
		if (oursOk) {
			ours.push_back(o);
			ourCounts.push_back(static_cast<double>(o.ids.size()));
		}
		if (theirsOk) {
			theirs.push_back(std::move(t));
			theirCounts.push_back(static_cast<double>(theirs.back().ids.size()));
		}
	}
	printf("%s: boards with >= %d corners: calibd %zu, OpenCV %zu of %zu images; corners per board median "
	       "%.0f vs %.0f; worst disagreement on a common id %.2f x spacing\n",
	       set.name, minCorners, ours.size(), theirs.size(), images.size(), median(ourCounts),
	       median(theirCounts), worst);
	EXPECT_EQ(missed, 0) << "boards OpenCV finds that calibd misses";
	EXPECT_GE(ours.size(), theirs.size());
	EXPECT_LT(worst, 0.3) << "a corner id calibd and OpenCV place differently (a wrong id is a square off)";
	if (theirs.size() < 4) {
		printf("%s: OpenCV finds fewer than 4 boards with %d corners, no calibration to compare "
		       "(test_real_charuco compares this set's at 6)\n",
		       set.name, minCorners);
		return;
	}
	compareCalibrations(*pattern, cvBoard, size, ours, theirs);
}

INSTANTIATE_TEST_SUITE_P(Sets, RealCharucoSet,
			 ::testing::Values(RealSet{ "pycamset_cam1", kPycamset, "1", kPycamsetBoard },
					   RealSet{ "pycamset_cam2", kPycamset, "2", kPycamsetBoard },
					   RealSet{ "pycamset_cam3", kPycamset, "3", kPycamsetBoard },
					   RealSet{ "lifecam_640x480", kLifecam, "640x480", kLifecamBoard },
					   RealSet{ "lifecam_1280x720", kLifecam, "1280x720", kLifecamBoard },
					   RealSet{ "caliscope_720p", "caliscope-charuco-720p", ".",
						    "charuco:4x5:0.054:0.0405:DICT_4X4_1000:inverted" }),
			 [](const ::testing::TestParamInfo<RealSet> &info) { return std::string(info.param.name); });

} // namespace
