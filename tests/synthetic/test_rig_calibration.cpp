// The rig's joint solve on a rendered stereo pair with known truth, beside
// cv::stereoCalibrate (intrinsics from calibrateCamera held fixed, and all free) on
// the same corners and on OpenCV's own corners of the same images: the pose of the
// right camera in the rig, its reported standard deviations, and the start from the
// instants both cameras saw.
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <random>

#include <gtest/gtest.h>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>
#include <yaml-cpp/yaml.h>

#include "calibrator.h"
#include "detector.h"
#include "renderer.h"
#include "rig_calibration.h"
#include "rig_io.h"
#include "uncertainty.h"

using namespace calibd;

namespace {

PatternSpec board()
{
	std::string error;
	return *PatternSpec::parse("chessboard:9x6:0.03", &error);
}

// The truth: two 640x480 cameras of different lenses 12 cm apart, turned by a few degrees.
struct StereoTruth {
	CameraModel left = CameraModel::fromOpenCv(cv::Matx33d(610.0, 0, 322.0, 0, 608.0, 241.0, 0, 0, 1),
						   { -0.21, 0.05, 0.0004, -0.0003, 0.0 }, { 640, 480 });
	CameraModel right = CameraModel::fromOpenCv(cv::Matx33d(596.0, 0, 316.5, 0, 597.5, 244.0, 0, 0, 1),
						    { -0.18, 0.03, -0.0002, 0.0005, 0.0 }, { 640, 480 });
	RtCamBoard rightFromLeft{ cv::Vec3d(0.010, -0.035, 0.006), cv::Vec3d(-0.12, 0.002, 0.003) };
};

using MaybeCorners = std::optional<std::vector<cv::Point2f>>;

struct Corners {
	std::vector<MaybeCorners> left, right; // per instant
};

// OpenCV's corners in the board's order: its grid may start at the opposite corner
// (the board's two 180-degree orders); the one nearer the truth is taken.
std::vector<cv::Point2f> inBoardOrder(std::vector<cv::Point2f> found, const std::vector<cv::Point2f> &truth)
{
	const double forward = cv::norm(found.front() - truth.front());
	const double reversed = cv::norm(found.back() - truth.front());
	if (reversed < forward)
		std::reverse(found.begin(), found.end());
	return found;
}

// The refinement radius ROS's camera_calibration uses: half the least distance
// between neighbouring corners, large enough to snap to the corner and too small
// to reach the next one.
int rosRadius(const std::vector<cv::Point2f> &c, cv::Size size)
{
	double least = INFINITY;
	for (int r = 0; r < size.height; ++r)
		for (int k = 0; k < size.width; ++k) {
			const cv::Point2f p = c[size_t(r * size.width + k)];
			if (k + 1 < size.width)
				least = std::min(least, double(cv::norm(p - c[size_t(r * size.width + k + 1)])));
			if (r + 1 < size.height)
				least = std::min(least, double(cv::norm(p - c[size_t((r + 1) * size.width + k)])));
		}
	return std::max(1, int(std::ceil(0.5 * least)));
}

// What a plain OpenCV user gets from the same image: findChessboardCorners, then
// cornerSubPix as OpenCV's stereo_calib sample does (11x11) and as ROS's
// camera_calibration does (rosRadius). findChessboardCornersSB (CALIB_CB_ACCURACY)
// was measured worse on these images (0.20 deg, 1.4 mm on a three-camera session
// against 0.044 deg, 0.055 mm) and 0.6 s an image: not run.
void openCvDetect(const RenderedView &v, MaybeCorners *sample, MaybeCorners *ros)
{
	if (!v.cornersInside)
		return;
	const cv::Size size = board().size();
	std::vector<cv::Point2f> found;
	if (!cv::findChessboardCorners(v.image, size, found, cv::CALIB_CB_ADAPTIVE_THRESH | cv::CALIB_CB_NORMALIZE_IMAGE))
		return;
	using Tc = cv::TermCriteria;
	std::vector<cv::Point2f> refined = found;
	cv::cornerSubPix(v.image, refined, { 11, 11 }, { -1, -1 }, Tc(Tc::COUNT + Tc::EPS, 30, 0.01));
	*sample = inBoardOrder(refined, v.corners);
	const int radius = rosRadius(found, size);
	cv::cornerSubPix(v.image, found, { radius, radius }, { -1, -1 }, Tc(Tc::COUNT + Tc::EPS, 30, 0.1));
	*ros = inBoardOrder(found, v.corners);
}

// OpenCV's corners of the same images, refined both ways.
struct OpenCvCorners {
	Corners sample, ros;
};

// The board at `pose` rendered through `r` and detected; none when it is not wholly in
// the image or not found. With `opencv`, OpenCV's detections of the same image are
// appended to its corners of the camera (`left` or right).
MaybeCorners renderAndDetect(const Renderer &r, const Detector &detector, const RtCamBoard &pose, uint64_t seed,
			     OpenCvCorners *opencv = nullptr, bool left = true)
{
	const RenderedView v = r.render(board(), pose, seed);
	if (opencv) {
		MaybeCorners sample, ros;
		openCvDetect(v, &sample, &ros);
		(left ? opencv->sample.left : opencv->sample.right).push_back(sample);
		(left ? opencv->ros.left : opencv->ros.right).push_back(ros);
	}
	if (!v.cornersInside)
		return std::nullopt;
	const Detection det = detector.detect(v.image);
	return det.found ? MaybeCorners(det.corners) : std::nullopt;
}

// Renders and detects each instant in both cameras; a board one camera cannot see whole is left out there.
// With `opencv`, OpenCV's own detections of the same images too.
Corners renderInstants(const StereoTruth &t, int count, uint32_t seed, OpenCvCorners *opencv = nullptr)
{
	RenderOptions ro;
	ro.noiseSigma = 2.0;
	ro.blurSigma = 0.6;
	const Renderer left(t.left, ro), right(t.right, ro);
	const PatternSpec pattern = board();
	DetectorOptions dopt;
	dopt.timeBudgetMs = 5000;
	Detector detector(pattern, dopt);
	PoseSetOptions po;
	po.maxCoverage = 0.35;
	Corners out;
	uint64_t frame = seed;
	for (const RtCamBoard &pose : generatePoses(t.left, pattern, count, seed, po)) {
		out.left.push_back(renderAndDetect(left, detector, pose, ++frame, opencv, true));
		out.right.push_back(renderAndDetect(right, detector, composePoses(t.rightFromLeft, pose), ++frame, opencv, false));
	}
	return out;
}

double rotationErrorDeg(const cv::Vec3d &a, const cv::Vec3d &b)
{
	cv::Matx33d Ra, Rb;
	cv::Rodrigues(a, Ra);
	cv::Rodrigues(b, Rb);
	cv::Vec3d d;
	cv::Rodrigues(Ra * Rb.t(), d);
	return cv::norm(d) * 180.0 / CV_PI;
}

struct PoseError {
	double rotDeg = 0.0, transMm = 0.0;
};

PoseError poseError(const RtCamBoard &est, const RtCamBoard &truth)
{
	return { rotationErrorDeg(est.rvec, truth.rvec), 1000.0 * cv::norm(est.tvec - truth.tvec) };
}

// calibd's own single-camera calibration of one camera's views: the rig's start.
CameraModel calibrateAlone(const std::vector<std::optional<std::vector<cv::Point2f>>> &views,
			   cv::Size size = { 640, 480 }, LensKind kind = LensKind::OpenCv5)
{
	std::vector<ViewObservation> obs;
	for (size_t i = 0; i < views.size(); ++i)
		if (views[i])
			obs.push_back({ "v" + std::to_string(i), *views[i], {} });
	CalibrationError err;
	CalibratorOptions o;
	o.lens = kind;
	const auto c = Calibrator(o).calibrate(board(), size, obs, &err);
	EXPECT_TRUE(c.has_value()) << err.message;
	return c ? c->model : CameraModel{};
}

std::vector<RigView> rigViews(const Corners &c)
{
	std::vector<RigView> views;
	for (size_t i = 0; i < c.left.size(); ++i) {
		if (c.left[i])
			views.push_back({ 0, int(i), { "l" + std::to_string(i), *c.left[i], {} } });
		if (c.right[i])
			views.push_back({ 1, int(i), { "r" + std::to_string(i), *c.right[i], {} } });
	}
	return views;
}

// cv::stereoCalibrate on the instants both cameras saw, from calibrateCamera's intrinsics.
PoseError openCvStereo(const Corners &c, const StereoTruth &t, int flags)
{
	std::vector<std::vector<cv::Point3f>> obj, objL, objR;
	std::vector<std::vector<cv::Point2f>> l, r, onlyL, onlyR;
	std::vector<cv::Point3f> pts;
	for (const cv::Point3d &p : board().boardPoints())
		pts.emplace_back(float(p.x), float(p.y), float(p.z));
	for (size_t i = 0; i < c.left.size(); ++i) {
		if (c.left[i])
			objL.push_back(pts), onlyL.push_back(*c.left[i]);
		if (c.right[i])
			objR.push_back(pts), onlyR.push_back(*c.right[i]);
		if (c.left[i] && c.right[i])
			obj.push_back(pts), l.push_back(*c.left[i]), r.push_back(*c.right[i]);
	}
	cv::Mat K1, D1, K2, D2, R, T, E, F, rv, tv;
	cv::calibrateCamera(objL, onlyL, { 640, 480 }, K1, D1, rv, tv);
	cv::calibrateCamera(objR, onlyR, { 640, 480 }, K2, D2, rv, tv);
	cv::stereoCalibrate(obj, l, r, K1, D1, K2, D2, { 640, 480 }, R, T, E, F, flags,
			    cv::TermCriteria(cv::TermCriteria::COUNT + cv::TermCriteria::EPS, 200, 1e-12));
	cv::Vec3d rvec;
	cv::Rodrigues(R, rvec);
	return poseError({ rvec, cv::Vec3d(T.at<double>(0), T.at<double>(1), T.at<double>(2)) }, t.rightFromLeft);
}

// OpenCV's four runs on its own corners: the sample's and ROS's refinement, each
// with the intrinsics held (CALIB_FIX_INTRINSIC) and free.
constexpr int kOpenCvRuns = 4;
const char *const kOpenCvRunNames[kOpenCvRuns] = { "11x11 held", "11x11 free", "ROS held", "ROS free" };
using OpenCvRuns = std::array<PoseError, kOpenCvRuns>;

OpenCvRuns openCvRuns(const OpenCvCorners &opencv, const StereoTruth &t)
{
	OpenCvRuns runs;
	int k = 0;
	for (const Corners *c : { &opencv.sample, &opencv.ros })
		for (int flags : { cv::CALIB_FIX_INTRINSIC, cv::CALIB_USE_INTRINSIC_GUESS })
			runs[size_t(k++)] = openCvStereo(*c, t, flags);
	return runs;
}

// The best of the runs, rotation and translation each at its best (with the
// truth in hand, run by run: more than a careful OpenCV user gets).
PoseError bestOf(const OpenCvRuns &runs)
{
	PoseError best{ INFINITY, INFINITY };
	for (const PoseError &e : runs)
		best = { std::min(best.rotDeg, e.rotDeg), std::min(best.transMm, e.transMm) };
	return best;
}

int boardsFound(const std::vector<MaybeCorners> &views)
{
	return int(std::count_if(views.begin(), views.end(), [](const MaybeCorners &v) { return v.has_value(); }));
}

} // namespace

TEST(RigPoses, ComposeInvertAndAverage)
{
	const RtCamBoard a{ cv::Vec3d(0.1, -0.2, 0.3), cv::Vec3d(0.5, -0.1, 2.0) };
	const RtCamBoard id = composePoses(a, invertPose(a));
	EXPECT_LT(cv::norm(id.rvec), 1e-12);
	EXPECT_LT(cv::norm(id.tvec), 1e-12);
	// Boards seen by two cameras rt_b_a apart: the average gives rt_b_a back, and
	// one instant far off does not move it much (the median, the chordal mean of 9).
	const RtCamBoard rel{ cv::Vec3d(0.02, -0.03, 0.01), cv::Vec3d(-0.12, 0.0, 0.002) };
	std::vector<RtCamBoard> inA, inB;
	std::mt19937 rng(3);
	std::normal_distribution<double> n(0.0, 1.0);
	for (int i = 0; i < 9; ++i) {
		const RtCamBoard board{ cv::Vec3d(0.3 * n(rng), 0.3 * n(rng), 0.1 * n(rng)),
					cv::Vec3d(0.1 * n(rng), 0.1 * n(rng), 0.8 + 0.1 * n(rng)) };
		inA.push_back(board);
		inB.push_back(composePoses(rel, board));
	}
	inB[4].tvec += cv::Vec3d(0.05, 0.0, 0.0); // a bad instant: 5 cm off
	const auto avg = averageRelativePose(inA, inB);
	ASSERT_TRUE(avg.has_value());
	EXPECT_LT(rotationErrorDeg(avg->rvec, rel.rvec), 0.5);
	EXPECT_LT(cv::norm(avg->tvec - rel.tvec), 0.006);
	EXPECT_FALSE(averageRelativePose({}, {}).has_value());
}

namespace {

// One rendered session of the pair: calibd's error, OpenCV's on the same corners
// (intrinsics held, free) and on its own corners of the same images (its best).
struct StereoRun {
	PoseError ours, fixed, free, opencv; // opencv: bestOf(runs)
	OpenCvRuns runs{};
	double sigmaRotDeg = 0.0, sigmaTransMm = 0.0, rms = 0.0;
	int both = 0;
};

StereoRun runStereo(const StereoTruth &truth, uint32_t seed)
{
	StereoRun r;
	OpenCvCorners oc;
	const Corners c = renderInstants(truth, 28, seed, &oc);
	for (size_t i = 0; i < c.left.size(); ++i)
		r.both += c.left[i] && c.right[i];
	EXPECT_GE(r.both, 12) << "the pair must see enough boards together";
	const std::vector<CameraModel> start = { calibrateAlone(c.left), calibrateAlone(c.right) };
	CalibrationError err;
	const auto rig = calibrateRig(board(), start, rigViews(c), {}, &err);
	EXPECT_TRUE(rig.has_value()) << err.message;
	if (!rig)
		return r;
	r.ours = poseError(rig->rtCamRef[1], truth.rightFromLeft);
	r.fixed = openCvStereo(c, truth, cv::CALIB_FIX_INTRINSIC);
	r.free = openCvStereo(c, truth, cv::CALIB_USE_INTRINSIC_GUESS);
	r.runs = openCvRuns(oc, truth);
	r.opencv = bestOf(r.runs);
	const PoseSigma sigma = poseSigmaOf(*rig, 1);
	r.sigmaRotDeg = sigma.rotationDeg;
	r.sigmaTransMm = sigma.translationMm;
	r.rms = rig->rms;
	printf("seed %u: %d instants both see, RMS %.4f px; boards left/right OpenCV %d/%d, calibd %d/%d\n", seed, r.both,
	       r.rms, boardsFound(oc.ros.left), boardsFound(oc.ros.right), boardsFound(c.left), boardsFound(c.right));
	printf("  rotation error deg: calibd %.5f (sigma %.5f); stereoCalibrate on calibd's corners fixed %.5f free "
	       "%.5f; OpenCV on its own corners %.5f\n",
	       r.ours.rotDeg, r.sigmaRotDeg, r.fixed.rotDeg, r.free.rotDeg, r.opencv.rotDeg);
	printf("  translation error mm: calibd %.4f (sigma %.4f); stereoCalibrate on calibd's corners fixed %.4f free "
	       "%.4f; OpenCV on its own corners %.4f\n",
	       r.ours.transMm, r.sigmaTransMm, r.fixed.transMm, r.free.transMm, r.opencv.transMm);
	return r;
}

} // namespace

// Over three rendered sessions of the pair (one session's errors are single
// draws), every run within 3 sigma. On the same corners the two solvers have the
// same information and tie (calibd / stereoCalibrate all free, measured: rotation
// 0.97, translation 0.82). From the same images, each tool its own corners,
// calibd's corners make the difference. OpenCV is taken at the better of its
// runs over the sessions (ROS's refinement, intrinsics free: the sample's 11x11
// window errs by a degree on seed 11, its squares being small), measured 0.46 of
// its rotation error and 0.30 of its translation error; and against the best of
// its runs picked session by session with the truth (no user can), 0.53 and 0.30.
TEST(RigCalibration, RenderedStereoPairBesideStereoCalibrate)
{
	const StereoTruth truth;
	StereoRun mean;
	OpenCvRuns runs{};
	auto add = [](PoseError *sum, const PoseError &e) { sum->rotDeg += e.rotDeg / 3, sum->transMm += e.transMm / 3; };
	for (uint32_t seed : { 11u, 12u, 13u }) {
		SCOPED_TRACE(seed);
		const StereoRun r = runStereo(truth, seed);
		EXPECT_LE(r.ours.rotDeg, 3.0 * r.sigmaRotDeg);
		EXPECT_LE(r.ours.transMm, 3.0 * r.sigmaTransMm);
		EXPECT_LT(r.rms, 0.2);
		add(&mean.ours, r.ours);
		add(&mean.fixed, r.fixed);
		add(&mean.free, r.free);
		add(&mean.opencv, r.opencv);
		for (int k = 0; k < kOpenCvRuns; ++k)
			add(&runs[size_t(k)], r.runs[size_t(k)]);
	}
	for (int k = 0; k < kOpenCvRuns; ++k)
		printf("OpenCV on its own corners, %s, mean: %.5f deg %.4f mm\n", kOpenCvRunNames[k], runs[size_t(k)].rotDeg,
		       runs[size_t(k)].transMm);
	const PoseError better = bestOf(runs); // the better run over the sessions
	printf("mean over 3 sessions: calibd %.5f deg %.4f mm; stereoCalibrate on calibd's corners fixed %.5f deg %.4f "
	       "mm, free %.5f deg %.4f mm; OpenCV on its own corners, its better run %.5f deg %.4f mm (calibd / OpenCV "
	       "%.2f, %.2f), its best run by session %.5f deg %.4f mm (%.2f, %.2f)\n",
	       mean.ours.rotDeg, mean.ours.transMm, mean.fixed.rotDeg, mean.fixed.transMm, mean.free.rotDeg,
	       mean.free.transMm, better.rotDeg, better.transMm, mean.ours.rotDeg / better.rotDeg,
	       mean.ours.transMm / better.transMm, mean.opencv.rotDeg, mean.opencv.transMm,
	       mean.ours.rotDeg / mean.opencv.rotDeg, mean.ours.transMm / mean.opencv.transMm);
	EXPECT_LE(mean.ours.rotDeg, 1.25 * mean.free.rotDeg);
	EXPECT_LE(mean.ours.transMm, 1.25 * mean.free.transMm);
	EXPECT_LE(mean.ours.rotDeg, 0.5 * better.rotDeg);
	EXPECT_LE(mean.ours.transMm, 0.5 * better.transMm);
	EXPECT_LE(mean.ours.rotDeg, 0.75 * mean.opencv.rotDeg);
	EXPECT_LE(mean.ours.transMm, 0.5 * mean.opencv.transMm);
}

TEST(RigCalibration, ACameraThatNeverSeesTheBoardWithAnotherIsAnError)
{
	const StereoTruth truth;
	Corners c = renderInstants(truth, 10, 5);
	// Keep the left camera's boards at even instants only, the right's at odd ones.
	for (size_t i = 0; i < c.left.size(); ++i)
		(i % 2 ? c.left : c.right)[i].reset();
	const std::vector<CameraModel> start = { truth.left, truth.right };
	CalibrationError err;
	EXPECT_FALSE(calibrateRig(board(), start, rigViews(c), {}, &err).has_value());
	EXPECT_EQ(err.code, CalibrationError::Code::Degenerate);
	EXPECT_NE(err.message.find("camera 1 never sees the board"), std::string::npos) << err.message;
}

namespace {

// The rendered pair's rig and corners, solved once for the file tests.
struct SolvedPair {
	Corners corners;
	RigCalibration rig;
};

const SolvedPair &solvedPair()
{
	static const SolvedPair p = [] {
		const StereoTruth truth;
		SolvedPair s;
		s.corners = renderInstants(truth, 28, 11);
		const std::vector<CameraModel> start = { calibrateAlone(s.corners.left), calibrateAlone(s.corners.right) };
		CalibrationError err;
		s.rig = *calibrateRig(board(), start, rigViews(s.corners), {}, &err);
		return s;
	}();
	return p;
}

cv::Mat read(const cv::FileStorage &fs, const char *key)
{
	cv::Mat m;
	fs[key] >> m;
	return m;
}

} // namespace

// The OpenCV file holds what cv::stereoRectify makes of its own inputs, and the
// pair it rectifies puts matched corners on one row.
TEST(RigFiles, OpenCvFileRectifiesAsStereoRectifyDoes)
{
	const SolvedPair &p = solvedPair();
	cv::FileStorage fs(renderRigOpenCv(p.rig, { "left", "right" }), cv::FileStorage::READ | cv::FileStorage::MEMORY);
	ASSERT_TRUE(fs.isOpened());
	const cv::Mat M1 = read(fs, "M1"), D1 = read(fs, "D1"), M2 = read(fs, "M2"), D2 = read(fs, "D2"),
		      R = read(fs, "R"), T = read(fs, "T");
	cv::Mat R1, R2, P1, P2, Q;
	cv::stereoRectify(M1, D1, M2, D2, { 640, 480 }, R, T, R1, R2, P1, P2, Q, cv::CALIB_ZERO_DISPARITY, 0.0);
	EXPECT_LT(cv::norm(R1, read(fs, "R1")), 1e-9);
	EXPECT_LT(cv::norm(P2, read(fs, "P2")), 1e-6);
	EXPECT_LT(cv::norm(Q, read(fs, "Q")), 1e-6);
	EXPECT_NEAR(cv::norm(T), 0.12, 0.001) << "the baseline";
	cv::Mat map1, map2;
	cv::initUndistortRectifyMap(M2, D2, R2, P2, { 640, 480 }, CV_32FC1, map1, map2);
	EXPECT_EQ(map1.size(), cv::Size(640, 480));

	// Matched corners after rectification: the same row in both images.
	double sum = 0.0;
	int n = 0;
	for (size_t i = 0; i < p.corners.left.size(); ++i) {
		if (!p.corners.left[i] || !p.corners.right[i])
			continue;
		std::vector<cv::Point2f> l, r;
		cv::undistortPoints(*p.corners.left[i], l, M1, D1, R1, P1);
		cv::undistortPoints(*p.corners.right[i], r, M2, D2, R2, P2);
		for (size_t k = 0; k < l.size(); ++k, ++n)
			sum += (l[k].y - r[k].y) * (l[k].y - r[k].y);
	}
	const double rowRms = std::sqrt(sum / n);
	printf("rectified row disparity of matched corners: RMS %.4f px over %d corners\n", rowRms, n);
	EXPECT_LT(rowRms, 0.05);
	EXPECT_GT(fs["camera_1_sigma_translation_mm"].real(), 0.0);
}

// camchain.yaml as Kalibr writes it: camN keys, T_cn_cnm1 4x4 rows (the previous
// camera's coordinates into this one's), radtan with four coefficients.
TEST(RigFiles, KalibrCamchainAndRosStereo)
{
	const SolvedPair &p = solvedPair();
	std::string why;
	const auto chain = renderKalibrCamchain(p.rig, { "left", "right" }, &why);
	ASSERT_TRUE(chain.has_value()) << why;
	const YAML::Node y = YAML::Load(*chain);
	ASSERT_TRUE(y["cam0"] && y["cam1"]) << *chain;
	EXPECT_FALSE(y["cam0"]["T_cn_cnm1"]);
	EXPECT_EQ(y["cam1"]["camera_model"].as<std::string>(), "pinhole");
	EXPECT_EQ(y["cam1"]["distortion_model"].as<std::string>(), "radtan");
	EXPECT_EQ(y["cam1"]["distortion_coeffs"].size(), 4u);
	EXPECT_EQ(y["cam1"]["intrinsics"].size(), 4u);
	EXPECT_EQ(y["cam1"]["resolution"][0].as<int>(), 640);
	const YAML::Node T = y["cam1"]["T_cn_cnm1"];
	ASSERT_EQ(T.size(), 4u);
	cv::Matx33d R;
	cv::Rodrigues(p.rig.rtCamRef[1].rvec, R);
	for (int r = 0; r < 3; ++r) {
		for (int c = 0; c < 3; ++c)
			EXPECT_NEAR(T[r][c].as<double>(), R(r, c), 1e-12);
		EXPECT_NEAR(T[r][3].as<double>(), p.rig.rtCamRef[1].tvec[r], 1e-12);
	}
	EXPECT_EQ(T[3][3].as<double>(), 1.0);

	// ROS: the right camera's projection carries Tx = -fx' * baseline.
	const auto ros = renderRosStereoCamera(p.rig, { "left", "right" }, 1);
	ASSERT_TRUE(ros.has_value());
	const YAML::Node r = YAML::Load(*ros);
	const YAML::Node P = r["projection_matrix"]["data"];
	ASSERT_EQ(P.size(), 12u);
	EXPECT_NEAR(P[3].as<double>() / P[0].as<double>(), -0.12, 0.001);
	EXPECT_EQ(r["rectification_matrix"]["data"].size(), 9u);
	const YAML::Node left = YAML::Load(*renderRosStereoCamera(p.rig, { "left", "right" }, 0));
	EXPECT_EQ(left["projection_matrix"]["data"][3].as<double>(), 0.0);
}

// Kalibr's own ds and eucm camera models: the two coefficients lead the
// intrinsics, no distortion; OpenCV has no rectification for them, so there
// is no ROS stereo pair, and the OpenCV rig file names the model.
TEST(RigFiles, KalibrCamchainWritesDoubleSphereAndEucm)
{
	RigCalibration rig = solvedPair().rig;
	const double coefficients[2][2] = { { -0.18, 0.59 }, { 0.61, 1.09 } };
	const LensKind kinds[2] = { LensKind::DoubleSphere, LensKind::Eucm };
	for (int c = 0; c < 2; ++c) {
		rig.cameras[c].kind = kinds[c];
		for (int i = CameraModel::kDistortion; i < CameraModel::kIntrinsicCount; ++i)
			rig.cameras[c].params[i] = 0.0;
		rig.cameras[c].params[CameraModel::K1] = coefficients[c][0];
		rig.cameras[c].params[CameraModel::K2] = coefficients[c][1];
	}
	std::string why;
	const auto chain = renderKalibrCamchain(rig, { "left", "right" }, &why);
	ASSERT_TRUE(chain.has_value()) << why;
	const YAML::Node y = YAML::Load(*chain);
	for (int c = 0; c < 2; ++c) {
		const YAML::Node cam = y["cam" + std::to_string(c)];
		const CameraModel &m = rig.cameras[c];
		EXPECT_EQ(cam["camera_model"].as<std::string>(), c == 0 ? "ds" : "eucm");
		EXPECT_EQ(cam["distortion_model"].as<std::string>(), "none");
		EXPECT_EQ(cam["distortion_coeffs"].size(), 0u);
		EXPECT_EQ(cam["intrinsics"].as<std::vector<double>>(),
			  (std::vector<double>{ coefficients[c][0], coefficients[c][1], m.fx(), m.fy(), m.cx(), m.cy() }));
	}
	EXPECT_FALSE(rectifyWithReference(rig, 1));
	rig.cameras[1].kind = LensKind::DoubleSphere;
	EXPECT_FALSE(rectifyWithReference(rig, 1));
	EXPECT_FALSE(renderRosStereoCamera(rig, { "left", "right" }, 1));
	const std::string opencv = renderRigOpenCv(rig, { "left", "right" });
	EXPECT_NE(opencv.find("camera_0_model: ds"), std::string::npos) << opencv;
	EXPECT_EQ(opencv.find("pair_1_"), std::string::npos) << opencv;
}

// Three cameras, one of them a fisheye (800x600, about 200 degrees across), boards
// sometimes seen by one or two of them only: every camera's pose against the truth,
// the fisheye's as good as the pinholes'.
namespace {

// Three cameras, one of them a fisheye: the left and right of the pair and an
// 800x600 fisheye above them.
struct ThreeCameraTruth {
	StereoTruth pair;
	LensModel fisheye = *LensModel::create(LensKind::Fisheye, cv::Matx33d(280.0, 0, 399.5, 0, 280.5, 299.5, 0, 0, 1),
					       { 0.012, -0.002, 0.0002, -0.00001 }, { 800, 600 }, nullptr);
	RtCamBoard fishFromLeft{ cv::Vec3d(0.02, 0.17, -0.01), cv::Vec3d(-0.06, -0.03, 0.004) };
};

struct ThreeCameraRun {
	PoseError right, fish, opencv; // opencv: bestOf(runs), on its own corners of the pinhole pair
	OpenCvRuns runs{};
	PoseSigma rightSigma, fishSigma;
	double rms = 0.0;
	int all = 0; // instants all three cameras saw
};

ThreeCameraRun runThreeCameras(const ThreeCameraTruth &t, uint32_t seed)
{
	RenderOptions ro;
	ro.noiseSigma = 2.0;
	ro.blurSigma = 0.6;
	const Renderer rl(t.pair.left, ro), rr(t.pair.right, ro), rf(t.fisheye, ro);
	const PatternSpec pattern = board();
	DetectorOptions dopt;
	dopt.timeBudgetMs = 5000;
	dopt.exhaustive = true;
	Detector detector(pattern, dopt);
	PoseSetOptions po;
	po.maxCoverage = 0.35;
	std::vector<std::vector<MaybeCorners>> seen(3);
	uint64_t frame = 0;
	OpenCvCorners oc; // OpenCV's own corners of the pinhole pair's images
	for (const RtCamBoard &pose : generatePoses(t.pair.left, pattern, 20, seed, po)) {
		seen[0].push_back(renderAndDetect(rl, detector, pose, ++frame, &oc, true));
		seen[1].push_back(renderAndDetect(rr, detector, composePoses(t.pair.rightFromLeft, pose), ++frame, &oc, false));
		seen[2].push_back(renderAndDetect(rf, detector, composePoses(t.fishFromLeft, pose), ++frame));
	}
	ThreeCameraRun run;
	std::vector<RigView> views;
	for (size_t i = 0; i < seen[0].size(); ++i) {
		run.all += seen[0][i] && seen[1][i] && seen[2][i];
		for (int c = 0; c < 3; ++c)
			if (seen[c][i])
				views.push_back({ c, int(i), { "c" + std::to_string(c) + "_" + std::to_string(i), *seen[c][i], {} } });
	}
	EXPECT_GE(run.all, 8) << "boards all three cameras see";
	const std::vector<CameraModel> start = { calibrateAlone(seen[0]), calibrateAlone(seen[1]),
						 calibrateAlone(seen[2], { 800, 600 }, LensKind::Fisheye) };
	CalibrationError err;
	const auto rig = calibrateRig(pattern, start, views, {}, &err);
	EXPECT_TRUE(rig.has_value()) << err.message;
	if (!rig)
		return run;
	EXPECT_EQ(rig->cameras[2].kind, LensKind::Fisheye);
	run.right = poseError(rig->rtCamRef[1], t.pair.rightFromLeft);
	run.fish = poseError(rig->rtCamRef[2], t.fishFromLeft);
	run.rightSigma = poseSigmaOf(*rig, 1);
	run.fishSigma = poseSigmaOf(*rig, 2);
	run.rms = rig->rms;
	run.runs = openCvRuns(oc, t.pair);
	run.opencv = bestOf(run.runs);
	return run;
}

} // namespace

// Over three rendered sessions (one session's errors are single draws): the
// right camera's pose at most half OpenCV's error on the pinhole pair of the same
// images, against the better of its runs over the sessions (rotation and
// translation), and better than the best of its runs picked session by session;
// every pose within 3 sigma; and the fisheye's (OpenCV cannot pair a pinhole with
// a fisheye) as good as the pinhole's in its own pixels.
TEST(RigCalibration, ThreeCamerasOneOfThemFisheye)
{
	const ThreeCameraTruth t;
	PoseError sum[3];
	OpenCvRuns runs{};
	double rightPx = 0.0, fishPx = 0.0;
	for (uint32_t seed : { 17u, 18u, 19u }) {
		SCOPED_TRACE(seed);
		const ThreeCameraRun r = runThreeCameras(t, seed);
		printf("seed %u: %d instants all see, RMS %.4f px; errors right %.5f deg %.4f mm (sigma %.5f, %.4f), "
		       "fisheye %.5f deg %.4f mm (sigma %.5f, %.4f); OpenCV's best %.5f deg %.4f mm\n",
		       seed, r.all, r.rms, r.right.rotDeg, r.right.transMm, r.rightSigma.rotationDeg,
		       r.rightSigma.translationMm, r.fish.rotDeg, r.fish.transMm, r.fishSigma.rotationDeg,
		       r.fishSigma.translationMm, r.opencv.rotDeg, r.opencv.transMm);
		EXPECT_LT(r.rms, 0.2);
		EXPECT_LE(r.right.rotDeg, 3.0 * r.rightSigma.rotationDeg);
		EXPECT_LE(r.right.transMm, 3.0 * r.rightSigma.translationMm);
		EXPECT_LE(r.fish.rotDeg, 3.0 * r.fishSigma.rotationDeg);
		EXPECT_LE(r.fish.transMm, 3.0 * r.fishSigma.translationMm);
		const PoseError *each[3] = { &r.right, &r.fish, &r.opencv };
		for (int k = 0; k < 3; ++k)
			sum[k].rotDeg += each[k]->rotDeg / 3, sum[k].transMm += each[k]->transMm / 3;
		for (int k = 0; k < kOpenCvRuns; ++k)
			runs[size_t(k)].rotDeg += r.runs[size_t(k)].rotDeg / 3,
				runs[size_t(k)].transMm += r.runs[size_t(k)].transMm / 3;
		// The rotation error in each camera's pixels (the fisheye's pixel
		// subtends 2.2 times the right camera's angle).
		rightPx += r.right.rotDeg * CV_PI / 180.0 * t.pair.right.fx() / 3;
		fishPx += r.fish.rotDeg * CV_PI / 180.0 * t.fisheye.fx() / 3;
	}
	const PoseError better = bestOf(runs);
	printf("mean over 3 sessions: right %.5f deg %.4f mm, fisheye %.5f deg %.4f mm; OpenCV on the pinhole pair, "
	       "its better run %.5f deg %.4f mm (right / OpenCV %.2f, %.2f), its best run by session %.5f deg %.4f mm "
	       "(%.2f, %.2f); rotation error in each camera's pixels: right %.4f, fisheye %.4f px\n",
	       sum[0].rotDeg, sum[0].transMm, sum[1].rotDeg, sum[1].transMm, better.rotDeg, better.transMm,
	       sum[0].rotDeg / better.rotDeg, sum[0].transMm / better.transMm, sum[2].rotDeg, sum[2].transMm,
	       sum[0].rotDeg / sum[2].rotDeg, sum[0].transMm / sum[2].transMm, rightPx, fishPx);
	EXPECT_LE(sum[0].rotDeg, 0.5 * better.rotDeg);
	EXPECT_LE(sum[0].transMm, 0.5 * better.transMm);
	EXPECT_LE(sum[0].rotDeg, 0.5 * sum[2].rotDeg);
	EXPECT_LE(sum[0].transMm, sum[2].transMm);
	EXPECT_LE(fishPx, 1.5 * rightPx);
}

// Is the reported sigma of rt_cam_ref honest? Thirty draws of the same kind of
// session (14 instants both cameras see, poses and corner noise drawn anew,
// 0.2 px Gaussian on projected corners): the pose error is within 3 sigma on
// every run, and on average not below a third of it (for a Gaussian error the
// norm over the three axes averages ~0.9 of the sigmas' norm).
TEST(RigCalibration, ReportedPoseSigmaMatchesTheErrorOverManyRuns)
{
	const StereoTruth t;
	const PatternSpec pattern = board();
	PoseSetOptions po;
	po.maxCoverage = 0.35;
	double sumRot = 0.0, sumTrans = 0.0;
	int runs = 0;
	for (uint32_t seed = 1; seed <= 30; ++seed) {
		std::mt19937 rng(seed);
		std::normal_distribution<double> noise(0.0, 0.2);
		Corners c;
		auto observe = [&](const CameraModel &m, const RtCamBoard &p) -> std::optional<std::vector<cv::Point2f>> {
			std::vector<cv::Point2d> px;
			if (!projectBoard(m, p, pattern.boardPoints(), &px))
				return std::nullopt;
			std::vector<cv::Point2f> out;
			for (const auto &q : px) {
				if (q.x < 0 || q.y < 0 || q.x >= m.imageSize.width || q.y >= m.imageSize.height)
					return std::nullopt;
				out.emplace_back(float(q.x + noise(rng)), float(q.y + noise(rng)));
			}
			return out;
		};
		for (const RtCamBoard &pose : generatePoses(t.left, pattern, 14, 100 + seed, po)) {
			c.left.push_back(observe(t.left, pose));
			c.right.push_back(observe(t.right, composePoses(t.rightFromLeft, pose)));
		}
		CalibrationError err;
		const auto rig = calibrateRig(pattern, { calibrateAlone(c.left), calibrateAlone(c.right) }, rigViews(c), {},
					      &err);
		ASSERT_TRUE(rig) << err.message;
		const PoseError e = poseError(rig->rtCamRef[1], t.rightFromLeft);
		const PoseSigma s = poseSigmaOf(*rig, 1);
		ASSERT_GT(s.rotationDeg, 0.0);
		EXPECT_LT(e.rotDeg, 3.0 * s.rotationDeg) << "run " << seed;
		EXPECT_LT(e.transMm, 3.0 * s.translationMm) << "run " << seed;
		sumRot += e.rotDeg / s.rotationDeg;
		sumTrans += e.transMm / s.translationMm;
		runs++;
	}
	printf("over %d runs, pose error / reported sigma: rotation %.2f, translation %.2f (mean)\n", runs,
	       sumRot / runs, sumTrans / runs);
	EXPECT_GT(sumRot / runs, 1.0 / 3.0);
	EXPECT_GT(sumTrans / runs, 1.0 / 3.0);
	EXPECT_LT(sumRot / runs, 2.0);
	EXPECT_LT(sumTrans / runs, 2.0);
}
