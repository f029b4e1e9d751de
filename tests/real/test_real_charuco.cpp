// A real ChArUco set (tests/data/caliscope-charuco-720p: an inverted 4x5 board,
// 12 corners, most frames showing part of it): calibd's detector and solver on
// the partial views beside OpenCV 4.6's own ChArUco pipeline (detectMarkers on
// the inverted image, interpolateCornersCharuco, calibrateCameraCharuco with
// flags 0) on the same images, same 5-coefficient model. calibd's RMS must not
// be above OpenCV's, with its robust pass and without it (every corner kept).

#include <dirent.h>

#include <algorithm>
#include <cstdio>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <opencv2/aruco/charuco.hpp>
#include <opencv2/imgcodecs.hpp>

#include "calibrator.h"
#include "charuco.h"
#include "detector.h"
#include "homography.h"
#include "zhang.h"

using namespace calibd;

namespace {

const std::string kDir = std::string(CALIBD_TEST_DATA) + "/caliscope-charuco-720p";
const char *kPattern = "charuco:4x5:0.054:0.0405:DICT_4X4_1000:inverted";
// Both sides keep the frames with at least this many corners (of 12).
constexpr int kMinCorners = 6;

std::vector<std::string> framesIn(const std::string &dir)
{
	std::vector<std::string> names;
	if (DIR *d = opendir(dir.c_str())) {
		while (dirent *e = readdir(d)) {
			const std::string n = e->d_name;
			if (n.ends_with(".png"))
				names.push_back(n);
		}
		closedir(d);
	}
	std::sort(names.begin(), names.end());
	return names;
}

struct OpenCvViews {
	std::vector<std::string> names;
	std::vector<std::vector<cv::Point2f>> corners;
	std::vector<std::vector<int>> ids;

	// The views named in `keep` only.
	OpenCvViews only(const std::vector<std::string> &keep) const
	{
		OpenCvViews o;
		for (size_t i = 0; i < names.size(); ++i)
			if (std::find(keep.begin(), keep.end(), names[i]) != keep.end()) {
				o.names.push_back(names[i]);
				o.corners.push_back(corners[i]);
				o.ids.push_back(ids[i]);
			}
		return o;
	}
	// calibrateCameraCharuco's RMS, flags 0; prints its camera.
	double calibrate(const cv::Ptr<cv::aruco::CharucoBoard> &board, cv::Size size, const char *label) const
	{
		cv::Mat K, D;
		std::vector<cv::Mat> rvecs, tvecs;
		const double rms = cv::aruco::calibrateCameraCharuco(corners, ids, board, size, K, D, rvecs, tvecs, 0);
		printf("OpenCV calibrateCameraCharuco, %s (%zu views): RMS %.4f px, fx %.1f fy %.1f cx %.1f cy %.1f "
		       "k1 %.3f\n",
		       label, corners.size(), rms, K.at<double>(0, 0), K.at<double>(1, 1), K.at<double>(0, 2),
		       K.at<double>(1, 2), D.at<double>(0));
		return rms;
	}
};

// OpenCV 4.6's plain ChArUco pipeline on one frame (the board is printed inverted).
void detectWithOpenCv(const std::string &name, const cv::Mat &grey, const cv::Ptr<cv::aruco::CharucoBoard> &board,
		      OpenCvViews *out)
{
	std::vector<std::vector<cv::Point2f>> markers, rejected;
	std::vector<int> markerIds;
	const cv::Mat inverted = 255 - grey;
	cv::aruco::detectMarkers(inverted, board->dictionary, markers, markerIds,
				 cv::aruco::DetectorParameters::create(), rejected);
	if (markerIds.empty())
		return;
	std::vector<cv::Point2f> corners;
	std::vector<int> ids;
	cv::aruco::interpolateCornersCharuco(markers, markerIds, inverted, board, corners, ids);
	if (static_cast<int>(ids.size()) >= kMinCorners) {
		out->names.push_back(name);
		out->corners.push_back(corners);
		out->ids.push_back(ids);
	}
}

struct Rms {
	double value = -1.0;
	int views = 0;
	int corners = 0;
	int dropped = 0;
	Calibration calib;
};

Rms calibdRms(const PatternSpec &pattern, cv::Size size, const std::vector<ViewObservation> &views, bool robust)
{
	CalibratorOptions o;
	if (!robust)
		o.outlierSigma = 0.0;
	CalibrationError err;
	auto calib = Calibrator(o).calibrate(pattern, size, views, &err);
	EXPECT_TRUE(calib) << err.message;
	if (!calib)
		return {};
	return { calib->rms, static_cast<int>(calib->viewNames.size()), calib->cornersUsed, calib->outliersDropped,
		 *calib };
}

} // namespace

TEST(RealCharuco, CalibdRmsNotAboveOpenCvsOnPartialViews)
{
	const std::vector<std::string> frames = framesIn(kDir);
	if (frames.empty())
		GTEST_SKIP() << "no frames in " << kDir;
	std::string why;
	const auto pattern = PatternSpec::parse(kPattern, &why);
	ASSERT_TRUE(pattern) << why;

	DetectorOptions options;
	options.timeBudgetMs = 10000.0;
	options.exhaustive = true;
	const Detector detector(*pattern, options);
	const auto board = makeCharucoBoard(*pattern);
	std::vector<ViewObservation> ours;
	OpenCvViews theirs;
	cv::Size size;
	int partial = 0;
	for (const std::string &name : frames) {
		const cv::Mat grey = cv::imread(kDir + "/" + name, cv::IMREAD_GRAYSCALE);
		ASSERT_FALSE(grey.empty()) << name;
		size = grey.size();
		const Detection d = detector.detect(grey);
		if (d.found && static_cast<int>(d.corners.size()) >= kMinCorners) {
			ours.push_back({ name, d.corners, d.ids });
			partial += static_cast<int>(d.corners.size()) < pattern->cornerCount() ? 1 : 0;
		}
		detectWithOpenCv(name, grey, board, &theirs);
	}
	printf("frames %zu: calibd kept %zu views (%d partial), OpenCV %zu\n", frames.size(), ours.size(), partial,
	       theirs.corners.size());
	EXPECT_GE(ours.size(), theirs.corners.size());
	EXPECT_GT(partial, 0) << "the set is meant to exercise partial views";
	ASSERT_GE(theirs.corners.size(), 4u);

	const double cvRms = theirs.calibrate(board, size, "all views");
	const Rms robust = calibdRms(*pattern, size, ours, true);
	const Rms every = calibdRms(*pattern, size, ours, false);
	auto report = [](const char *label, const Rms &r) {
		const CameraModel &m = r.calib.model;
		printf("calibd, %s: RMS %.4f px over %d corners of %d views (%d dropped), fx %.1f fy %.1f cx %.1f cy %.1f "
		       "k1 %.3f\n",
		       label, r.value, r.corners, r.views, r.dropped, m.fx(), m.fy(), m.cx(), m.cy(),
		       m.params[CameraModel::kDistortion]);
	};
	report("robust pass, all views", robust);
	report("every corner, all views", every);
	ASSERT_GT(robust.value, 0.0);
	EXPECT_LE(robust.value, cvRms);
	EXPECT_LE(robust.dropped, 30) << "the robust pass should leave out a few frames' corners, not the set";

	// Every corner, on the views calibd's robust pass keeps that OpenCV found
	// too, beside OpenCV on the same views.
	std::vector<std::string> kept;
	for (const std::string &name : robust.calib.viewNames)
		if (std::find(theirs.names.begin(), theirs.names.end(), name) != theirs.names.end())
			kept.push_back(name);
	std::vector<ViewObservation> same;
	for (const ViewObservation &v : ours)
		if (std::find(kept.begin(), kept.end(), v.name) != kept.end())
			same.push_back(v);
	const OpenCvViews theirsSame = theirs.only(kept);
	ASSERT_GE(theirsSame.corners.size(), 4u);
	const double cvSame = theirsSame.calibrate(board, size, "the views calibd keeps");
	const Rms everySame = calibdRms(*pattern, size, same, false);
	report("every corner, the views it keeps", everySame);
	EXPECT_EQ(everySame.views, static_cast<int>(theirsSame.corners.size()));
	EXPECT_LE(everySame.value, cvSame);
	// Both fit the same camera.
	const CameraModel &m = everySame.calib.model;
	EXPECT_NEAR(m.fx(), robust.calib.model.fx(), 0.03 * m.fx());
	EXPECT_NEAR(m.cx(), robust.calib.model.cx(), 20.0);
}

// Five partial views of this set (6-12 corners each) whose homographies leave
// Zhang's B not positive definite: the solver starts from the pinhole that
// reprojects them best instead of giving up, and its camera agrees with the
// whole set's within its own standard deviations. (The pipeline's first solves
// are on as few views: without a start none succeeds and the gate never gets
// to weigh views by their information.)
TEST(RealCharuco, FewPartialViewsWithoutAZhangSolutionStillCalibrate)
{
	const std::vector<std::string> names = { "frame_000.png", "frame_002.png", "frame_004.png", "frame_008.png",
						 "frame_038.png" };
	std::string why;
	const auto pattern = PatternSpec::parse(kPattern, &why);
	ASSERT_TRUE(pattern) << why;
	// Stills, each looked at (the pipeline's budget for them), on a shared machine.
	DetectorOptions options;
	options.timeBudgetMs = 10000.0;
	const Detector detector(*pattern, options);
	std::vector<ViewObservation> views;
	std::vector<cv::Matx33d> Hs;
	cv::Size size;
	for (const std::string &name : names) {
		const cv::Mat grey = cv::imread(kDir + "/" + name, cv::IMREAD_GRAYSCALE);
		if (grey.empty())
			GTEST_SKIP() << "no " << kDir << "/" << name;
		size = grey.size();
		const Detection d = detector.detect(grey);
		ASSERT_TRUE(d.found) << name;
		views.push_back({ name, d.corners, d.ids });
		std::vector<cv::Point2d> board, image;
		for (const cv::Point3d &b : pattern->boardPoints(d.ids))
			board.emplace_back(b.x, b.y);
		for (const cv::Point2f &c : d.corners)
			image.emplace_back(c.x, c.y);
		const auto H = estimateHomography(board, image);
		ASSERT_TRUE(H) << name;
		Hs.push_back(*H);
	}
	EXPECT_FALSE(zhangIntrinsics(Hs, true, &why)) << "the views no longer exercise the fallback";
	CalibrationError err;
	const auto calib = Calibrator().calibrate(*pattern, size, views, &err);
	ASSERT_TRUE(calib) << err.message;
	EXPECT_TRUE(calib->summary.usable) << calib->summary.brief();
	const double sfx = calib->stddev[CameraModel::Fx], scx = calib->stddev[CameraModel::Cx];
	printf("5 views: RMS %.4f px, fx %.1f (sd %.1f) cx %.1f (sd %.1f) cy %.1f\n", calib->rms, calib->model.fx(), sfx,
	       calib->model.cx(), scx, calib->model.cy());
	EXPECT_LT(calib->rms, 0.3);
	// The whole set's camera (robust fit of 20 views: fx 880.8, cx 637.5).
	EXPECT_LT(std::abs(calib->model.fx() - 880.8), 3.0 * sfx);
	EXPECT_LT(std::abs(calib->model.cx() - 637.5), 3.0 * scx);
}
