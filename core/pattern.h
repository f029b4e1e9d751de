#pragma once

#include <optional>
#include <string>
#include <vector>

#include <opencv2/core/types.hpp>

namespace calibd {

// A calibration target. Only chessboards for now; the spec string is
// "chessboard:COLSxROWS:SQUARE" with COLSxROWS the *inner* corners and SQUARE
// the square size in metres ("chessboard:9x6:0.025" is a 10x7-square board).
struct PatternSpec {
	enum class Kind { Chessboard };

	Kind kind = Kind::Chessboard;
	int cols = 0;             // inner corners along a row (x, index p)
	int rows = 0;             // inner corners along a column (y, index q)
	double squareSize = 0.0;  // metres

	// Parses a spec string. On failure returns nullopt and says why in *error.
	static std::optional<PatternSpec> parse(const std::string &spec, std::string *error);
	std::string toString() const;

	int cornerCount() const { return cols * rows; }
	cv::Size size() const { return { cols, rows }; }

	// Board coordinates of the corners, C^k = a (p, q, 0), k = q*cols + p.
	std::vector<cv::Point3d> boardPoints() const;
};

} // namespace calibd
