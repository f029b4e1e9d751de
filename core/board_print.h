#pragma once

#include <string>

#include <opencv2/core/mat.hpp>
#include <opencv2/core/types.hpp>

#include "pattern.h"

namespace calibd {

// Printable calibration boards: chessboards, ChArUco boards (either layout) and
// AprilGrids (Kalibr's layout: tags with a two-bit border, black squares of the
// spacing's size at every tag corner, the outer ones included).

// A raster of a board: squares (and markers) with a white quiet zone around.
struct BoardImage {
	cv::Mat image;              // CV_8UC1, 0 black, 255 white
	double metresPerPixel = 0;  // board metres per image pixel
	// Board coordinates (metres, PatternSpec::boardPoint: the top-left inner
	// corner at the origin, image rows along +y) of the image's top-left pixel *edge*.
	cv::Point2d origin;
};

// Draws the board at `pixelsPerSquare` (squares land on whole pixels; an
// AprilGrid's tag bits do) with a quiet zone of `marginSquares` squares (tag
// bits). Markers are drawn to the nearest pixel; a ratio marker/square that
// lands on whole marker cells is exact.
BoardImage drawBoard(const PatternSpec &pattern, int pixelsPerSquare, double marginSquares = 1.0);

// The board as an SVG page: squares to scale in millimetres, centred on the
// paper, with the pattern string as a caption. Empty, with *error, when the
// board does not fit (with 10 mm margins) or the paper is unknown.
std::string boardSvg(const PatternSpec &pattern, const std::string &paper, std::string *error);

struct PrintOptions {
	std::string pattern;        // pattern spec string (core/pattern.h)
	std::string output;         // .svg or .png, written atomically
	std::string paper = "a4";   // a4, a3 or letter; the board is centred, portrait or landscape
	int dpi = 300;              // PNG only: pixels per inch of the page (72..1200)
};

// printBoard's return value when the page is fine but the file cannot be written.
constexpr int kPrintBoardWriteFailed = -2;

// The entry point of `calibd --print-board`: parses the pattern, draws the
// page and writes it. Returns 0; -1 with the reason in *error for a bad
// pattern, paper, dpi or file name; kPrintBoardWriteFailed (with *error)
// when the file cannot be written.
int printBoard(const PrintOptions &options, std::string *error);

} // namespace calibd
