// Real photographs: calibd's whole calibration (its detector, then its solver)
// beside plain OpenCV (findChessboardCorners at full resolution, default flags,
// cornerSubPix 11x11, EPS|COUNT 30 0.001, calibrateCamera flags 0) on the same
// images, same 5-coefficient model. calibd's RMS must not be above OpenCV's:
// with its robust pass (the default: RMS over the corners it keeps) and without
// it (every corner of every view, as OpenCV counts).

#include <dirent.h>

#include <algorithm>
#include <cstdio>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "calibrator.h"
#include "detector.h"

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

struct Sets {
	cv::Size size;
	std::vector<ViewObservation> ours;
	std::vector<std::vector<cv::Point2f>> plain;
};

Sets detectBoth(const std::string &dir, const PatternSpec &pattern)
{
	Sets s;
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
		if (d.found)
			s.ours.push_back({ name, d.corners, {}, d.cornerCovariance });
		std::vector<cv::Point2f> c;
		if (cv::findChessboardCorners(grey, pattern.size(), c)) {
			cv::cornerSubPix(grey, c, cv::Size(11, 11), cv::Size(-1, -1),
					 cv::TermCriteria(cv::TermCriteria::EPS | cv::TermCriteria::COUNT, 30, 0.001));
			s.plain.push_back(c);
		}
	}
	return s;
}

double plainRms(const Sets &s, const PatternSpec &pattern)
{
	std::vector<cv::Point3f> board;
	for (const auto &p : pattern.boardPoints())
		board.emplace_back(static_cast<float>(p.x), static_cast<float>(p.y), 0.0f);
	const std::vector<std::vector<cv::Point3f>> objectPoints(s.plain.size(), board);
	cv::Mat K, D;
	std::vector<cv::Mat> rvecs, tvecs;
	return cv::calibrateCamera(objectPoints, s.plain, s.size, K, D, rvecs, tvecs);
}

double oursRms(const Sets &s, const PatternSpec &pattern, bool robust, int *dropped)
{
	CalibratorOptions options;
	if (!robust)
		options.outlierSigma = 0.0;
	CalibrationError error;
	const auto c = Calibrator(options).calibrate(pattern, s.size, s.ours, &error);
	EXPECT_TRUE(c) << error.message;
	*dropped = c ? c->outliersDropped : -1;
	return c ? c->rms : HUGE_VAL;
}

void compare(const char *set, const char *spec)
{
	std::string err;
	const auto pattern = PatternSpec::parse(spec, &err);
	ASSERT_TRUE(pattern) << err;
	const Sets s = detectBoth(std::string(CALIBD_TEST_DATA) + "/" + set, *pattern);
	ASSERT_GE(s.plain.size(), 3u);
	const double theirs = plainRms(s, *pattern);
	int droppedRobust = 0, droppedPlain = 0;
	const double robust = oursRms(s, *pattern, true, &droppedRobust);
	const double all = oursRms(s, *pattern, false, &droppedPlain);
	std::printf("%s: views calibd %zu / OpenCV %zu; RMS calibd %.4f px (robust, %d corners dropped), "
		    "%.4f px (every corner), plain OpenCV %.4f px\n",
		    set, s.ours.size(), s.plain.size(), robust, droppedRobust, all, theirs);
	EXPECT_GE(s.ours.size(), s.plain.size());
	EXPECT_EQ(droppedPlain, 0);
	EXPECT_LE(robust, theirs);
	EXPECT_LE(all, theirs);
}

} // namespace

TEST(RealSetsRms, OpenCvLeftNoWorseThanPlainOpenCv)
{
	compare("opencv-left", "chessboard:9x6:0.025");
}

TEST(RealSetsRms, GoProFisheyeNoWorseThanPlainOpenCv)
{
	compare("gopro-hero3plus-fisheye", "chessboard:15x9:0.026");
}
