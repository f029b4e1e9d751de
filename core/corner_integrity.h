#pragma once

#include <vector>

#include <opencv2/core/mat.hpp>
#include <opencv2/core/types.hpp>

#include "corner_refine.h"

namespace calibd {

// Where the grid says a chessboard corner should be. Each corner is predicted
// from its neighbours: a quadratic of the grid offsets fitted to the other
// corners of the 5x5 block of the grid around it (the corner itself left out),
// which follows perspective and the local bend of strong distortion, so true
// corners lie close to their prediction under every lens (DESIGN.md, "Threads",
// has how close).
struct GridPrediction {
	bool ok = false;          // enough neighbours (at least 6) in general position
	cv::Point2d position;     // predicted corner, px
	double spacing = 0.0;     // local corner spacing at the prediction: the shorter grid step, px
};

// Predicts corner k (row-major, k = q*cols + p) from its neighbours, leaving out
// those marked in `excluded` (may be empty).
GridPrediction predictCorner(const std::vector<cv::Point2f> &corners, int cols, int rows, int k,
			     const std::vector<bool> &excluded);

// Distance of each corner from its prediction, in units of the local spacing
// (-1 where it cannot be predicted).
std::vector<double> gridResiduals(const std::vector<cv::Point2f> &corners, int cols, int rows);

// The corners off the grid: those farther than maxResidual x the local spacing
// from their prediction. Found worst first, each one left out of the
// predictions of the others once found (a corner that jumped to the next saddle
// would otherwise pull its neighbours' predictions after it). `predictions`
// (optional) receives the prediction of every corner from the corners that are
// not off the grid. Corners marked in `absent` (a partial ChArUco view's
// missing ones; optional) are neither checked nor used.
std::vector<int> offGridCorners(const std::vector<cv::Point2f> &corners, int cols, int rows, double maxResidual,
				std::vector<GridPrediction> *predictions = nullptr,
				const std::vector<bool> *absent = nullptr);

struct GridCheckOptions {
	// A corner farther than this x the local spacing from its prediction is
	// off the grid: above what true corners show, below a corner on the next
	// saddle (1 off) or one slid along an edge.
	double maxResidual = 0.15;
	// A corner that moved farther than this x the local spacing from the
	// search's estimate is checked again too, wherever it landed.
	double maxShiftFraction = 0.25;
	// Window of the second refinement, x the local spacing (its corners reach
	// sqrt(2) x this: well short of the next saddle from a prediction within
	// maxResidual).
	double recheckWindowFraction = 0.25;
};

struct GridCheck {
	bool ok = true;
	std::vector<int> rerefined; // corners refined again from their prediction
	int offGrid = -1;           // when !ok: a corner that stayed off the grid
	double residual = 0.0;      // its residual, x the local spacing
};

// Checks refined corners against the grid and against the estimates they were
// refined from. Each suspect corner (off the grid, or moved too far) restarts
// from its prediction with a window that cannot reach the next saddle (and fits
// in the image) and is refined again; the result is checked once more. !ok when
// a corner cannot be predicted, its window cannot fit, or it stays off the grid.
GridCheck enforceGrid(const cv::Mat &grey, int cols, int rows, const std::vector<cv::Point2f> &estimates,
		      const CornerRefineOptions &refine, const GridCheckOptions &check,
		      std::vector<int> *halfWindows, std::vector<cv::Point2f> *corners);

} // namespace calibd
