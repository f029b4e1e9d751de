#pragma once

// What a chessboard's corner estimates go through once they are known, whether
// a search found them (Detector) or the frames before predict them
// (BoardTracker): the canonical order, the refinement at full resolution, the
// grid check and the checks on the whole board. One implementation, so that a
// followed board is held to the same standard as a searched one.

#include <vector>

#include <opencv2/core/mat.hpp>
#include <opencv2/core/types.hpp>

#include "corner_integrity.h"
#include "corner_refine.h"
#include "detection.h"
#include "detector.h"

namespace calibd {

// Brings the corners into the canonical order described in detector.h.
void canonicalize(std::vector<cv::Point2f> *corners, int cols, int rows);

// The refinement's and the grid check's parts of the detector's options.
CornerRefineOptions cornerRefineOptions(const DetectorOptions &options);
GridCheckOptions gridCheckOptions(const DetectorOptions &options);

// Refines the estimates (canonical order, full-resolution pixels) and checks
// the board, as detector.h describes under "Refinement": windows fitted to the
// local spacing and to the image (Partial when one cannot fit), cornerSubPix and
// the saddle fit, again where a window changed with the refined corners, the
// grid check (OffGrid), with DetectorOptions::refitSaddles the saddles fitted
// again on the checked grid (not taken when a corner leaves the grid), then
// the board as a whole: NoBoard when the grid goes on
// beyond one of its sides (part of a larger board, or a board followed by whole
// squares off), Partial within DetectorOptions::borderMarginSquares of the
// border. On success fills d's corners, cornerSpacing and sharpness.
Detection::Failure refineBoard(const cv::Mat &grey, int cols, int rows, const DetectorOptions &options,
			       std::vector<cv::Point2f> corners, Detection *d);

// Median distance between neighbouring corners of a cols x rows grid, px.
double medianSpacing(const std::vector<cv::Point2f> &corners, int cols, int rows);

// Sharpness as detector.h defines it: the mean over the corners of (strongest
// 10% gradient magnitudes / contrast) in a window of halfWindows[k] (at least
// 2) around each corner.
double cornerSharpness(const cv::Mat &grey, const std::vector<cv::Point2f> &corners,
		       const std::vector<int> &halfWindows);

// A marker board's view (any subset of its corners, at least two): its corner
// spacing (the median distance from a corner to its nearest) and sharpness,
// each corner's window as the refinement's at that spacing, into d.
void markerBoardFigures(const cv::Mat &grey, const DetectorOptions &options, const std::vector<cv::Point2f> &corners,
			Detection *d);

// How much the point `at` looks like an inner chessboard corner (X junction),
// from the mean grey of the four squares around it (small patches at
// +- dp/4 +- dq/4, dp and dq the steps to the next corners along the row and the
// column: outer squares of printed boards are often cut narrow). Signed: +1 for
// an X junction whose squares at +-(dp - dq)/4 are the light ones, -1 for one
// whose squares there are dark, about +-0.5 for the T junction at the edge of a
// board, near 0 for an edge or a flat patch; NaN when it cannot be told (outside
// the image, under 10 grey levels of contrast).
double xJunctionScore(const cv::Mat &grey, cv::Point2d at, cv::Point2d dp, cv::Point2d dq);

} // namespace calibd
