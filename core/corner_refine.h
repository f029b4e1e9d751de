#pragma once

#include <vector>

#include <opencv2/core/mat.hpp>
#include <opencv2/core/matx.hpp>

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
	// The saddle's edges bend as the grid lines through the corner do (their
	// neighbours tell): a lens bends straight edges, and straight ones fitted
	// to them put the corner on their concave side. Rendered fisheye (640x480,
	// fx 260): radial bias -0.019 px half way out with straight edges, -0.001
	// with bent ones.
	bool bentEdges = true;
};

// Each edge of a saddle is the curve l + bend u^2 = 0 (u along the edge, l
// across it, in px, from the corner): 0 for straight edges.
struct SaddleBends {
	double edge1 = 0.0; // the edge along dirP
	double edge2 = 0.0; // the edge along dirQ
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

// The saddle fit (with bent edges) once more on every corner with a
// half-window >= 2, from the corners as they are, their grid directions and
// edge bends from those corners: once the grid is checked they are better
// than the cornerSubPix results the first fit took them from, which at a
// fisheye's rim can be a pixel off (and a corner's bend comes from its
// neighbours; here from up to four on one side, see gridLineBend). A corner
// whose fit fails is fitted from `fallback` (optional:
// its grid prediction, say), and keeps its position when that fails too; a
// result farther than its half-window from where its fit started is not
// taken. Returns the corners the fit moved.
// With `covariance`, each corner's covariance from the fit that placed it
// (SaddleFit::covariance; zeros where no fit did).
std::vector<bool> refitSaddles(const cv::Mat &grey, int cols, int rows, const std::vector<int> &halfWindows,
				const CornerRefineOptions &options, std::vector<cv::Point2f> *corners,
				const std::vector<cv::Point2f> *fallback = nullptr,
				std::vector<cv::Vec3f> *covariance = nullptr);

// The bend of the grid line through corner k of a cols x rows grid, along its
// row (alongRow) or column, `dir` the line's direction there: the curve
// l = g u + q u^2 (u along dir, l across it) through k and its nearest
// neighbours on the line, bend = -q: one each side, else those on one side
// (the board's edge, a gap; `absent` marks corners not found), `oneSided` of
// them (2 to 4), with a term in u^3 and u^4 for the third and fourth, so that
// q is the bend at k, not the mean over the squares beside it (near a wide
// lens' rim the bend doubles over the first squares in from a board's edge).
// A perspective keeps lines straight, so what bends them is the lens (and the
// noise). 0 without three corners.
double gridLineBend(const std::vector<cv::Point2f> &grid, int cols, int rows, int k, bool alongRow, cv::Point2d dir,
		    const std::vector<bool> *absent = nullptr, int oneSided = 2);

// What a saddle fit tells of its corner: the covariance of its position, px^2
// (xx, xy, yy): the residuals' variance (the image noise, and what the model
// does not describe: edges bent otherwise, squares of a few pixels) times the
// position's block of the inverse normal equations. It grows where the window
// holds fewer pixels, the edges have less contrast or cross at a shallow angle.
struct SaddleFit {
	cv::Vec3f covariance;
};

// Least-squares fit of a blurred X junction to the (2h+1)^2 pixels around
// *corner:  I(x, y) = m + a tanh(d1 / s) tanh(d2 / s),  d1 and d2 the signed
// distances of (x, y) from the two edges through the corner (directions
// theta1, theta2, started from the grid directions dirP and dirQ, bent by
// `bend`), s the blur.
// Levenberg-Marquardt on the 7 parameters (corner x y, theta1 theta2, s, m, a).
// Returns false (and leaves *corner) when the fit does not converge, leaves the
// window, or the model does not fit (no contrast, edges nearly parallel); with
// `fit`, what the fit tells of the corner it placed.
bool fitSaddle(const cv::Mat &grey, int halfWindow, cv::Point2d dirP, cv::Point2d dirQ, cv::Point2f *corner,
	       const SaddleBends &bend = {}, SaddleFit *fit = nullptr);

} // namespace calibd
