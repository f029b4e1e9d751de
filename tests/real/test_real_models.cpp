// The lens models on a real wide-angle set: calibd's three models beside plain
// OpenCV's three (cv::calibrateCamera with flags 0 and CALIB_RATIONAL_MODEL,
// cv::fisheye::calibrate with RECOMPUTE_EXTRINSIC) on the same images,
// cross-validated: fit on the even images, score the odd ones (their poses
// re-solved under the fitted intrinsics) and back. Each fit is scored on
// both detectors' corners of the held-out images, so the model is judged and
// not only the detector.

#include <dirent.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <map>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "calibrator.h"
#include "cross_validation.h"
#include "detector.h"
#include "model_selection.h"

using namespace calibd;

namespace {

std::vector<std::string> imagesIn(const std::string &dir)
{
	std::vector<std::string> names;
	if (DIR *d = opendir(dir.c_str())) {
		while (dirent *e = readdir(d)) {
			std::string n = e->d_name, lower = n;
			std::transform(lower.begin(), lower.end(), lower.begin(), ::tolower);
			if (lower.size() > 4 && (lower.ends_with(".jpg") || lower.ends_with(".png")))
				names.push_back(n);
		}
		closedir(d);
	}
	std::sort(names.begin(), names.end());
	return names;
}

// The images both detectors found, in name order: calibd's and plain OpenCV's corners.
struct Corners {
	cv::Size size;
	std::vector<ViewObservation> ours, plain;
};

Corners detectBoth(const std::string &dir, const PatternSpec &pattern)
{
	Corners s;
	DetectorOptions options;
	options.timeBudgetMs = 10000.0; // stills, as the pipeline runs them
	options.exhaustive = true;
	const Detector det(pattern, options);
	for (const std::string &name : imagesIn(dir)) {
		const cv::Mat grey = cv::imread(dir + "/" + name, cv::IMREAD_GRAYSCALE);
		if (grey.empty())
			continue;
		s.size = grey.size();
		const Detection d = det.detect(grey);
		std::vector<cv::Point2f> c;
		if (!d.found || !cv::findChessboardCorners(grey, pattern.size(), c))
			continue;
		cv::cornerSubPix(grey, c, cv::Size(11, 11), cv::Size(-1, -1),
				 cv::TermCriteria(cv::TermCriteria::EPS | cv::TermCriteria::COUNT, 30, 0.001));
		// OpenCV may start from the other end of the board.
		if (cv::norm(c.front() - d.corners.front()) > cv::norm(c.back() - d.corners.front()))
			std::reverse(c.begin(), c.end());
		s.ours.push_back({ name, d.corners, {}, d.cornerCovariance }); // as the pipeline keeps them
		s.plain.push_back({ name, c });
	}
	return s;
}

std::vector<ViewObservation> half(const std::vector<ViewObservation> &v, int parity)
{
	std::vector<ViewObservation> out;
	for (size_t i = 0; i < v.size(); ++i)
		if (static_cast<int>(i % 2) == parity)
			out.push_back(v[i]);
	return out;
}

std::optional<CameraModel> fitCalibd(LensKind kind, const PatternSpec &pattern, cv::Size size,
				     const std::vector<ViewObservation> &views)
{
	CalibratorOptions o;
	o.lens = kind;
	CalibrationError err;
	const auto c = Calibrator(o).calibrate(pattern, size, views, &err);
	EXPECT_TRUE(c) << lensKindName(kind) << ": " << err.message;
	if (!c)
		return std::nullopt;
	return c->model;
}

std::optional<CameraModel> fitOpenCv(LensKind kind, const PatternSpec &pattern, cv::Size size,
				     const std::vector<ViewObservation> &views)
{
	const std::vector<cv::Point3d> b = pattern.boardPoints();
	try {
		if (kind == LensKind::Fisheye) {
			std::vector<std::vector<cv::Point3d>> obj(views.size(), b);
			std::vector<std::vector<cv::Point2d>> img;
			for (const auto &v : views)
				img.emplace_back(v.imagePoints.begin(), v.imagePoints.end());
			cv::Matx33d K;
			cv::Vec4d D;
			std::vector<cv::Vec3d> r, t;
			cv::fisheye::calibrate(obj, img, size, K, D, r, t,
					       cv::fisheye::CALIB_RECOMPUTE_EXTRINSIC | cv::fisheye::CALIB_FIX_SKEW);
			return CameraModel::fromOpenCv(kind, K, { D[0], D[1], D[2], D[3] }, size);
		}
		std::vector<std::vector<cv::Point3f>> obj(views.size(), std::vector<cv::Point3f>(b.begin(), b.end()));
		std::vector<std::vector<cv::Point2f>> img;
		for (const auto &v : views)
			img.push_back(v.imagePoints);
		cv::Mat K, D;
		std::vector<cv::Mat> r, t;
		cv::calibrateCamera(obj, img, size, K, D, r, t, kind == LensKind::OpenCv8 ? cv::CALIB_RATIONAL_MODEL : 0);
		return CameraModel::fromOpenCv(kind, cv::Matx33d(K),
					       std::vector<double>(D.begin<double>(), D.end<double>()), size);
	} catch (const cv::Exception &e) {
		ADD_FAILURE() << "OpenCV " << lensKindName(kind) << ": " << e.what();
		return std::nullopt;
	}
}

struct Row {
	double onOurs = NAN, onPlain = NAN; // held-out RMS, px
};

// Fit on one half with `fit`'s corners, score the other half on both corner
// sets; the two folds' squared errors pooled.
template<typename FitFn>
Row crossValidated(const Corners &s, const PatternSpec &pattern, LensKind kind, bool fitOnOurs, FitFn fit)
{
	double sumOurs = 0.0, sumPlain = 0.0;
	for (int parity : { 0, 1 }) {
		const auto model = fit(kind, pattern, s.size, half(fitOnOurs ? s.ours : s.plain, parity));
		if (!model)
			return {};
		const double a = heldOutRms(*model, pattern, half(s.ours, 1 - parity));
		const double b = heldOutRms(*model, pattern, half(s.plain, 1 - parity));
		if (a < 0.0 || b < 0.0)
			return {};
		sumOurs += a * a;
		sumPlain += b * b;
	}
	return { std::sqrt(sumOurs / 2.0), std::sqrt(sumPlain / 2.0) };
}

} // namespace

TEST(RealModels, GoProHeldOutErrorBesidePlainOpenCv)
{
	std::string err;
	const auto pattern = PatternSpec::parse("chessboard:15x9:0.026", &err);
	ASSERT_TRUE(pattern) << err;
	const Corners s = detectBoth(std::string(CALIBD_TEST_DATA) + "/gopro-hero3plus-fisheye", *pattern);
	ASSERT_GE(s.ours.size(), 16u);
	std::map<LensKind, Row> ours, theirs;
	std::printf("gopro-hero3plus-fisheye, %zu images found by both detectors; held-out RMS (px), scored on\n"
		    "  %-10s %14s %14s   %14s %14s\n",
		    s.ours.size(), "model", "calibd:ours", "calibd:plain", "OpenCV:ours", "OpenCV:plain");
	for (LensKind kind : { LensKind::OpenCv5, LensKind::OpenCv8, LensKind::Fisheye }) {
		ours[kind] = crossValidated(s, *pattern, kind, true, fitCalibd);
		theirs[kind] = crossValidated(s, *pattern, kind, false, fitOpenCv);
		std::printf("  %-10s %14.4f %14.4f   %14.4f %14.4f\n", lensKindName(kind), ours[kind].onOurs,
			    ours[kind].onPlain, theirs[kind].onOurs, theirs[kind].onPlain);
	}
	// model: auto on calibd's corners: its choice is no worse than the best of
	// OpenCV's three on the same images and corners.
	const auto t0 = std::chrono::steady_clock::now();
	const ModelSelection auto_ = selectLensModel({}, *pattern, s.size, s.ours);
	const auto t1 = std::chrono::steady_clock::now();
	CalibratorOptions chosenOptions;
	chosenOptions.lens = auto_.chosen;
	CalibrationError calErr;
	const auto one = Calibrator(chosenOptions).calibrate(*pattern, s.size, s.ours, &calErr);
	const auto t2 = std::chrono::steady_clock::now();
	ASSERT_TRUE(one) << calErr.message;
	std::printf("  model auto: the candidates took %.0f ms, one solve of the chosen model on every view %.0f ms\n",
		    std::chrono::duration<double, std::milli>(t1 - t0).count(),
		    std::chrono::duration<double, std::milli>(t2 - t1).count());
	ASSERT_TRUE(auto_.ran) << auto_.reason;
	std::printf("  model auto: %s\n", auto_.reason.c_str());
	double bestTheirsOnOurs = HUGE_VAL;
	for (const auto &[kind, row] : theirs)
		bestTheirsOnOurs = std::min(bestTheirsOnOurs, row.onOurs);
	EXPECT_LE(ours[auto_.chosen].onOurs, bestTheirsOnOurs);
	EXPECT_NE(auto_.chosen, LensKind::OpenCv5);
	// The wide lens is no Brown-Conrady lens: both wider models beat opencv5.
	for (LensKind kind : { LensKind::OpenCv8, LensKind::Fisheye })
		EXPECT_LT(ours[kind].onPlain, 0.8 * ours[LensKind::OpenCv5].onPlain) << lensKindName(kind);
	// calibd's best model is no worse than the best of OpenCV's three, scored
	// on either detector's corners of the held-out images.
	for (bool onPlain : { false, true }) {
		double bestOurs = HUGE_VAL, bestTheirs = HUGE_VAL;
		for (const auto &[kind, row] : ours)
			bestOurs = std::min(bestOurs, onPlain ? row.onPlain : row.onOurs);
		for (const auto &[kind, row] : theirs)
			bestTheirs = std::min(bestTheirs, onPlain ? row.onPlain : row.onOurs);
		EXPECT_LE(bestOurs, bestTheirs) << (onPlain ? "scored on OpenCV's corners" : "scored on calibd's corners");
	}
}
