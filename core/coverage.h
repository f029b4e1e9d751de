#pragma once

#include <array>
#include <optional>
#include <string>
#include <vector>

#include <opencv2/core/types.hpp>

#include "calibration.h"
#include "pattern.h"

namespace calibd {

// ROS camera_calibration's description of a view: the board's mean position
// (x, y), its apparent size and its skew, each normalized to [0, 1] the way
// calibrator.py's get_parameters() does it (from the four outside corners).
struct RosParams {
	double x = 0.0;
	double y = 0.0;
	double size = 0.0;
	double skew = 0.0;

	std::array<double, 4> values() const { return { x, y, size, skew }; }
	// The L1 distance ROS compares against its 0.2 threshold.
	double distance(const RosParams &o) const;
};

// nullopt when the corner count does not match the pattern or the board is
// degenerate. A partial view (ids as in Detection::ids) is described by the
// part of the board it holds: the smallest rectangle of the grid around its
// corners, mapped by their homography.
std::optional<RosParams> rosParams(const PatternSpec &pattern, const std::vector<cv::Point2f> &corners,
				   cv::Size imageSize, const std::vector<int> &ids = {});

// Tilt of the board relative to the image plane, degrees: the camera's optical
// axis expressed in the board frame, as angles about the board's x axis
// (positive: bottom edge away from the camera) and y axis (positive: left edge
// away). A fronto-parallel board is (0, 0).
struct Tilt {
	double aboutX = 0.0;
	double aboutY = 0.0;
};
Tilt boardTilt(const RtCamBoard &pose);

struct CoverageOptions {
	// Occupancy grid over the image (cells counting accepted corners).
	int gridCols = 8;
	int gridRows = 6;
	// ROS's target ranges for the progress bars of x, y, size and skew (the
	// spread, max - min, of each over the kept views that fills a bar).
	std::array<double, 4> rosRanges{ 0.7, 0.7, 0.4, 0.5 };

	bool isValid(std::string *error) const;
};

// What the kept views cover, for people (status, calibctl's bars) and for the
// gate's novelty test before there is an estimate.
class Coverage {
public:
	Coverage(const PatternSpec &pattern, cv::Size imageSize, CoverageOptions options = {});

	// Adds one view's corners (`ids` as in Detection::ids); `pose` (when known) records its tilt.
	void add(const std::vector<cv::Point2f> &corners, const RtCamBoard *pose = nullptr,
		 const std::vector<int> &ids = {});

	int views() const { return views_; }
	// Grid cells the corners fall in that no view has reached yet.
	int newCells(const std::vector<cv::Point2f> &corners) const;
	int cellOf(const cv::Point2f &p) const; // -1 outside the image
	const std::vector<int> &cells() const { return cells_; }
	int occupiedCells() const;
	// True when each of the four corner cells of the grid holds corners.
	bool imageCornersCovered() const;
	// Names of the corner cells that have none ("top-left", ...).
	std::vector<std::string> missingImageCorners() const;

	// ROS's bars, each in [0, 1]: x, y, size, skew.
	std::array<double, 4> progress() const;
	bool rosComplete() const;

	// Range of tilts seen (views with a pose only). False when none.
	bool tiltRange(Tilt *min, Tilt *max) const;

	const CoverageOptions &options() const { return options_; }
	cv::Size imageSize() const { return imageSize_; }

private:
	PatternSpec pattern_;
	cv::Size imageSize_;
	CoverageOptions options_;
	int views_ = 0;
	std::vector<int> cells_;
	std::vector<RosParams> ros_;
	std::vector<Tilt> tilts_;
};

} // namespace calibd
