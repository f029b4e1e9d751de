// Real photographs: calibd's detector beside plain OpenCV (findChessboardCorners
// at full resolution, default flags, cornerSubPix 11x11, EPS|COUNT 30 0.001) on
// the bundled real sets. calibd must find at least every board OpenCV finds, and
// no accepted corner may lie more than 1 px from OpenCV's on the same image (same
// order after canonicalisation) unless OpenCV's is shown to be the wrong one.
// The judge is independent of both refinements: a chessboard corner is a centre
// of point symmetry of the image (the squares at +d and -d from it have one
// colour), so of two candidates the one about which the image is more
// symmetric, over a disc of 0.4 x the local spacing, is the corner. OpenCV's is
// wrong when its asymmetry is clearly larger (by a fifth) than calibd's.

#include <dirent.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "corner_integrity.h"
#include "detector.h"

using namespace calibd;

namespace {

std::vector<std::string> imagesIn(const std::string &dir)
{
	std::vector<std::string> names;
	if (DIR *d = opendir(dir.c_str())) {
		while (dirent *e = readdir(d)) {
			std::string n = e->d_name;
			std::string lower = n;
			std::transform(lower.begin(), lower.end(), lower.begin(), ::tolower);
			if (lower.size() > 4 && (lower.substr(lower.size() - 4) == ".jpg" ||
						 lower.substr(lower.size() - 4) == ".png"))
				names.push_back(n);
		}
		closedir(d);
	}
	std::sort(names.begin(), names.end());
	return names;
}

// Plain OpenCV, as users run it.
bool plainOpenCv(const cv::Mat &grey, cv::Size pattern, std::vector<cv::Point2f> *corners)
{
	if (!cv::findChessboardCorners(grey, pattern, *corners))
		return false;
	cv::cornerSubPix(grey, *corners, cv::Size(11, 11), cv::Size(-1, -1),
			 cv::TermCriteria(cv::TermCriteria::EPS | cv::TermCriteria::COUNT, 30, 0.001));
	return true;
}

// OpenCV's corners in calibd's canonical order: of the four orderings of the
// grid, the one closest to calibd's corners.
std::vector<cv::Point2f> matchOrder(const std::vector<cv::Point2f> &theirs, const std::vector<cv::Point2f> &ours,
				    int cols, int rows)
{
	std::vector<cv::Point2f> best;
	double bestSum = HUGE_VAL;
	for (int flip = 0; flip < 4; ++flip) {
		std::vector<cv::Point2f> c(theirs.size());
		for (int q = 0; q < rows; ++q)
			for (int p = 0; p < cols; ++p) {
				const int pp = (flip & 1) ? cols - 1 - p : p, qq = (flip & 2) ? rows - 1 - q : q;
				c[q * cols + p] = theirs[qq * cols + pp];
			}
		double sum = 0.0;
		for (size_t k = 0; k < c.size(); ++k)
			sum += cv::norm(c[k] - ours[k]);
		if (sum < bestSum) {
			bestSum = sum;
			best = c;
		}
	}
	return best;
}

double sampleBilinear(const cv::Mat &g, double x, double y)
{
	const int x0 = static_cast<int>(std::floor(x)), y0 = static_cast<int>(std::floor(y));
	if (x0 < 0 || y0 < 0 || x0 + 1 >= g.cols || y0 + 1 >= g.rows)
		return -1.0;
	const double fx = x - x0, fy = y - y0;
	return (1 - fx) * (1 - fy) * g.at<uint8_t>(y0, x0) + fx * (1 - fy) * g.at<uint8_t>(y0, x0 + 1) +
	       (1 - fx) * fy * g.at<uint8_t>(y0 + 1, x0) + fx * fy * g.at<uint8_t>(y0 + 1, x0 + 1);
}

// Mean squared difference I(c + d) - I(c - d) over a disc of radius r.
double asymmetry(const cv::Mat &g, cv::Point2d c, double r)
{
	double sum = 0.0;
	int n = 0;
	const int R = static_cast<int>(std::ceil(r));
	for (int dy = -R; dy <= R; ++dy)
		for (int dx = 0; dx <= R; ++dx) {
			if ((dx == 0 && dy <= 0) || dx * dx + dy * dy > r * r)
				continue;
			const double a = sampleBilinear(g, c.x + dx, c.y + dy), b = sampleBilinear(g, c.x - dx, c.y - dy);
			if (a < 0.0 || b < 0.0)
				continue;
			sum += (a - b) * (a - b);
			++n;
		}
	return n ? sum / n : HUGE_VAL;
}

struct SetResult {
	int images = 0, ours = 0, plain = 0, both = 0;
	std::map<std::string, int> failures;
};

SetResult compareOnSet(const std::string &dir, const PatternSpec &pattern)
{
	SetResult r;
	DetectorOptions options;
	options.timeBudgetMs = 10000.0; // stills, as the pipeline runs them
	options.exhaustive = true;
	const Detector det(pattern, options);
	const int cols = pattern.cols, rows = pattern.rows;
	std::printf("%-16s %5s %5s %-16s %9s %s\n", "image", "ours", "plain", "our reason", "max dist", "note");
	for (const std::string &name : imagesIn(dir)) {
		const cv::Mat grey = cv::imread(dir + "/" + name, cv::IMREAD_GRAYSCALE);
		if (grey.empty()) {
			ADD_FAILURE() << "cannot read " << name;
			continue;
		}
		++r.images;
		const Detection d = det.detect(grey);
		std::vector<cv::Point2f> theirs;
		const bool plain = plainOpenCv(grey, pattern.size(), &theirs);
		r.ours += d.found;
		r.plain += plain;
		++r.failures[detectionFailureName(d.failure)];
		double maxDist = -1.0;
		std::string note;
		if (d.found && plain) {
			++r.both;
			theirs = matchOrder(theirs, d.corners, cols, rows);
			std::vector<GridPrediction> grid;
			offGridCorners(d.corners, cols, rows, 1.0, &grid);
			int wrong = 0;
			for (size_t k = 0; k < theirs.size(); ++k) {
				const double dist = cv::norm(theirs[k] - d.corners[k]);
				maxDist = std::max(maxDist, dist);
				if (dist <= 1.0)
					continue;
				const double r = 0.4 * (grid[k].ok ? grid[k].spacing : d.cornerSpacing);
				const double aOurs = asymmetry(grey, d.corners[k], r), aTheirs = asymmetry(grey, theirs[k], r);
				const bool theirsWrong = aTheirs > 1.2 * aOurs;
				wrong += theirsWrong;
				if (!theirsWrong) {
					char buf[128];
					std::snprintf(buf, sizeof buf, " k=%zu %.1f px (asymmetry ours %.0f, plain %.0f)", k, dist,
						      aOurs, aTheirs);
					note += buf;
				}
				EXPECT_TRUE(theirsWrong) << name << ": corner " << k << " is " << dist
							 << " px from OpenCV's, and OpenCV's is not shown wrong";
			}
			if (wrong)
				note += " " + std::to_string(wrong) + " corners >1 px off where OpenCV's is the wrong one";
		}
		std::printf("%-16s %5s %5s %-16s %9.3f%s\n", name.c_str(), d.found ? "yes" : "-", plain ? "yes" : "-",
			    detectionFailureName(d.failure), maxDist, note.c_str());
		if (plain && !d.found)
			ADD_FAILURE() << name << ": plain OpenCV finds the board, calibd does not ("
				      << detectionFailureName(d.failure) << ")";
	}
	std::printf("%d images: calibd %d, plain OpenCV %d, both %d; calibd's reasons:", r.images, r.ours, r.plain,
		    r.both);
	for (const auto &[reason, n] : r.failures)
		std::printf(" %s %d", reason.c_str(), n);
	std::printf("\n");
	return r;
}

PatternSpec patternOf(const char *spec)
{
	std::string err;
	const auto p = PatternSpec::parse(spec, &err);
	EXPECT_TRUE(p) << err;
	return p ? *p : PatternSpec{};
}

} // namespace

TEST(RealSets, OpenCvLeftFindsEveryBoardOpenCvFinds)
{
	const SetResult r = compareOnSet(std::string(CALIBD_TEST_DATA) + "/opencv-left", patternOf("chessboard:9x6:0.025"));
	ASSERT_EQ(r.images, 13);
	EXPECT_GE(r.ours, r.plain);
	EXPECT_EQ(r.ours, 13);
}

TEST(RealSets, GoProFisheyeFindsEveryBoardOpenCvFinds)
{
	const SetResult r = compareOnSet(std::string(CALIBD_TEST_DATA) + "/gopro-hero3plus-fisheye",
					 patternOf("chessboard:15x9:0.026"));
	ASSERT_EQ(r.images, 24);
	EXPECT_GE(r.plain, 22) << "plain OpenCV 4.6 finds 22 of the 24 (SOURCE.md)";
	EXPECT_GE(r.ours, r.plain);
}
