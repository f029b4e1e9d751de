#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <opencv2/core/types.hpp>

namespace calibd {

// The result of looking for the board in one frame. Not finding it is a normal
// result (found == false, failure says why), not an error.
struct Detection {
	// OffGrid: a refined corner stayed off the grid its neighbours predict (it
	// jumped to the next saddle or slid along an edge) and could not be refined again.
	enum class Failure { None, NoBoard, Partial, Timeout, OffGrid };

	bool found = false;
	Failure failure = Failure::NoBoard;
	std::vector<cv::Point2f> corners; // board order, k = q*cols + p; empty unless found
	// The board point index of each corner, ascending (a ChArUco view may hold
	// any subset of the corners); empty: all of them in board order (a chessboard).
	std::vector<int> ids;
	// Each corner's covariance, px^2 (xx, xy, yy), from the saddle fit that
	// placed it (DetectorOptions::refitSaddles; SaddleFit in corner_refine.h);
	// zeros for a corner no fit placed; empty without the refit. The solver
	// weighs each corner by it (ViewObservation::cornerCovariance).
	std::vector<cv::Vec3f> cornerCovariance;
	cv::Size imageSize;
	double sharpness = 0.0;   // mean gradient measure at the corners (see Detector)
	double cornerSpacing = 0.0; // median distance between neighbouring corners, px
	double timeMs = 0.0;
	// Found by following the board from the frames before (BoardTracker), not
	// by a search: refined and checked as a search's corners are.
	bool tracked = false;

	uint64_t sequence = 0;
	int64_t timestampNs = 0;
	std::string frameName;
};

const char *detectionFailureName(Detection::Failure f);

} // namespace calibd
