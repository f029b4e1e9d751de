// A real three-camera rig (tests/data/charuco-pycamset-1280: three 1280x1024
// machine-vision cameras, 22 instants, calN.jpg the same instant in each
// folder; a dense 20x20 ChArUco board, 4 mm squares, mostly larger than the
// view): calibd's detector, its single-camera solves and its joint rig
// (camera 1 the reference) beside plain OpenCV 4.6 on the same images —
// detectMarkers with default parameters and interpolateCornersCharuco;
// calibrateCamera (5 coefficients); stereoCalibrate for each pair with the
// reference, with the intrinsics of calibrateCamera held (CALIB_FIX_INTRINSIC)
// and refined (CALIB_USE_INTRINSIC_GUESS); stereoRectify.
//
// What holds on these images and is asserted: calibd finds every board OpenCV
// finds (and 1.3-2.0 times its corners), their common corners agree; each
// camera's fx within 1 % of calibrateCamera's; the rig's pose sigmas are
// finite; the 2-3 pose the rig implies is nearer stereoCalibrate's 2-3 than
// stereoCalibrate's own 1-2 and 1-3 compose to; and on calibd's matched
// corners its rectified rows agree better than OpenCV's calibrations'.
// What does not, printed: the rig's RMS over each pair's corners (1.18 and
// 1.28 px) is above stereoCalibrate's with free intrinsics (0.70, 0.70 px;
// 0.75 and 0.87 on calibd's corners); its baselines are 0.96 % and 0.57 % from
// stereoCalibrate's better solve, its rotations 1.9° and 2.7° — where
// stereoCalibrate's two solves of one pair differ by 1.7° and 2.5° from each
// other, and its own loop 1-2, 1-3, 2-3 fails to close by 3.2° (0.54° with the
// intrinsics held) and 2.3 %: with a narrow lens (25°) and a 80 mm board
// these poses are weakly determined, and the print is stretched (below).
// The rig's 0.30° / 0.15 mm sigmas are 1.5-35 times smaller than its
// difference to stereoCalibrate, per axis.
// The cause of the rig's RMS (1.57 px against 0.76-1.00 for each camera alone)
// is the board: its print is about 0.6 % wider than tall
// (BoardPrintIsStretched: each camera's calibrateCamera fits best there, 0.79
// -> 0.52 px on camera 2, and the three cameras' fy/fx, 0.9967-1.0037 on the
// nominal board, come together); each camera alone absorbs it in part in its
// fy/fx and poses, the rig, whose three cameras share each instant's board from
// three sides, cannot. The same rig on a board stretched by 0.5 % (by hand,
// not in this test): RMS 0.92 px, pair RMS 0.79 and 0.81 px, baselines 0.47 %
// and 0.32 % from stereoCalibrate's, rotations still 1.3° and 1.0° apart.

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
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
#include "model_selection.h"
#include "pose_gate.h"
#include "rig_calibration.h"
#include "uncertainty.h"

using namespace calibd;
namespace fs = std::filesystem;

namespace {

const fs::path kDir = fs::path(CALIBD_TEST_DATA) / "charuco-pycamset-1280";
const char *kPattern = "charuco:20x20:0.004:0.0032:DICT_4X4_1000";
const char *const kFolders[] = { "1", "2", "3" };
constexpr int kCameras = 3;
// A view counts, on both sides, with the corners the gate asks for.
const int kMinCorners = GateOptions{}.minCharucoCorners;
// The lens model of both sides' solves: a 25° lens (SOURCE.md).
constexpr LensKind kLens = LensKind::OpenCv5;

std::vector<std::string> imagesIn(const fs::path &dir)
{
	std::vector<std::string> names;
	if (!fs::is_directory(dir))
		return names;
	for (const auto &e : fs::directory_iterator(dir))
		if (e.path().extension() == ".jpg")
			names.push_back(e.path().filename().string());
	std::sort(names.begin(), names.end());
	return names;
}

using Views = std::map<std::string, ViewObservation>; // by file name: the instant

std::vector<ViewObservation> values(const Views &m)
{
	std::vector<ViewObservation> v;
	for (const auto &[name, view] : m)
		v.push_back(view);
	return v;
}

// OpenCV 4.6's plain ChArUco pipeline on one image (markers off the board's
// 200 ids, which this set has a few of, left out).
ViewObservation detectWithOpenCv(const std::string &name, const cv::Mat &grey,
				 const cv::Ptr<cv::aruco::CharucoBoard> &board)
{
	std::vector<std::vector<cv::Point2f>> markers, rejected, onBoard;
	std::vector<int> markerIds, ids;
	cv::aruco::detectMarkers(grey, board->dictionary, markers, markerIds, cv::aruco::DetectorParameters::create(),
				 rejected);
	for (size_t i = 0; i < markerIds.size(); ++i)
		if (markerIds[i] < static_cast<int>(board->ids.size())) {
			onBoard.push_back(markers[i]);
			ids.push_back(markerIds[i]);
		}
	ViewObservation v{ name, {}, {} };
	if (!ids.empty())
		cv::aruco::interpolateCornersCharuco(onBoard, ids, grey, board, v.imagePoints, v.ids);
	return v;
}

std::vector<cv::Point3f> objectPoints(const cv::Ptr<cv::aruco::CharucoBoard> &board, const std::vector<int> &ids)
{
	std::vector<cv::Point3f> obj;
	for (int id : ids)
		obj.push_back(board->chessboardCorners[id]);
	return obj;
}

// OpenCV's single-camera solve on its views.
struct OpenCvMono {
	double rms = -1.0;
	cv::Mat K, D;
};

// One camera's images as both detectors saw them (views with kMinCorners),
// every corner either found, and both sides' single-camera solves.
struct Camera {
	std::string name;
	cv::Size size;
	int images = 0;
	int oursAllCorners = 0, theirsAllCorners = 0; // in every image, any count
	Views ours, theirs;
	std::map<std::string, double> spacing; // calibd's corner spacing per view, px
	OpenCvMono openCv;
	std::optional<Calibration> calibd;
};

Camera detectCamera(const std::string &name, const PatternSpec &pattern, const cv::Ptr<cv::aruco::CharucoBoard> &board)
{
	DetectorOptions options; // stills, as calibd --once on a directory
	options.timeBudgetMs = 10000.0;
	options.exhaustive = true;
	const Detector detector(pattern, options);
	Camera cam;
	cam.name = name;
	for (const std::string &image : imagesIn(kDir / name)) {
		const cv::Mat grey = cv::imread((kDir / name / image).string(), cv::IMREAD_GRAYSCALE);
		if (grey.empty())
			continue;
		cam.images++;
		cam.size = grey.size();
		const Detection d = detector.detect(grey);
		if (d.found) {
			cam.oursAllCorners += static_cast<int>(d.corners.size());
			if (static_cast<int>(d.corners.size()) >= kMinCorners) {
				cam.ours[image] = { image, d.corners, d.ids };
				cam.spacing[image] = d.cornerSpacing;
			}
		}
		ViewObservation v = detectWithOpenCv(image, grey, board);
		cam.theirsAllCorners += static_cast<int>(v.ids.size());
		if (static_cast<int>(v.ids.size()) >= kMinCorners)
			cam.theirs[image] = std::move(v);
	}
	return cam;
}

OpenCvMono calibrateWithOpenCv(const Camera &cam, const cv::Ptr<cv::aruco::CharucoBoard> &board)
{
	std::vector<std::vector<cv::Point3f>> obj;
	std::vector<std::vector<cv::Point2f>> img;
	for (const auto &[name, v] : cam.theirs) {
		obj.push_back(objectPoints(board, v.ids));
		img.push_back(v.imagePoints);
	}
	OpenCvMono out;
	std::vector<cv::Mat> r, t;
	out.rms = cv::calibrateCamera(obj, img, cam.size, out.K, out.D, r, t, 0);
	return out;
}

std::optional<Calibration> calibdMono(const PatternSpec &pattern, const Camera &cam, LensKind lens)
{
	CalibratorOptions o;
	o.lens = lens;
	CalibrationError err;
	auto c = Calibrator(o).calibrate(pattern, cam.size, values(cam.ours), &err);
	if (!c)
		printf("camera %s: calibd's %s solve failed: %s\n", cam.name.c_str(), lensKindName(lens),
		       err.message.c_str());
	return c;
}

// A calibrated pair as cv::stereoRectify takes it: X_b = R X_a + T.
struct Pair {
	cv::Mat K1, D1, K2, D2, R, T;
	double rms = -1.0;
	size_t instants = 0;
	int corners = 0; // per camera
};

// The corners of two views with the ids both have.
struct Matched {
	std::vector<int> ids;
	std::vector<cv::Point2f> a, b;
};

Matched match(const ViewObservation &a, const ViewObservation &b)
{
	Matched m;
	for (size_t i = 0; i < a.ids.size(); ++i) {
		const auto it = std::find(b.ids.begin(), b.ids.end(), a.ids[i]);
		if (it == b.ids.end())
			continue;
		m.ids.push_back(a.ids[i]);
		m.a.push_back(a.imagePoints[i]);
		m.b.push_back(b.imagePoints[it - b.ids.begin()]);
	}
	return m;
}

// The instants both views of which are in `a` and `b`, matched (kMinCorners common).
std::vector<Matched> matchedInstants(const Views &a, const Views &b, std::vector<std::string> *names = nullptr)
{
	std::vector<Matched> out;
	for (const auto &[name, va] : a) {
		const auto it = b.find(name);
		if (it == b.end())
			continue;
		Matched m = match(va, it->second);
		if (static_cast<int>(m.ids.size()) < kMinCorners)
			continue;
		out.push_back(std::move(m));
		if (names)
			names->push_back(name);
	}
	return out;
}

// cv::stereoCalibrate on the instants both cameras' OpenCV views share, from
// (and, with CALIB_FIX_INTRINSIC, at) the intrinsics of calibrateCamera.
Pair stereoWithOpenCv(const Camera &a, const Camera &b, const Views &va, const Views &vb,
		      const cv::Ptr<cv::aruco::CharucoBoard> &board, int flags)
{
	std::vector<std::vector<cv::Point3f>> obj;
	std::vector<std::vector<cv::Point2f>> img1, img2;
	Pair p;
	for (const Matched &m : matchedInstants(va, vb)) {
		obj.push_back(objectPoints(board, m.ids));
		img1.push_back(m.a);
		img2.push_back(m.b);
		p.corners += static_cast<int>(m.ids.size());
	}
	p.instants = obj.size();
	p.K1 = a.openCv.K.clone();
	p.D1 = a.openCv.D.clone();
	p.K2 = b.openCv.K.clone();
	p.D2 = b.openCv.D.clone();
	cv::Mat E, F;
	p.rms = cv::stereoCalibrate(obj, img1, img2, p.K1, p.D1, p.K2, p.D2, a.size, p.R, p.T, E, F, flags,
				    cv::TermCriteria(cv::TermCriteria::COUNT + cv::TermCriteria::EPS, 100, 1e-6));
	return p;
}

// calibd's rig from its single-camera solves, every view each camera found,
// the instants by file name.
std::optional<RigCalibration> rigWithCalibd(const PatternSpec &pattern, const std::vector<Camera> &cams,
					     std::vector<RigView> *views)
{
	std::set<std::string> names;
	std::vector<CameraModel> start;
	for (const Camera &cam : cams) {
		if (!cam.calibd)
			return std::nullopt;
		start.push_back(cam.calibd->model);
		for (const auto &[name, v] : cam.ours)
			names.insert(name);
	}
	const std::vector<std::string> instants(names.begin(), names.end());
	for (size_t c = 0; c < cams.size(); ++c)
		for (const auto &[name, v] : cams[c].ours) {
			const auto at = std::find(instants.begin(), instants.end(), name) - instants.begin();
			views->push_back({ static_cast<int>(c), static_cast<int>(at), v });
		}
	CalibrationError err;
	auto rig = calibrateRig(pattern, start, *views, {}, &err);
	if (!rig)
		printf("calibd's rig failed: %s\n", err.message.c_str());
	return rig;
}

// Camera b's pose relative to camera a, from the rig.
RtCamBoard rigPose(const RigCalibration &rig, int a, int b)
{
	return composePoses(rig.rtCamRef[b], invertPose(rig.rtCamRef[a]));
}

Pair fromRig(const RigCalibration &rig, int a, int b)
{
	Pair p;
	p.K1 = cv::Mat(rig.cameras[a].cameraMatrix()).clone();
	p.D1 = cv::Mat(rig.cameras[a].distortion(), true);
	p.K2 = cv::Mat(rig.cameras[b].cameraMatrix()).clone();
	p.D2 = cv::Mat(rig.cameras[b].distortion(), true);
	const RtCamBoard rt = rigPose(rig, a, b);
	cv::Matx33d R;
	cv::Rodrigues(rt.rvec, R);
	p.R = cv::Mat(R).clone();
	p.T = cv::Mat(rt.tvec).clone();
	return p;
}

class RealRig3 : public ::testing::Test {
public:
	static void SetUpTestSuite()
	{
		std::string why;
		const auto p = PatternSpec::parse(kPattern, &why);
		for (const char *f : kFolders)
			if (!p || imagesIn(kDir / f).empty())
				return;
		pattern_ = *p;
		board_ = makeCharucoBoard(pattern_);
		const auto t0 = std::chrono::steady_clock::now();
		for (const char *f : kFolders)
			cams_.push_back(detectCamera(f, pattern_, board_));
		const auto t1 = std::chrono::steady_clock::now();
		for (Camera &cam : cams_) {
			cam.openCv = calibrateWithOpenCv(cam, board_);
			cam.calibd = calibdMono(pattern_, cam, kLens);
		}
		const auto t2 = std::chrono::steady_clock::now();
		rig_ = rigWithCalibd(pattern_, cams_, &rigViews_);
		const auto t3 = std::chrono::steady_clock::now();
		for (int b = 1; b < kCameras; ++b)
			for (int flags : { cv::CALIB_FIX_INTRINSIC, cv::CALIB_USE_INTRINSIC_GUESS })
				stereo_[{ 0, b, flags }] =
					stereoWithOpenCv(cams_[0], cams_[b], cams_[0].theirs, cams_[b].theirs, board_, flags);
		for (int flags : { cv::CALIB_FIX_INTRINSIC, cv::CALIB_USE_INTRINSIC_GUESS })
			stereo_[{ 1, 2, flags }] =
				stereoWithOpenCv(cams_[1], cams_[2], cams_[1].theirs, cams_[2].theirs, board_, flags);
		const auto t4 = std::chrono::steady_clock::now();
		const auto s = [](auto a, auto b) { return std::chrono::duration<double>(b - a).count(); };
		printf("both detectors on 3 x %d images: %.1f s; single-camera solves %.1f s; the rig %.1f s; "
		       "stereoCalibrate x6 %.1f s\n",
		       cams_[0].images, s(t0, t1), s(t1, t2), s(t2, t3), s(t3, t4));
		ready_ = true;
	}

	void SetUp() override
	{
		if (!ready_)
			GTEST_SKIP() << "no images in " << kDir << "/1, /2 and /3";
	}

	static const Pair &stereo(int a, int b, int flags) { return stereo_.at({ a, b, flags }); }
	// The better of OpenCV's two stereo solves of a pair (lower RMS).
	static const Pair &bestStereo(int a, int b)
	{
		const Pair &fix = stereo(a, b, cv::CALIB_FIX_INTRINSIC);
		const Pair &free = stereo(a, b, cv::CALIB_USE_INTRINSIC_GUESS);
		return free.rms <= fix.rms ? free : fix;
	}

	static inline bool ready_ = false;
	static inline PatternSpec pattern_;
	static inline cv::Ptr<cv::aruco::CharucoBoard> board_;
	static inline std::vector<Camera> cams_;
	static inline std::vector<RigView> rigViews_;
	static inline std::optional<RigCalibration> rig_;
	static inline std::map<std::tuple<int, int, int>, Pair> stereo_;
};

double rotationDeg(const cv::Mat &R)
{
	cv::Vec3d r;
	cv::Rodrigues(R, r);
	return cv::norm(r) * 180.0 / CV_PI;
}

void printPair(const char *label, const Pair &p)
{
	cv::Vec3d r;
	cv::Rodrigues(p.R, r);
	const cv::Vec3d axis = r / cv::norm(r);
	printf("  %-34s RMS %.4f px (%zu instants, %d corners each), T (%.3f %.3f %.3f) mm, |T| %.3f mm, rotation "
	       "%.4f deg about (%.3f %.3f %.3f)\n",
	       label, p.rms, p.instants, p.corners, 1e3 * p.T.at<double>(0), 1e3 * p.T.at<double>(1),
	       1e3 * p.T.at<double>(2), 1e3 * cv::norm(p.T), rotationDeg(p.R), axis[0], axis[1], axis[2]);
}

// The rig's residuals on cameras a and b at the instants both saw (calibd's
// views), over the corner ids both have (the corners stereoCalibrate fits),
// px: `kept` those within the rig's outlier threshold, `all` every one.
struct PairRms {
	double kept = 0.0, all = 0.0;
	int nKept = 0, nAll = 0;
};

PairRms rigPairRms(const PatternSpec &pattern, const RigCalibration &rig, const std::vector<RigView> &views, int a,
		   int b)
{
	std::map<int, const RigView *> atA, atB;
	for (const RigView &v : views) {
		if (v.camera == a)
			atA[v.instant] = &v;
		if (v.camera == b)
			atB[v.instant] = &v;
	}
	double sumKept = 0.0, sumAll = 0.0;
	PairRms r;
	for (const auto &[instant, va] : atA) {
		const auto it = atB.find(instant);
		if (it == atB.end())
			continue;
		const Matched m = match(va->view, it->second->view);
		if (static_cast<int>(m.ids.size()) < kMinCorners)
			continue;
		for (int c : { a, b }) {
			const RtCamBoard pose = composePoses(rig.rtCamRef[c], rig.rtRefBoard[instant]);
			std::vector<cv::Point2d> px;
			if (!projectBoard(rig.cameras[c], pose, pattern.boardPoints(m.ids), &px))
				continue;
			const std::vector<cv::Point2f> &seen = c == a ? m.a : m.b;
			for (size_t i = 0; i < px.size(); ++i) {
				const double d2 = std::pow(px[i].x - seen[i].x, 2) + std::pow(px[i].y - seen[i].y, 2);
				sumAll += d2;
				r.nAll++;
				if (std::sqrt(d2) <= rig.outlierThresholdPx) {
					sumKept += d2;
					r.nKept++;
				}
			}
		}
	}
	r.kept = r.nKept ? std::sqrt(sumKept / r.nKept) : -1.0;
	r.all = r.nAll ? std::sqrt(sumAll / r.nAll) : -1.0;
	return r;
}

// The transform that maps a point of camera a into camera c, from a -> b and b -> c.
Pair composed(const Pair &ab, const Pair &bc)
{
	Pair p;
	p.R = bc.R * ab.R;
	p.T = bc.R * ab.T + bc.T;
	return p;
}

// The angle between two rotations, deg, and the two baselines' relative difference.
struct PoseGap {
	double deg = 0.0, baseline = 0.0;
};

PoseGap gap(const Pair &a, const Pair &b)
{
	return { rotationDeg(a.R.t() * b.R), (cv::norm(a.T) - cv::norm(b.T)) / cv::norm(b.T) };
}

// The RMS of the rows' difference of matched corners in the rectified pair, px
// (cv::stereoRectify, then cv::undistortPoints with R1 P1 and R2 P2).
double rowDisparityRms(const Pair &p, cv::Size size, const std::vector<Matched> &m)
{
	cv::Mat R1, R2, P1, P2, Q;
	cv::stereoRectify(p.K1, p.D1, p.K2, p.D2, size, p.R, p.T, R1, R2, P1, P2, Q, cv::CALIB_ZERO_DISPARITY);
	const cv::TermCriteria converged(cv::TermCriteria::COUNT + cv::TermCriteria::EPS, 200, 1e-10);
	double sum = 0.0;
	size_t n = 0;
	for (const Matched &v : m) {
		std::vector<cv::Point2f> ra, rb;
		cv::undistortPoints(v.a, ra, p.K1, p.D1, R1, P1, converged);
		cv::undistortPoints(v.b, rb, p.K2, p.D2, R2, P2, converged);
		for (size_t i = 0; i < ra.size(); ++i) {
			sum += std::pow(ra[i].y - rb[i].y, 2);
			n++;
		}
	}
	return n ? std::sqrt(sum / n) : -1.0;
}

} // namespace

// The boards and corners each detector finds per camera. calibd's are held to
// being right (every board OpenCV finds with kMinCorners it finds too, and
// where both have an id they agree); what OpenCV finds that calibd does not is
// counted and printed.
void detectionBesideOpenCv()
{
	for (const Camera &cam : RealRig3::cams_) {
		int common = 0, theirsOnly = 0, oursOnly = 0, missedBoards = 0;
		double sum = 0.0, worst = 0.0;
		cv::Point2d offset(0.0, 0.0); // calibd's - OpenCV's, summed
		std::string missed;
		for (const auto &[name, theirs] : cam.theirs) {
			const auto it = cam.ours.find(name);
			if (it == cam.ours.end()) {
				missedBoards++;
				missed += " " + name;
				theirsOnly += static_cast<int>(theirs.ids.size());
				continue;
			}
			const Matched m = match(it->second, theirs);
			for (size_t i = 0; i < m.ids.size(); ++i) {
				const double d = cv::norm(m.a[i] - m.b[i]);
				offset += cv::Point2d(m.a[i] - m.b[i]);
				sum += d;
				worst = std::max(worst, d / cam.spacing.at(name));
			}
			common += static_cast<int>(m.ids.size());
			theirsOnly += static_cast<int>(theirs.ids.size() - m.ids.size());
			oursOnly += static_cast<int>(it->second.ids.size() - m.ids.size());
		}
		printf("camera %s: boards with >= %d corners in %d images: OpenCV %zu, calibd %zu (missed:%s); corners in "
		       "every image: OpenCV %d, calibd %d\n"
		       "  in OpenCV's boards: corners both find %d (%.3f px apart on average, at most %.3f x the spacing; calibd's "
		       "- OpenCV's %+.3f %+.3f px on average), OpenCV's alone %d (%d boards calibd missed), calibd's alone %d\n",
		       cam.name.c_str(), kMinCorners, cam.images, cam.theirs.size(), cam.ours.size(), missed.c_str(),
		       cam.theirsAllCorners, cam.oursAllCorners, common, common ? sum / common : 0.0, worst,
		       offset.x / std::max(common, 1), offset.y / std::max(common, 1), theirsOnly,
		       missedBoards, oursOnly);
		EXPECT_EQ(missedBoards, 0) << cam.name << ": boards OpenCV finds that calibd misses";
		EXPECT_GE(cam.ours.size(), cam.theirs.size()) << cam.name;
		ASSERT_GT(common, 0) << cam.name;
		// A wrong id is a whole square off.
		EXPECT_LT(worst, 0.3) << cam.name;
	}
}

// Each camera alone: calibd's 5-coefficient solve and model auto beside
// OpenCV's calibrateCamera (flags 0).
void monoBesideCalibrateCamera()
{
	for (const Camera &cam : RealRig3::cams_) {
		const OpenCvMono &o = cam.openCv;
		printf("camera %s: OpenCV calibrateCamera (%zu views): RMS %.4f px, fx %.2f fy %.2f cx %.2f cy %.2f\n",
		       cam.name.c_str(), cam.theirs.size(), o.rms, o.K.at<double>(0, 0), o.K.at<double>(1, 1),
		       o.K.at<double>(0, 2), o.K.at<double>(1, 2));
		ASSERT_TRUE(cam.calibd) << cam.name;
		const Calibration &c = *cam.calibd;
		printf("  calibd %s: RMS %.4f px over %d corners of %zu views (%d corners dropped, %zu views), fx %.2f fy "
		       "%.2f cx %.2f cy %.2f, %.0f ms\n",
		       lensKindName(c.model.kind), c.rms, c.cornersUsed, c.viewNames.size(), c.outliersDropped,
		       c.droppedViews.size(), c.model.fx(), c.model.fy(), c.model.cx(), c.model.cy(), c.summary.timeMs);
		EXPECT_TRUE(c.summary.usable) << cam.name << ": " << c.summary.brief();
		EXPECT_NEAR(c.model.fx(), o.K.at<double>(0, 0), 0.01 * c.model.fx()) << cam.name;

		const auto t0 = std::chrono::steady_clock::now();
		const ModelSelection chosen = selectLensModel({}, RealRig3::pattern_, cam.size, values(cam.ours));
		const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
		ASSERT_TRUE(chosen.ran) << chosen.reason;
		printf("  model auto (%.0f ms): %s\n", ms, chosen.reason.c_str());
	}
}

// The joint rig beside stereoCalibrate for each pair with the reference.
void rigBesideStereoCalibrate()
{
	ASSERT_TRUE(RealRig3::rig_);
	const RigCalibration &rig = *RealRig3::rig_;
	printf("calibd rig (%zu instants, %zu views): RMS %.4f px over %d corners (per camera %.4f %.4f %.4f; %d "
	       "dropped over %.2f px, %zu views unposed), %.0f ms\n",
	       rig.rtRefBoard.size(), RealRig3::rigViews_.size(), rig.rms, rig.cornersUsed, rig.cameraRms[0], rig.cameraRms[1],
	       rig.cameraRms[2], rig.outliersDropped, rig.outlierThresholdPx, rig.unposedViews.size(),
	       rig.summary.timeMs);
	for (int b = 1; b < kCameras; ++b) {
		printf("pair 1-%d:\n", b + 1);
		const Pair &fix = RealRig3::stereo(0, b, cv::CALIB_FIX_INTRINSIC);
		const Pair &free = RealRig3::stereo(0, b, cv::CALIB_USE_INTRINSIC_GUESS);
		printPair("OpenCV stereoCalibrate FIX_INTRINSIC", fix);
		printPair("OpenCV stereoCalibrate free", free);
		const Pair ours = fromRig(rig, 0, b);
		const PairRms rms = rigPairRms(RealRig3::pattern_, rig, RealRig3::rigViews_, 0, b);
		const Pair &best = RealRig3::bestStereo(0, b);
		const double between = rotationDeg(ours.R.t() * best.R);
		printf("  calibd rig: pair RMS %.4f px over %d corners within its threshold (%.4f over all %d), T (%.3f "
		       "%.3f %.3f) mm, |T| %.3f mm (%.3f %% from OpenCV's best), rotation %.4f deg (%.4f deg from "
		       "OpenCV's best)\n",
		       rms.kept, rms.nKept, rms.all, rms.nAll, 1e3 * ours.T.at<double>(0), 1e3 * ours.T.at<double>(1),
		       1e3 * ours.T.at<double>(2), 1e3 * cv::norm(ours.T),
		       100.0 * (cv::norm(ours.T) - cv::norm(best.T)) / cv::norm(best.T), rotationDeg(ours.R), between);
		const PoseSigma sigma = poseSigmaOf(rig, b);
		const auto &s = rig.rtCamRefSigma[b];
		cv::Vec3d rBest;
		cv::Rodrigues(best.R, rBest);
		const RtCamBoard rt = rig.rtCamRef[b];
		printf("  rig sigma: rotation %.4f deg, translation %.4f mm; rig - OpenCV in sigmas: r (%.1f %.1f %.1f) t "
		       "(%.1f %.1f %.1f)\n",
		       sigma.rotationDeg, sigma.translationMm, (rt.rvec[0] - rBest[0]) / s[0],
		       (rt.rvec[1] - rBest[1]) / s[1], (rt.rvec[2] - rBest[2]) / s[2],
		       (rt.tvec[0] - best.T.at<double>(0)) / s[3], (rt.tvec[1] - best.T.at<double>(1)) / s[4],
		       (rt.tvec[2] - best.T.at<double>(2)) / s[5]);
		// The same corners (calibd's) under stereoCalibrate, from calibd's single-camera solves.
		Camera a = RealRig3::cams_[0], c = RealRig3::cams_[b];
		for (Camera *cam : { &a, &c }) {
			cam->openCv.K = cv::Mat(cam->calibd->model.cameraMatrix()).clone();
			cam->openCv.D = cv::Mat(cam->calibd->model.distortion(), true);
		}
		printPair("stereoCalibrate free, calibd's corners",
			  stereoWithOpenCv(a, c, a.ours, c.ours, RealRig3::board_, cv::CALIB_USE_INTRINSIC_GUESS));
		for (double v : s)
			EXPECT_TRUE(std::isfinite(v) && v > 0.0) << "pair 1-" << b + 1;
	}
	EXPECT_TRUE(rig.unposedViews.empty());
}

// The 2-3 pose the rig implies (its 1-3 after the inverse of its 1-2) beside
// stereoCalibrate run on pair 2-3 directly; and OpenCV's own loop, its 1-2 and
// 1-3 composed the same way.
void loopBesideStereoCalibrateOnPair23()
{
	ASSERT_TRUE(RealRig3::rig_);
	const Pair ours = fromRig(*RealRig3::rig_, 1, 2);
	const Pair &direct = RealRig3::bestStereo(1, 2);
	printf("pair 2-3:\n");
	printPair("OpenCV stereoCalibrate FIX_INTRINSIC", RealRig3::stereo(1, 2, cv::CALIB_FIX_INTRINSIC));
	printPair("OpenCV stereoCalibrate free", RealRig3::stereo(1, 2, cv::CALIB_USE_INTRINSIC_GUESS));
	const PoseGap g = gap(ours, direct);
	printf("  calibd rig's 2-3: |T| %.3f mm, rotation %.4f deg; from OpenCV's best 2-3: %.4f deg, baseline %+.3f %%\n",
	       1e3 * cv::norm(ours.T), rotationDeg(ours.R), g.deg, 100.0 * g.baseline);
	const auto loopOf = [](const Pair &p12, const Pair &p13, const Pair &p23) {
		Pair inv12;
		inv12.R = p12.R.t();
		inv12.T = -(p12.R.t() * p12.T);
		return gap(composed(inv12, p13), p23);
	};
	for (int flags : { cv::CALIB_FIX_INTRINSIC, cv::CALIB_USE_INTRINSIC_GUESS }) {
		const PoseGap l = loopOf(RealRig3::stereo(0, 1, flags), RealRig3::stereo(0, 2, flags), RealRig3::stereo(1, 2, flags));
		printf("  OpenCV's own loop (%s): its 1-3 after its 2-1 vs its 2-3: %.4f deg, baseline %+.3f %%\n",
		       flags == cv::CALIB_FIX_INTRINSIC ? "FIX_INTRINSIC" : "free", l.deg, 100.0 * l.baseline);
	}
	const PoseGap best = loopOf(RealRig3::bestStereo(0, 1), RealRig3::bestStereo(0, 2), RealRig3::bestStereo(1, 2));
	EXPECT_LT(g.deg, best.deg) << "the rig's 2-3 farther from OpenCV's best than OpenCV's best loop closes";
}

// The rows of matched corners after each one's rectification, pairs 1-2 and
// 1-3: on calibd's matched corners (asserted), on OpenCV's, and on OpenCV's
// moved by the half pixel its 4.6 ChArUco corners are off (printed): that
// offset is the same in every image, which each camera's cx, cy absorb in
// OpenCV's own fits, but the cameras are rolled by 120° about their axes, so
// in the rectified pair it is a row offset of about a pixel that no calibration
// from unbiased corners has.
void rectifiedRowsBesideOpenCv()
{
	ASSERT_TRUE(RealRig3::rig_);
	for (int b = 1; b < kCameras; ++b) {
		const Pair ours = fromRig(*RealRig3::rig_, 0, b);
		for (int corners : { 0, 1, 2 }) {
			std::vector<Matched> m = corners == 0 ? matchedInstants(RealRig3::cams_[0].ours, RealRig3::cams_[b].ours)
							      : matchedInstants(RealRig3::cams_[0].theirs, RealRig3::cams_[b].theirs);
			if (corners == 2)
				for (Matched &v : m)
					for (auto *pts : { &v.a, &v.b })
						for (cv::Point2f &pt : *pts)
							pt -= cv::Point2f(0.5f, 0.5f);
			const double dyOurs = rowDisparityRms(ours, RealRig3::cams_[0].size, m);
			const double dyFix = rowDisparityRms(RealRig3::stereo(0, b, cv::CALIB_FIX_INTRINSIC), RealRig3::cams_[0].size, m);
			const double dyFree =
				rowDisparityRms(RealRig3::stereo(0, b, cv::CALIB_USE_INTRINSIC_GUESS), RealRig3::cams_[0].size, m);
			const char *label[] = { "calibd's", "OpenCV's", "OpenCV's (-0.5, -0.5) px" };
			printf("pair 1-%d, rectified row disparity (RMS) of %s matched corners (%zu instants): calibd's rig "
			       "%.4f px, OpenCV FIX_INTRINSIC %.4f px, free %.4f px\n",
			       b + 1, label[corners], m.size(), dyOurs, dyFix, dyFree);
			ASSERT_GE(dyOurs, 0.0);
			if (corners == 0) {
				EXPECT_LE(dyOurs, std::min(dyFix, dyFree)) << "pair 1-" << b + 1;
			}
		}
	}
}

// Both detectors and both single-camera solves, per camera.
TEST_F(RealRig3, EachCameraBesideOpenCv)
{
	detectionBesideOpenCv();
	monoBesideCalibrateCamera();
}

// The joint rig beside stereoCalibrate: pairs 1-2 and 1-3, the loop through 2-3,
// the rectified rows.
TEST_F(RealRig3, RigBesideStereoCalibrate)
{
	rigBesideStereoCalibrate();
	loopBesideStereoCalibrateOnPair23();
	rectifiedRowsBesideOpenCv();
}

// The board's print, not either tool: scaled along x by (1 + s/2) and along y
// by (1 - s/2), OpenCV's calibrateCamera on its own corners fits every camera
// better at some s > 0, and each camera's fy/fx, which on the nominal board
// differ by camera, come together (the cameras are rolled 120° apart about
// their axes, so a stretch of the print shows in each one's image along
// another direction). The rig, whose cameras share each instant's board, cannot
// absorb it as each camera's own solve partly does.
TEST_F(RealRig3, BoardPrintIsStretched)
{
	struct Fit {
		double s = 0.0, sumSquares = 0.0, aspectSpread = 0.0;
	};
	std::vector<Fit> fits;
	for (int step = -2; step <= 6; ++step) {
		Fit f{ 0.002 * step };
		cv::Ptr<cv::aruco::CharucoBoard> board = makeCharucoBoard(RealRig3::pattern_);
		for (cv::Point3f &p : board->chessboardCorners) {
			p.x *= static_cast<float>(1.0 + f.s / 2);
			p.y *= static_cast<float>(1.0 - f.s / 2);
		}
		double lo = 2.0, hi = 0.0;
		std::string line;
		for (const Camera &cam : RealRig3::cams_) {
			const OpenCvMono m = calibrateWithOpenCv(cam, board);
			const double aspect = m.K.at<double>(1, 1) / m.K.at<double>(0, 0);
			lo = std::min(lo, aspect);
			hi = std::max(hi, aspect);
			f.sumSquares += m.rms * m.rms;
			char buf[80];
			snprintf(buf, sizeof buf, "  camera %s RMS %.4f px fy/fx %.4f", cam.name.c_str(), m.rms, aspect);
			line += buf;
		}
		f.aspectSpread = hi - lo;
		printf("stretch %+.1f %%:%s\n", 100.0 * f.s, line.c_str());
		fits.push_back(f);
	}
	const auto best = std::min_element(fits.begin(), fits.end(),
					   [](const Fit &a, const Fit &b) { return a.sumSquares < b.sumSquares; });
	const auto nominal = std::find_if(fits.begin(), fits.end(), [](const Fit &f) { return f.s == 0.0; });
	ASSERT_NE(nominal, fits.end());
	printf("best stretch %+.1f %%: fy/fx spread over the cameras %.4f (nominal board %.4f)\n", 100.0 * best->s,
	       best->aspectSpread, nominal->aspectSpread);
	EXPECT_GT(best->s, 0.0);
	EXPECT_LT(best->aspectSpread, 0.5 * nominal->aspectSpread);
}
