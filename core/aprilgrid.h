#pragma once

#include <string>
#include <vector>

#include <opencv2/core/mat.hpp>
#include <opencv2/core/types.hpp>

#include "charuco.h"
#include "pattern.h"

namespace cv::aruco {
class Dictionary;
}

namespace calibd {

struct AprilgridOptions {
	// Fewest corners a view must give; clipped to the grid's corner count.
	int minCorners = 12;
	// Tags are searched on a copy downscaled to at most this width (bounded
	// time on large frames); corners are then refined at full resolution. 0 =
	// never downscale. A tag is 10 bits across: OpenCV's detector needs about 5
	// px a bit, so the Detector passes twice its own (DetectorOptions::maxSearchWidth).
	int maxSearchWidth = 1280;
	// Refine each corner on the image (cornerSubPix, then the saddle fit of
	// corner_refine.h); off only to see the tag detector's corners themselves.
	bool refine = true;
	bool saddleFit = true;
	// The chessboard's integrity check (corner_integrity.h) on each of the four
	// regular grids the corners form (a tag's bottom-left corners, its
	// bottom-right ones, ...): a corner farther than maxGridResidual x the grid's
	// local spacing from where its neighbours put it is dropped.
	double maxGridResidual = 0.15;
};

struct AprilgridDetection {
	enum class Failure { None, NotAprilgrid, NoTags, TooFewCorners, Collinear, Misplaced };

	Failure failure = Failure::NotAprilgrid;
	int tags = 0;                      // tags of the grid found (distinct ids)
	int misplacedTags = 0;             // tags not where their neighbours put them (wrong size or decode)
	std::vector<int> ids;              // corner ids = board point indices (Kalibr's), ascending
	std::vector<cv::Point2f> corners;  // pixel-centre convention, as every calibd corner
	int dropped = 0;                   // corners off the grid or not refined, left out

	bool ok() const { return failure == Failure::None; }
	std::string reason() const;        // "" when ok
};

// The corner ids of tag `tag`'s four corners in OpenCV's marker order (its
// top-left, top-right, bottom-right, bottom-left of the tag as OpenCV draws
// it). Kalibr prints tags turned by 180° from that (and so does drawBoard):
// OpenCV's top-left corner is the printed tag's bottom-right.
std::vector<int> aprilgridTagCornerIds(const PatternSpec &pattern, int tag);

// Finds the corners of one AprilGrid in grey images: OpenCV's marker detector
// with the grid's AprilTag dictionary and Kalibr's two-bit tag border, then
// each tag corner (where it touches the black square between the tags, an X
// junction like a chessboard's) refined at full resolution in a window that
// stays inside the clean junction (the tag's border, the square). detect() is
// const and may run on several threads.
class AprilgridDetector {
public:
	explicit AprilgridDetector(const PatternSpec &pattern, AprilgridOptions options = {});

	// findMarkers(), then cornersFrom().
	AprilgridDetection detect(const cv::Mat &grey) const;
	// The tag search (downscaled to maxSearchWidth), corners in full-resolution
	// pixels: most of the time a detection takes, and what a bounded search runs
	// under its deadline. Tags whose id is not on the grid are left out.
	CharucoMarkers findMarkers(const cv::Mat &grey) const;
	// The corners of the tags found in `grey`, refined on it.
	AprilgridDetection cornersFrom(const cv::Mat &grey, const CharucoMarkers &markers) const;

	const PatternSpec &pattern() const { return pattern_; }

private:
	struct Start;

	std::vector<Start> starts(const CharucoMarkers &markers) const;
	void refineCorners(const cv::Mat &grey, const std::vector<Start> &starts, AprilgridDetection *out) const;
	void dropOffGrid(AprilgridDetection *out) const;

	PatternSpec pattern_;
	AprilgridOptions options_;
	cv::Ptr<cv::aruco::Dictionary> dictionary_;
};

} // namespace calibd
