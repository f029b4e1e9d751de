#include "aprilgrid.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include <opencv2/aruco.hpp>
#include <opencv2/imgproc.hpp>

#include "corner_integrity.h"
#include "marker_board.h"

namespace calibd {

std::vector<int> aprilgridTagCornerIds(const PatternSpec &pattern, int tag)
{
	const int cols = pattern.cols;
	const int bottomLeft = (tag / pattern.tagCols) * 2 * cols + (tag % pattern.tagCols) * 2;
	// Kalibr prints each tag turned by 180° from OpenCV's drawing of it:
	// OpenCV's first corner (its top-left) is the printed tag's bottom-right.
	// Kalibr's rows run up the print: the tag's top edge has the larger row.
	return { bottomLeft + 1, bottomLeft, bottomLeft + cols, bottomLeft + cols + 1 };
}

std::string AprilgridDetection::reason() const
{
	switch (failure) {
	case Failure::None:
		return "";
	case Failure::NotAprilgrid:
		return "not an AprilGrid pattern or not an 8-bit grey image";
	case Failure::NoTags:
		return "no AprilTag of the grid found";
	case Failure::TooFewCorners:
		return "too few AprilGrid corners (" + std::to_string(ids.size()) + " from " + std::to_string(tags) +
		       " tags)";
	case Failure::Misplaced:
		return std::to_string(misplacedTags) + " tags are not where their neighbours put them: does the "
		       "pattern (size, spacing) match the printed grid?";
	case Failure::Collinear:
		return "the AprilGrid corners found lie on one line";
	}
	return "unknown";
}

AprilgridDetector::AprilgridDetector(const PatternSpec &pattern, AprilgridOptions options)
	: pattern_(pattern), options_(options)
{
	options_.minCorners = std::clamp(options_.minCorners, 1, std::max(1, pattern.cornerCount()));
	if (pattern.isAprilgrid())
		dictionary_ = cv::aruco::getPredefinedDictionary(pattern.dictionaryId);
}

CharucoMarkers AprilgridDetector::findMarkers(const cv::Mat &grey) const
{
	CharucoMarkers out;
	if (!dictionary_ || grey.empty() || grey.type() != CV_8UC1)
		return out;
	cv::Mat search = grey;
	double scale = 1.0;
	if (options_.maxSearchWidth > 0 && grey.cols > options_.maxSearchWidth) {
		scale = static_cast<double>(options_.maxSearchWidth) / grey.cols;
		cv::resize(grey, search, cv::Size(), scale, scale, cv::INTER_AREA);
		scale = static_cast<double>(search.cols) / grey.cols;
	}
	auto params = cv::aruco::DetectorParameters::create();
	params->markerBorderBits = PatternSpec::kAprilgridBorderBits;
	// Adaptive thresholds of 3 and 13 px windows, not OpenCV's 3, 13 and 23: the
	// narrow window leaves a tag apart from the black squares it touches at its
	// corners, the 13 px one reads blurred, noisy tags; the 23 px window adds a
	// threshold and a contour pass that reads almost no tag the two miss.
	params->adaptiveThreshWinSizeMin = 3;
	params->adaptiveThreshWinSizeMax = 13;
	params->adaptiveThreshWinSizeStep = 10;
	// No candidate under 16 px a side on a 1280 px search (OpenCV's default
	// stops at 10): 1.6 px a bit is too few to read a tag, and the black
	// squares between the tags, a third of a tag across, are no longer
	// warped and decoded in vain when the tags are small.
	params->minMarkerPerimeterRate = 0.05;
	std::vector<std::vector<cv::Point2f>> corners;
	std::vector<int> ids;
	cv::aruco::detectMarkers(search, dictionary_, corners, ids, params);
	// Pixel centres: x_full + 0.5 = (x_small + 0.5) / scale.
	const float inv = static_cast<float>(1.0 / scale), shift = 0.5f * inv - 0.5f;
	for (size_t i = 0; i < ids.size(); ++i) {
		if (ids[i] < 0 || ids[i] >= pattern_.markerCount())
			continue;
		for (auto &p : corners[i])
			p = p * inv + cv::Point2f(shift, shift);
		out.ids.push_back(ids[i]);
		out.corners.push_back(std::move(corners[i]));
	}
	return out;
}

// Where the refinement of a corner starts (the tag detector's corner), the
// board's axes through it (px per tag, for the saddle fit) and the Chebyshev
// distance to the edge of the clean junction around it: the tag's border and
// the black square between the tags both reach min(border, spacing) from it.
struct AprilgridDetector::Start {
	int id = -1;
	cv::Point2f at;
	cv::Point2d dirP, dirQ;
	double clearance = 0.0;
};

std::vector<AprilgridDetector::Start> AprilgridDetector::starts(const CharucoMarkers &markers) const
{
	const double t = pattern_.tagSize;
	const auto half = static_cast<float>(0.5 * t);
	const auto clean = static_cast<float>(
		t * std::min(pattern_.tagSpacing, static_cast<double>(PatternSpec::kAprilgridBorderBits) /
							  (2 * PatternSpec::kAprilgridBorderBits + 6)));
	std::vector<Start> out;
	for (size_t i = 0; i < markers.ids.size(); ++i) {
		const std::vector<int> ids = aprilgridTagCornerIds(pattern_, markers.ids[i]);
		std::vector<cv::Point2f> obj;
		for (int k : ids) {
			const cv::Point3d b = pattern_.boardPoint(k);
			obj.emplace_back(static_cast<float>(b.x), static_cast<float>(b.y));
		}
		const cv::Matx33d H = cv::getPerspectiveTransform(obj, markers.corners[i]);
		for (size_t j = 0; j < 4; ++j) {
			const cv::Point3f c(obj[j].x, obj[j].y, 0.0f);
			Start s;
			s.id = ids[j];
			s.at = markers.corners[i][j];
			s.dirP = projectThrough(H, c + cv::Point3f(half, 0, 0)) - projectThrough(H, c - cv::Point3f(half, 0, 0));
			s.dirQ = projectThrough(H, c + cv::Point3f(0, half, 0)) - projectThrough(H, c - cv::Point3f(0, half, 0));
			std::vector<cv::Point2f> square;
			for (const cv::Point3f d : { cv::Point3f(-clean, -clean, 0), cv::Point3f(clean, -clean, 0),
						     cv::Point3f(clean, clean, 0), cv::Point3f(-clean, clean, 0) })
				square.emplace_back(projectThrough(H, c + d));
			s.clearance = chebyshevToOutline(s.at, square);
			if (std::isfinite(s.at.x) && std::isfinite(s.at.y) && std::isfinite(s.clearance))
				out.push_back(s);
		}
	}
	std::sort(out.begin(), out.end(), [](const Start &a, const Start &b) { return a.id < b.id; });
	return out;
}

void AprilgridDetector::refineCorners(const cv::Mat &grey, const std::vector<Start> &starts,
				      AprilgridDetection *out) const
{
	out->ids.clear();
	out->corners.clear();
	for (const Start &s : starts) {
		const int half = markerHalfWindowAt(s.at, s.clearance, grey.size());
		cv::Point2f p = s.at;
		if (options_.refine &&
		    (half == 0 || !refineMarkerCorner(grey, s.at, s.dirP, s.dirQ, half, options_.saddleFit, &p))) {
			++out->dropped;
			continue;
		}
		out->ids.push_back(s.id);
		out->corners.push_back(p);
	}
}

// The corners of each of the four regular grids (every other row and column of
// the corners) checked as a chessboard's are; those off their grid are dropped.
void AprilgridDetector::dropOffGrid(AprilgridDetection *out) const
{
	const int cols = pattern_.cols, tc = pattern_.tagCols, tr = pattern_.tagRows;
	std::vector<int> slot(static_cast<size_t>(pattern_.cornerCount()), -1);
	for (size_t i = 0; i < out->ids.size(); ++i)
		slot[out->ids[i]] = static_cast<int>(i);
	std::vector<bool> drop(out->ids.size(), false);
	for (int parity = 0; parity < 4; ++parity) {
		const int pp = parity % 2, qp = parity / 2;
		std::vector<cv::Point2f> grid(static_cast<size_t>(tc * tr));
		std::vector<bool> absent(grid.size(), true);
		for (int j = 0; j < tr; ++j)
			for (int i = 0; i < tc; ++i)
				if (const int s = slot[(2 * j + qp) * cols + 2 * i + pp]; s >= 0) {
					grid[j * tc + i] = out->corners[s];
					absent[j * tc + i] = false;
				}
		for (int g : offGridCorners(grid, tc, tr, options_.maxGridResidual, nullptr, &absent))
			drop[slot[(2 * (g / tc) + qp) * cols + 2 * (g % tc) + pp]] = true;
	}
	AprilgridDetection kept = *out;
	kept.ids.clear();
	kept.corners.clear();
	for (size_t i = 0; i < out->ids.size(); ++i) {
		if (drop[i]) {
			++kept.dropped;
			continue;
		}
		kept.ids.push_back(out->ids[i]);
		kept.corners.push_back(out->corners[i]);
	}
	*out = std::move(kept);
}

namespace {

// Tags seen twice (a stray tag of the same family beside the grid) are left
// out: which of them belongs to the grid is not known.
CharucoMarkers uniqueTags(const CharucoMarkers &markers)
{
	CharucoMarkers out;
	for (size_t i = 0; i < markers.ids.size(); ++i)
		if (std::count(markers.ids.begin(), markers.ids.end(), markers.ids[i]) == 1) {
			out.ids.push_back(markers.ids[i]);
			out.corners.push_back(markers.corners[i]);
		}
	return out;
}

} // namespace

AprilgridDetection AprilgridDetector::detect(const cv::Mat &grey) const
{
	return cornersFrom(grey, findMarkers(grey));
}

AprilgridDetection AprilgridDetector::cornersFrom(const cv::Mat &grey, const CharucoMarkers &found) const
{
	AprilgridDetection out;
	if (!dictionary_ || grey.empty() || grey.type() != CV_8UC1 || found.corners.size() != found.ids.size())
		return out;
	const CharucoMarkers markers = uniqueTags(found);
	out.tags = static_cast<int>(markers.ids.size());
	out.failure = AprilgridDetection::Failure::NoTags;
	if (markers.ids.empty())
		return out;

	std::vector<std::vector<cv::Point2f>> board;
	for (int id : markers.ids) {
		std::vector<cv::Point2f> obj;
		for (int k : aprilgridTagCornerIds(pattern_, id)) {
			const cv::Point3d b = pattern_.boardPoint(k);
			obj.emplace_back(static_cast<float>(b.x), static_cast<float>(b.y));
		}
		board.push_back(std::move(obj));
	}
	out.misplacedTags = misplacedMarkers(board, markers.corners, (1.0 + pattern_.tagSpacing) * pattern_.tagSize,
					     pattern_.tagSize);
	if (out.misplacedTags > 0) {
		out.failure = AprilgridDetection::Failure::Misplaced;
		return out;
	}
	refineCorners(grey, starts(markers), &out);
	if (options_.refine)
		dropOffGrid(&out);
	if (static_cast<int>(out.ids.size()) < options_.minCorners) {
		out.failure = AprilgridDetection::Failure::TooFewCorners;
		return out;
	}
	if (pattern_.cornersCollinear(out.ids)) {
		out.failure = AprilgridDetection::Failure::Collinear;
		return out;
	}
	out.failure = AprilgridDetection::Failure::None;
	return out;
}

} // namespace calibd
