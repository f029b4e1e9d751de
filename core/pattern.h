#pragma once

#include <optional>
#include <string>
#include <vector>

#include <opencv2/core/types.hpp>

namespace calibd {

// A calibration target: a chessboard, a ChArUco board or an AprilGrid.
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
//
// "aprilgrid:COLSxROWS:TAG:SPACING[:DICT]", Kalibr's AprilGrid: COLSxROWS tags
// of TAG metres (the black edge, two bits of border as Kalibr prints them),
// SPACING the gap between tags as a fraction of TAG (Kalibr's tagSpacing), DICT
// an AprilTag dictionary (DICT_APRILTAG_36h11, Kalibr's, by default). Each tag
// gives four corners, where they touch the black squares between the tags. Ids
// are Kalibr's: cols = 2*COLS, rows = 2*ROWS, corner k = r*cols + c at Kalibr's
// (x, y) = ((c/2)(1+SPACING)TAG + (c%2)TAG, the same of r), y up the print, tag i
// in tag row i / COLS from the bottom. The board frame is a chessboard's (x to
// the right, y down the print, z away from the camera that sees it): corner k at
// (x, Y - y, 0), Y the top row's y. Kalibr's frame is this one turned about x.
//
// "kalibr:FILE.yaml" reads Kalibr's target file (target_type aprilgrid with
// tagCols, tagRows, tagSize, tagSpacing; or checkerboard with targetCols,
// targetRows, rowSpacingMeters, colSpacingMeters) into the same patterns.
struct PatternSpec {
	enum class Kind { Chessboard, Charuco, Aprilgrid };

	Kind kind = Kind::Chessboard;
	int cols = 0;             // inner corners along a row (x, index p)
	int rows = 0;             // inner corners along a column (y, index q)
	// Metres: the square's side; for an AprilGrid the corners' mean spacing
	// along a row, TAG (1 + SPACING) / 2 (what sizes the board in views and poses).
	double squareSize = 0.0;

	// ChArUco only.
	double markerSize = 0.0;  // marker side, metres (< squareSize)
	// ChArUco and AprilGrid.
	std::string dictionary;   // e.g. "DICT_4X4_1000"
	int dictionaryId = -1;    // OpenCV's cv::aruco::PREDEFINED_DICTIONARY_NAME value
	bool legacy = false;      // pre-4.6 marker layout (matters for an even number of rows)
	bool inverted = false;    // printed colour-inverted

	// AprilGrid only.
	int tagCols = 0, tagRows = 0;  // tags along a row and a column
	double tagSize = 0.0;          // the tag's black edge, metres
	double tagSpacing = 0.0;       // gap between tags / tagSize (Kalibr's tagSpacing)
	static constexpr int kAprilgridBorderBits = 2;  // Kalibr's tags: two bits of black border

	bool isCharuco() const { return kind == Kind::Charuco; }
	bool isAprilgrid() const { return kind == Kind::Aprilgrid; }
	// Found by its markers, so a view may hold any subset of the corners (Detection::ids).
	bool hasMarkers() const { return kind != Kind::Chessboard; }
	int squaresX() const { return cols + 1; }
	int squaresY() const { return rows + 1; }
	// ChArUco: whether square (x, y) (x right, y down, from the top-left) holds a marker.
	bool squareHasMarker(int x, int y) const;
	// ChArUco: markers on the board, numbered row by row from the top-left;
	// AprilGrid: its tags.
	int markerCount() const;

	// Parses a spec string ("kalibr:FILE" reads the file). On failure returns
	// nullopt and says why in *error (for a file: the file, the key and what is wrong).
	static std::optional<PatternSpec> parse(const std::string &spec, std::string *error);
	std::string toString() const;

	int cornerCount() const { return cols * rows; }
	cv::Size size() const { return { cols, rows }; }

	// Board coordinates of the corners, C^k = a (p, q, 0), k = q*cols + p (an
	// AprilGrid's in the same frame from Kalibr's ids, see above).
	std::vector<cv::Point3d> boardPoints() const;
	cv::Point3d boardPoint(int k) const;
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
