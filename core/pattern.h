#pragma once

#include <optional>
#include <string>
#include <vector>

#include <opencv2/core/types.hpp>

namespace calibd {

// A calibration target, a chessboard or a ChArUco board.
//
// "chessboard:COLSxROWS:SQUARE" with COLSxROWS the *inner* corners and SQUARE
// the square size in metres ("chessboard:9x6:0.025" is a 10x7-square board).
//
// "charuco:COLSxROWS:SQUARE:MARKER:DICT[:legacy][:inverted]" with COLSxROWS the
// *squares* (as OpenCV's CharucoBoard), SQUARE and MARKER in metres and DICT an
// OpenCV dictionary name ("charuco:4x5:0.054:0.0405:DICT_4X4_1000:inverted").
// The top-left square is black and markers sit in the white squares (OpenCV
// 4.6's layout); "legacy" selects the layout of older OpenCV releases, which
// differs for an even number of rows (the top-left square holds a marker);
// "inverted" marks a board printed colour-inverted (white markers on black).
// cols/rows are the inner corners in both cases: the ChArUco corner id is
// q*cols + p, the board point index.
struct PatternSpec {
	enum class Kind { Chessboard, Charuco };

	Kind kind = Kind::Chessboard;
	int cols = 0;             // inner corners along a row (x, index p)
	int rows = 0;             // inner corners along a column (y, index q)
	double squareSize = 0.0;  // metres

	// ChArUco only.
	double markerSize = 0.0;  // marker side, metres (< squareSize)
	std::string dictionary;   // e.g. "DICT_4X4_1000"
	int dictionaryId = -1;    // OpenCV's cv::aruco::PREDEFINED_DICTIONARY_NAME value
	bool legacy = false;      // pre-4.6 marker layout (matters for an even number of rows)
	bool inverted = false;    // printed colour-inverted

	bool isCharuco() const { return kind == Kind::Charuco; }
	int squaresX() const { return cols + 1; }
	int squaresY() const { return rows + 1; }
	// ChArUco: whether square (x, y) (x right, y down, from the top-left) holds a marker.
	bool squareHasMarker(int x, int y) const;
	// ChArUco: markers on the board, numbered row by row from the top-left.
	int markerCount() const;

	// Parses a spec string. On failure returns nullopt and says why in *error.
	static std::optional<PatternSpec> parse(const std::string &spec, std::string *error);
	std::string toString() const;

	int cornerCount() const { return cols * rows; }
	cv::Size size() const { return { cols, rows }; }

	// Board coordinates of the corners, C^k = a (p, q, 0), k = q*cols + p.
	std::vector<cv::Point3d> boardPoints() const;
	// Board coordinates of the corners with these ids, in their order; every
	// corner in board order when ids is empty (a whole chessboard view).
	// Ids outside the board are skipped: check them with validCornerIds first.
	std::vector<cv::Point3d> boardPoints(const std::vector<int> &ids) const;
	// Whether ids name `corners` corners of this board, each once, ascending
	// (empty: all cornerCount() corners in board order). Says why not in *error.
	bool validCornerIds(const std::vector<int> &ids, size_t corners, std::string *error = nullptr) const;
	// Whether the corners with these (valid) ids lie on one line of the board
	// (also fewer than 3 of them): no homography, no pose from them.
	bool cornersCollinear(const std::vector<int> &ids) const;
};

} // namespace calibd
