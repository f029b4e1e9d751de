#pragma once

// What the detectors of boards found by their markers (ChArUco, AprilGrid)
// share: the check that found markers sit where their neighbours put them, and
// the refinement of a corner near a marker, in a window that stays clear of it.
#include <vector>

#include <opencv2/core/types.hpp>

namespace calibd {

// The homography H applied to the board point b (x, y; z ignored).
cv::Point2d projectThrough(const cv::Matx33d &H, const cv::Point3f &b);

// Chebyshev (max-norm) distance from p to the segment ab: a square window
// centred on p with a smaller half-size does not reach the segment.
double chebyshevToSegment(cv::Point2d p, cv::Point2d a, cv::Point2d b);
// The same from p to a marker (its four image corners); 0 inside it.
double chebyshevToMarker(cv::Point2d p, const std::vector<cv::Point2f> &m);
// The same from p, inside the quadrilateral q, to its outline.
double chebyshevToOutline(cv::Point2d p, const std::vector<cv::Point2f> &q);

// Markers found in an image whose neighbours on the board are not where each
// one's affine map (its four corners) puts them, within half the markers'
// pitch: what a wrong layout, size or decode gives. `board` holds each found
// marker's corners in board coordinates, `image` the same in pixels; markers
// whose centres are within 1.5 `pitch` (metres) on the board are neighbours.
// (The affine map, not the homography: a marker a few pixels across,
// foreshortened, fixes its perspective terms too loosely to carry them a
// marker away.) Returns how many markers are misplaced, each counted once.
int misplacedMarkers(const std::vector<std::vector<cv::Point2f>> &board,
		     const std::vector<std::vector<cv::Point2f>> &image, double pitch, double markerSize);

// The markers to leave out when a few were misread (a decode that names a marker
// of elsewhere on the board): by the same neighbour test, repeatedly the marker
// that disagrees with more of its found neighbours than agree with it, the most
// disagreeing first, until every pair left agrees. A misread marker disagrees with
// each of its neighbours (those of the id it was read as); they each agree with
// their other neighbours; a marker that disagreed and is left with no neighbour
// that agrees is left out too. Indices into `board`/`image`, ascending; *resolved is
// false when disagreements are left that no such vote settles (a wrong layout or
// size: whole rows of markers out of place together).
std::vector<int> misreadMarkers(const std::vector<std::vector<cv::Point2f>> &board,
				const std::vector<std::vector<cv::Point2f>> &image, double pitch, double markerSize,
				bool *resolved);
// At most this share of a view's markers may be misread and left out; more is
// taken for a wrong layout, size or dictionary.
constexpr double kMaxMisreadShare = 0.05;

// The refinement's half-window at `at` with the nearest marker `clearance` px
// away (Chebyshev): short of it by 2 px (cornerSubPix reads a pixel beyond its
// window, which moves with the corner) and of the image border by 1 px, at
// most 11; 0 when not even 3 fits.
int markerHalfWindowAt(cv::Point2f at, double clearance, cv::Size image);
constexpr int kMarkerMinHalfWindow = 3;

// The single place a corner near a marker is refined on the image:
// cornerSubPix, then the saddle fit the chessboard's corners get (dirP, dirQ:
// the board's axes through the corner, px), each within the window. False when
// either finds no corner there: the start alone (carried by a marker's
// homography) can be pixels off, and where the white is narrow cornerSubPix
// may settle on a marker's edge.
// The saddle's edges are bent by `bend` (SaddleBends: edge1 along dirP,
// edge2 along dirQ), straight by default.
bool refineMarkerCorner(const cv::Mat &grey, cv::Point2f start, cv::Point2d dirP, cv::Point2d dirQ, int halfWindow,
			bool saddleFit, cv::Point2f *out, double bendP = 0.0, double bendQ = 0.0);

} // namespace calibd
