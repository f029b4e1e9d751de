// A real wide-angle stereo pair (tests/data/stereo-wagh-charuco-800p: 26 pairs,
// 1280x800, a 31x16-square ChArUco board that often fills the frame, strong
// barrel distortion): calibd's detector, its single-camera solves and its rig
// beside plain OpenCV 4.6 on the same images — detectMarkers and
// interpolateCornersCharuco; calibrateCamera and stereoCalibrate with
// CALIB_RATIONAL_MODEL; stereoRectify. OpenCV's single-camera solve falls into
// bad minima on a few of these views (SOURCE.md): its figures are those after
// its own bad views are dropped by SOURCE.md's rule, the best it gives.

#include <dirent.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <map>
#include <set>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <opencv2/aruco/charuco.hpp>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgcodecs.hpp>

#include "calibrator.h"
#include "charuco.h"
#include "detector.h"
#include "homography.h"
#include "model_selection.h"
#include "rig_calibration.h"
#include "zhang.h"

using namespace calibd;

namespace {

const std::string kDir = std::string(CALIBD_TEST_DATA) + "/stereo-wagh-charuco-800p";
const char *kPattern = "charuco:31x16:0.04933:0.03846:DICT_4X4_250";
// Both sides keep views with at least this many corners (SOURCE.md's rule).
constexpr int kMinCorners = 12;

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

using Views = std::map<std::string, ViewObservation>; // by frame name

std::vector<ViewObservation> values(const Views &m, const std::vector<std::string> &only = {})
{
	std::vector<ViewObservation> v;
	for (const auto &[name, view] : m)
		if (only.empty() || std::find(only.begin(), only.end(), name) != only.end())
			v.push_back(view);
	return v;
}

// OpenCV 4.6's plain ChArUco pipeline on one frame.
std::optional<ViewObservation> detectWithOpenCv(const std::string &name, const cv::Mat &grey,
						 const cv::Ptr<cv::aruco::CharucoBoard> &board)
{
	std::vector<std::vector<cv::Point2f>> markers, rejected;
	std::vector<int> markerIds;
	cv::aruco::detectMarkers(grey, board->dictionary, markers, markerIds, cv::aruco::DetectorParameters::create(),
				 rejected);
	if (markerIds.empty())
		return std::nullopt;
	std::vector<cv::Point2f> corners;
	std::vector<int> ids;
	cv::aruco::interpolateCornersCharuco(markers, markerIds, grey, board, corners, ids);
	if (static_cast<int>(ids.size()) < kMinCorners)
		return std::nullopt;
	return ViewObservation{ name, corners, ids };
}

// OpenCV's single-camera solve, rational model, with SOURCE.md's rule for its
// bad minima: views with a per-view RMS above max(3 x median, 1 px) dropped,
// the rest solved again, until none is.
struct OpenCvMono {
	double rmsAll = -1.0; // on every view
	double rms = -1.0;    // on the views kept
	cv::Mat K, D;
	std::vector<std::string> used, dropped;
};

// One camera's frames as both detectors saw them, and OpenCV's solve of it.
struct Camera {
	std::string name;
	cv::Size size;
	int frames = 0;
	Views ours, theirs;
	OpenCvMono openCv;
};

Camera detectCamera(const std::string &name, const PatternSpec &pattern,
		    const cv::Ptr<cv::aruco::CharucoBoard> &board)
{
	DetectorOptions options;
	options.timeBudgetMs = 20000.0; // stills, as the pipeline runs them
	options.exhaustive = true;
	const Detector detector(pattern, options);
	Camera cam;
	cam.name = name;
	for (const std::string &frame : framesIn(kDir + "/" + name)) {
		const cv::Mat grey = cv::imread(kDir + "/" + name + "/" + frame, cv::IMREAD_GRAYSCALE);
		if (grey.empty())
			continue;
		cam.frames++;
		cam.size = grey.size();
		const Detection d = detector.detect(grey);
		if (d.found && static_cast<int>(d.corners.size()) >= kMinCorners)
			cam.ours[frame] = { frame, d.corners, d.ids };
		if (auto v = detectWithOpenCv(frame, grey, board))
			cam.theirs[frame] = *v;
	}
	return cam;
}

std::vector<cv::Point3f> objectPoints(const cv::Ptr<cv::aruco::CharucoBoard> &board, const std::vector<int> &ids)
{
	std::vector<cv::Point3f> obj;
	for (int id : ids)
		obj.push_back(board->chessboardCorners[id]);
	return obj;
}

OpenCvMono calibrateWithOpenCv(const Camera &cam, const cv::Ptr<cv::aruco::CharucoBoard> &board)
{
	OpenCvMono out;
	for (const auto &[name, v] : cam.theirs)
		out.used.push_back(name);
	for (int round = 0; round < 6; ++round) {
		std::vector<std::vector<cv::Point3f>> obj;
		std::vector<std::vector<cv::Point2f>> img;
		for (const std::string &name : out.used) {
			obj.push_back(objectPoints(board, cam.theirs.at(name).ids));
			img.push_back(cam.theirs.at(name).imagePoints);
		}
		std::vector<cv::Mat> r, t;
		cv::Mat sdInt, sdExt, perView;
		out.rms = cv::calibrateCamera(obj, img, cam.size, out.K, out.D, r, t, sdInt, sdExt, perView,
					      cv::CALIB_RATIONAL_MODEL);
		if (round == 0)
			out.rmsAll = out.rms;
		std::vector<double> errors(perView.begin<double>(), perView.end<double>());
		std::vector<double> sorted = errors;
		std::nth_element(sorted.begin(), sorted.begin() + sorted.size() / 2, sorted.end());
		const double limit = std::max(3.0 * sorted[sorted.size() / 2], 1.0);
		std::vector<std::string> kept;
		for (size_t i = 0; i < errors.size(); ++i)
			(errors[i] > limit ? out.dropped : kept).push_back(out.used[i]);
		if (kept.size() == out.used.size())
			break;
		out.used = kept;
	}
	return out;
}

class RealStereo : public ::testing::Test {
protected:
	static void SetUpTestSuite()
	{
		std::string why;
		const auto p = PatternSpec::parse(kPattern, &why);
		if (!p || framesIn(kDir + "/left").empty() || framesIn(kDir + "/right").empty())
			return;
		pattern_ = *p;
		board_ = makeCharucoBoard(pattern_);
		const auto t0 = std::chrono::steady_clock::now();
		left_ = detectCamera("left", pattern_, board_);
		right_ = detectCamera("right", pattern_, board_);
		const auto t1 = std::chrono::steady_clock::now();
		left_.openCv = calibrateWithOpenCv(left_, board_);
		right_.openCv = calibrateWithOpenCv(right_, board_);
		const auto t2 = std::chrono::steady_clock::now();
		printf("both detectors on %d + %d frames: %.1f s; OpenCV's single-camera solves: %.1f s\n", left_.frames,
		       right_.frames, std::chrono::duration<double>(t1 - t0).count(),
		       std::chrono::duration<double>(t2 - t1).count());
		ready_ = true;
	}

	void SetUp() override
	{
		if (!ready_)
			GTEST_SKIP() << "no frames in " << kDir << "/left and /right";
	}

	static inline bool ready_ = false;
	static inline PatternSpec pattern_;
	static inline cv::Ptr<cv::aruco::CharucoBoard> board_;
	static inline Camera left_, right_;
};

std::optional<Calibration> calibdMono(const PatternSpec &pattern, const Camera &cam, LensKind lens)
{
	CalibratorOptions o;
	o.lens = lens;
	CalibrationError err;
	auto c = Calibrator(o).calibrate(pattern, cam.size, values(cam.ours), &err);
	EXPECT_TRUE(c) << cam.name << " " << lensKindName(lens) << ": " << err.message;
	if (c) {
		EXPECT_TRUE(c->summary.usable) << cam.name << ": " << c->summary.brief();
	}
	return c;
}

void printCalibd(const char *label, const Calibration &c)
{
	const CameraModel &m = c.model;
	printf("  calibd %-8s %s: RMS %.4f px over %d corners of %zu views (%d corners, %zu views dropped; %zu "
	       "left out unposed), fx %.2f fy %.2f cx %.2f cy %.2f, %.0f ms\n",
	       label, lensKindName(m.kind), c.rms, c.cornersUsed, c.viewNames.size(), c.outliersDropped,
	       c.droppedViews.size(), c.unposedViews.size(), m.fx(), m.fy(), m.cx(), m.cy(), c.summary.timeMs);
}

void printOpenCv(const Camera &cam)
{
	const OpenCvMono &o = cam.openCv;
	std::string dropped;
	for (const std::string &n : o.dropped)
		dropped += " " + n;
	printf("  OpenCV calibrateCamera rational: RMS %.4f px on all %zu views; %.4f px on %zu views after "
	       "dropping%s; fx %.2f fy %.2f cx %.2f cy %.2f\n",
	       o.rmsAll, cam.theirs.size(), o.rms, o.used.size(), dropped.c_str(), o.K.at<double>(0, 0),
	       o.K.at<double>(1, 1), o.K.at<double>(0, 2), o.K.at<double>(1, 2));
}

} // namespace

// The boards and corners each detector finds. calibd's detector is held to
// what it finds being right (every board it finds OpenCV finds too, and the
// corners both find agree); what OpenCV finds and it does not is printed.
TEST_F(RealStereo, DetectionBesideOpenCv)
{
	for (const Camera *cam : { &left_, &right_ }) {
		int oursOnly = 0, theirsOnly = 0, common = 0, missedBoards = 0;
		double sum = 0.0, worst = 0.0;
		for (const auto &[name, theirs] : cam->theirs) {
			const auto it = cam->ours.find(name);
			if (it == cam->ours.end()) {
				missedBoards++;
				theirsOnly += static_cast<int>(theirs.ids.size());
				continue;
			}
			const ViewObservation &ours = it->second;
			std::map<int, cv::Point2f> byId;
			for (size_t i = 0; i < theirs.ids.size(); ++i)
				byId[theirs.ids[i]] = theirs.imagePoints[i];
			for (size_t j = 0; j < ours.ids.size(); ++j) {
				const auto t = byId.find(ours.ids[j]);
				if (t == byId.end()) {
					oursOnly++;
					continue;
				}
				const double d = cv::norm(ours.imagePoints[j] - t->second);
				sum += d;
				worst = std::max(worst, d);
				common++;
				byId.erase(t);
			}
			theirsOnly += static_cast<int>(byId.size());
		}
		std::string missed;
		for (const auto &[name, v] : cam->theirs)
			if (!cam->ours.count(name))
				missed += " " + name;
		printf("%s: boards in %d frames: OpenCV %zu, calibd %zu (missed:%s)\n"
		       "  corners both find %d (calibd's %.3f px from OpenCV's on average, at most %.2f), OpenCV's alone %d "
		       "(%d of them in the %d boards calibd missed), calibd's alone %d\n",
		       cam->name.c_str(), cam->frames, cam->theirs.size(), cam->ours.size(), missed.c_str(), common,
		       common ? sum / common : 0.0, worst, theirsOnly, missedBoards, missedBoards, oursOnly);
		EXPECT_EQ(static_cast<int>(cam->theirs.size()), cam->frames) << cam->name << ": the data's premise (SOURCE.md)";
		for (const auto &[name, v] : cam->ours)
			EXPECT_TRUE(cam->theirs.count(name)) << cam->name << " " << name << ": a board OpenCV does not find";
		ASSERT_GT(common, 0);
		// OpenCV 4.6's ChArUco corners sit half a pixel off (DESIGN.md), 0.71 px in all.
		EXPECT_LT(sum / common, 1.0) << cam->name;
		EXPECT_LT(worst, 2.5) << cam->name;
	}
}

// Zhang's closed form on these views (strong distortion, boards filling the
// frame, and a few corners of misread markers) puts some boards through the
// camera plane. The calibration starts from the others, poses those under the
// intrinsics they give, and uses every view.
TEST_F(RealStereo, ClosedFormPosesBehindTheCameraDoNotStopTheCalibration)
{
	for (const Camera *cam : { &left_, &right_ }) {
		std::vector<cv::Matx33d> Hs;
		const std::vector<ViewObservation> views = values(cam->ours);
		for (const ViewObservation &v : views) {
			std::vector<cv::Point2d> board, image;
			for (const cv::Point3d &b : pattern_.boardPoints(v.ids))
				board.emplace_back(b.x, b.y);
			for (const cv::Point2f &c : v.imagePoints)
				image.emplace_back(c.x, c.y);
			Hs.push_back(*estimateHomography(board, image));
		}
		std::string why;
		const auto K = zhangIntrinsics(Hs, true, &why);
		ASSERT_TRUE(K) << why;
		int behind = 0;
		for (size_t i = 0; i < views.size(); ++i) {
			const RtCamBoard pose = poseFromHomography(*K, Hs[i]);
			cv::Matx33d R;
			cv::Rodrigues(pose.rvec, R);
			bool front = true;
			for (const cv::Point3d &b : pattern_.boardPoints(views[i].ids))
				front = front && R(2, 0) * b.x + R(2, 1) * b.y + pose.tvec[2] > 0.0;
			behind += front ? 0 : 1;
		}
		printf("%s: Zhang's K fx %.1f fy %.1f cx %.1f cy %.1f puts %d of %zu boards partly behind the camera\n",
		       cam->name.c_str(), (*K)(0, 0), (*K)(1, 1), (*K)(0, 2), (*K)(1, 2), behind, views.size());
		EXPECT_GT(behind, 0) << "the views no longer exercise the start's set-aside views";
		const auto calib = calibdMono(pattern_, *cam, LensKind::OpenCv8);
		ASSERT_TRUE(calib);
		printCalibd("", *calib);
		EXPECT_TRUE(calib->unposedViews.empty());
		EXPECT_EQ(calib->viewNames.size() + calib->droppedViews.size(), views.size());
	}
}

// Each camera alone: calibd's rational model and model auto, RMS not above
// OpenCV's rational calibrateCamera at its best (its bad views dropped).
TEST_F(RealStereo, MonoRmsNotAboveOpenCvs)
{
	for (const Camera *cam : { &left_, &right_ }) {
		printf("%s:\n", cam->name.c_str());
		printOpenCv(*cam);
		ASSERT_GT(cam->openCv.rms, 0.0);
		const auto rational = calibdMono(pattern_, *cam, LensKind::OpenCv8);
		ASSERT_TRUE(rational);
		printCalibd("", *rational);
		EXPECT_LE(rational->rms, cam->openCv.rms) << cam->name;
		EXPECT_TRUE(rational->unposedViews.empty()) << cam->name;
		EXPECT_NEAR(rational->model.fx(), cam->openCv.K.at<double>(0, 0), 0.005 * rational->model.fx());
		EXPECT_NEAR(rational->model.cx(), cam->openCv.K.at<double>(0, 2), 3.0);
		EXPECT_NEAR(rational->model.cy(), cam->openCv.K.at<double>(1, 2), 3.0);

		const auto t0 = std::chrono::steady_clock::now();
		const ModelSelection chosen = selectLensModel({}, pattern_, cam->size, values(cam->ours));
		const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
		ASSERT_TRUE(chosen.ran) << chosen.reason;
		printf("  model auto (%.0f ms): %s\n", ms, chosen.reason.c_str());
		const auto picked = calibdMono(pattern_, *cam, chosen.chosen);
		ASSERT_TRUE(picked);
		printCalibd("auto", *picked);
		EXPECT_LE(picked->rms, cam->openCv.rms) << cam->name;
		EXPECT_NE(chosen.chosen, LensKind::OpenCv5) << "the wide lens is no 5-coefficient lens";
	}
}

namespace {

// A calibrated pair as cv::stereoRectify takes it.
struct Pair {
	cv::Mat K1, D1, K2, D2, R, T;
	double rms = 0.0;
};

// cv::stereoCalibrate with free intrinsics, started from OpenCV's own
// single-camera solves, on the pairs both kept, over the ids both images have.
Pair stereoWithOpenCv(const Camera &l, const Camera &r, const cv::Ptr<cv::aruco::CharucoBoard> &board,
		      std::vector<std::string> *pairs)
{
	std::vector<std::vector<cv::Point3f>> obj;
	std::vector<std::vector<cv::Point2f>> img1, img2;
	for (const std::string &name : l.openCv.used) {
		if (std::find(r.openCv.used.begin(), r.openCv.used.end(), name) == r.openCv.used.end())
			continue;
		const ViewObservation &a = l.theirs.at(name), &b = r.theirs.at(name);
		std::vector<int> ids;
		std::vector<cv::Point2f> pa, pb;
		for (size_t i = 0; i < a.ids.size(); ++i)
			for (size_t j = 0; j < b.ids.size(); ++j)
				if (a.ids[i] == b.ids[j]) {
					ids.push_back(a.ids[i]);
					pa.push_back(a.imagePoints[i]);
					pb.push_back(b.imagePoints[j]);
				}
		if (static_cast<int>(ids.size()) < kMinCorners)
			continue;
		obj.push_back(objectPoints(board, ids));
		pairs->push_back(name);
		img1.push_back(pa);
		img2.push_back(pb);
	}
	Pair p;
	p.K1 = l.openCv.K.clone();
	p.D1 = l.openCv.D.clone();
	p.K2 = r.openCv.K.clone();
	p.D2 = r.openCv.D.clone();
	cv::Mat E, F;
	p.rms = cv::stereoCalibrate(obj, img1, img2, p.K1, p.D1, p.K2, p.D2, l.size, p.R, p.T, E, F,
				    cv::CALIB_USE_INTRINSIC_GUESS | cv::CALIB_RATIONAL_MODEL,
				    cv::TermCriteria(cv::TermCriteria::COUNT + cv::TermCriteria::EPS, 100, 1e-6));
	return p;
}

// calibd's rig from its single-camera solves, every view each camera found,
// paired by frame name.
std::optional<RigCalibration> rigWithCalibd(const PatternSpec &pattern, const Camera &l, const Camera &r)
{
	const auto ml = calibdMono(pattern, l, LensKind::OpenCv8), mr = calibdMono(pattern, r, LensKind::OpenCv8);
	if (!ml || !mr)
		return std::nullopt;
	std::set<std::string> names;
	for (const Camera *cam : { &l, &r })
		for (const auto &[name, v] : cam->ours)
			names.insert(name);
	const std::vector<std::string> instants(names.begin(), names.end());
	std::vector<RigView> views;
	for (int c = 0; c < 2; ++c)
		for (const auto &[name, v] : (c ? r : l).ours) {
			const auto at = std::find(instants.begin(), instants.end(), name) - instants.begin();
			views.push_back({ c, static_cast<int>(at), v });
		}
	CalibrationError err;
	auto rig = calibrateRig(pattern, { ml->model, mr->model }, views, {}, &err);
	EXPECT_TRUE(rig) << err.message;
	return rig;
}

Pair fromRig(const RigCalibration &rig)
{
	Pair p;
	p.K1 = cv::Mat(rig.cameras[0].cameraMatrix()).clone();
	p.D1 = cv::Mat(rig.cameras[0].distortion(), true);
	p.K2 = cv::Mat(rig.cameras[1].cameraMatrix()).clone();
	p.D2 = cv::Mat(rig.cameras[1].distortion(), true);
	cv::Matx33d R;
	cv::Rodrigues(rig.rtCamRef[1].rvec, R);
	p.R = cv::Mat(R).clone();
	p.T = cv::Mat(rig.rtCamRef[1].tvec).clone();
	p.rms = rig.rms;
	return p;
}

// Matched corners of the pairs: the ids both images of a pair have.
using Matches = std::vector<std::pair<std::vector<cv::Point2f>, std::vector<cv::Point2f>>>;

Matches matched(const Views &l, const Views &r, const std::vector<std::string> &only = {})
{
	Matches out;
	for (const auto &[name, a] : l) {
		const auto it = r.find(name);
		if (it == r.end() || (!only.empty() && std::find(only.begin(), only.end(), name) == only.end()))
			continue;
		const ViewObservation &b = it->second;
		out.emplace_back();
		for (size_t i = 0; i < a.ids.size(); ++i)
			for (size_t j = 0; j < b.ids.size(); ++j)
				if (a.ids[i] == b.ids[j]) {
					out.back().first.push_back(a.imagePoints[i]);
					out.back().second.push_back(b.imagePoints[j]);
				}
	}
	return out;
}

// The RMS of the rows' difference of matched corners in the rectified pair,
// px (cv::stereoRectify, then cv::undistortPoints with R1 P1 and R2 P2,
// iterated to convergence: near the image's edges this lens needs more than
// its default 5 iterations, and the comparison is of the calibrations).
double rowDisparityRms(const Pair &p, cv::Size size, const Matches &m)
{
	cv::Mat R1, R2, P1, P2, Q;
	cv::stereoRectify(p.K1, p.D1, p.K2, p.D2, size, p.R, p.T, R1, R2, P1, P2, Q, cv::CALIB_ZERO_DISPARITY);
	const cv::TermCriteria converged(cv::TermCriteria::COUNT + cv::TermCriteria::EPS, 200, 1e-10);
	double sum = 0.0;
	size_t n = 0;
	for (const auto &[a, b] : m) {
		if (a.empty())
			continue;
		std::vector<cv::Point2f> ra, rb;
		cv::undistortPoints(a, ra, p.K1, p.D1, R1, P1, converged);
		cv::undistortPoints(b, rb, p.K2, p.D2, R2, P2, converged);
		for (size_t i = 0; i < ra.size(); ++i) {
			const double dy = ra[i].y - rb[i].y;
			sum += dy * dy;
			n++;
		}
	}
	return n ? std::sqrt(sum / n) : -1.0;
}

double rotationDeg(const cv::Mat &R)
{
	cv::Vec3d r;
	cv::Rodrigues(R, r);
	return cv::norm(r) * 180.0 / CV_PI;
}

} // namespace

// The pair: calibd's rig (calibrateRig from its single-camera solves) beside
// cv::stereoCalibrate with free intrinsics from OpenCV's own single-camera
// solves: RMS, the baseline, and the rows of matched corners after each one's
// rectification.
TEST_F(RealStereo, RigBesideStereoCalibrate)
{
	std::vector<std::string> pairs;
	const Pair theirs = stereoWithOpenCv(left_, right_, board_, &pairs);
	const auto rig = rigWithCalibd(pattern_, left_, right_);
	ASSERT_TRUE(rig);
	const Pair ours = fromRig(*rig);
	const double baseOurs = cv::norm(ours.T), baseTheirs = cv::norm(theirs.T);
	const double between = rotationDeg(ours.R.t() * theirs.R);
	printf("OpenCV stereoCalibrate (%zu pairs): RMS %.4f px, T (%.2f %.2f %.2f) mm, |T| %.3f mm, rotation %.3f deg\n",
	       pairs.size(), theirs.rms, 1e3 * theirs.T.at<double>(0), 1e3 * theirs.T.at<double>(1), 1e3 * theirs.T.at<double>(2),
	       1e3 * baseTheirs, rotationDeg(theirs.R));
	printf("calibd rig (%zu views): RMS %.4f px over %d corners (%d dropped over %.2f px, %zu views unposed), "
	       "T (%.2f %.2f %.2f) mm, |T| %.3f mm, rotation %.3f deg (%.4f deg from OpenCV's), %.0f ms\n",
	       rig->rtRefBoard.size(), rig->rms, rig->cornersUsed, rig->outliersDropped, rig->outlierThresholdPx,
	       rig->unposedViews.size(), 1e3 * ours.T.at<double>(0), 1e3 * ours.T.at<double>(1),
	       1e3 * ours.T.at<double>(2), 1e3 * baseOurs, rotationDeg(ours.R), between, rig->summary.timeMs);
	EXPECT_LE(rig->rms, theirs.rms);
	EXPECT_NEAR(baseOurs, baseTheirs, 0.005 * baseTheirs);
	EXPECT_LT(between, 0.1);

	// On every pair (asserted), and on the pairs OpenCV's solve kept, printed:
	// its rational model bends back beyond the part of the image those cover
	// (its rows miss by hundreds of px at the far edge of p10_30, a view it
	// dropped), while on its own corners of the pairs it kept it is fitted to
	// exactly those.
	for (bool onTheirs : { true, false }) {
		for (bool kept : { false, true }) {
			const std::vector<std::string> only = kept ? pairs : std::vector<std::string>{};
			const Matches m = onTheirs ? matched(left_.theirs, right_.theirs, only)
						   : matched(left_.ours, right_.ours, only);
			const double dyOurs = rowDisparityRms(ours, left_.size, m);
			const double dyTheirs = rowDisparityRms(theirs, left_.size, m);
			printf("rectified row disparity (RMS) of %s matched corners, %s: calibd's rig %.4f px, OpenCV's "
			       "%.4f px\n",
			       onTheirs ? "OpenCV's" : "calibd's", kept ? "the pairs OpenCV kept" : "every pair", dyOurs,
			       dyTheirs);
			ASSERT_GE(dyOurs, 0.0);
			if (!kept) {
				EXPECT_LE(dyOurs, dyTheirs) << (onTheirs ? "on OpenCV's corners" : "on calibd's corners");
			}
		}
	}
}
