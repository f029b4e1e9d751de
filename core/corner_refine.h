#pragma once

#include <vector>

#include <opencv2/core/mat.hpp>

namespace calibd {

struct CornerRefineOptions {
	// Half-window as a fraction of the distance from a corner to its nearest
	// neighbouring corner, clamped to [minHalfWindow, maxHalfWindow] px. A window
	// that reaches the next corner drags corners towards it; the window is
	// square, so on a board turned 45° its corners reach sqrt(2) x the
	// half-window: 0.35 keeps them off the neighbours.
	double halfWindowFraction = 0.35;
	int minHalfWindow = 2;
	int maxHalfWindow = 11;
	// After cornerSubPix, fit a model of the blurred X junction (see fitSaddle).
	bool saddleFit = true;
	// The saddle fit's half-window is at most this (px). Larger is a little
	// more accurate on renders (640x480, blur 0.6, noise 2: 0.0245 px RMS at 4,
	// 0.0198 at 6, 0.0165 at 8, 0.0148 at 11) and slower (the cost grows with
	// the window's area).
	int saddleMaxHalfWindow = 6;
};

// Half-window of each corner: the fraction of its nearest-neighbour distance,
// clamped, then shrunk so the window (and the pixel ring cornerSubPix reads
// around it) lies inside the image. 0 for a corner whose window cannot fit
// even at minHalfWindow.
std::vector<int> fitHalfWindows(const std::vector<cv::Point2f> &corners, int cols, int rows, cv::Size image,
				const CornerRefineOptions &options);

// Refines the corners marked in `which` (all when empty) whose half-window is
// >= 1, at full resolution: cornerSubPix (EPS|COUNT 30 0.001), corners sharing
// a window size together, then fitSaddle when enabled. A corner whose result
// leaves its window keeps its estimate. `start` (optional) receives the
// estimates the refinement started from.
void refineCorners(const cv::Mat &grey, int cols, int rows, const std::vector<int> &halfWindows,
		   const CornerRefineOptions &options, std::vector<cv::Point2f> *corners,
		   const std::vector<bool> &which = {});

// Least-squares fit of a blurred X junction to the (2h+1)^2 pixels around
// *corner:  I(x, y) = m + a tanh(d1 / s) tanh(d2 / s),  d1 and d2 the signed
// distances of (x, y) from the two edges through the corner (directions
// theta1, theta2, started from the grid directions dirP and dirQ), s the blur.
// Levenberg-Marquardt on the 7 parameters (corner x y, theta1 theta2, s, m, a).
// Returns false (and leaves *corner) when the fit does not converge, leaves the
// window, or the model does not fit (no contrast, edges nearly parallel).
bool fitSaddle(const cv::Mat &grey, int halfWindow, cv::Point2d dirP, cv::Point2d dirQ, cv::Point2f *corner);

} // namespace calibd
