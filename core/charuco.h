#pragma once

#include <string>
#include <vector>

#include <opencv2/core/mat.hpp>
#include <opencv2/core/types.hpp>

#include "pattern.h"

namespace cv::aruco {
class CharucoBoard;
}

namespace calibd {

struct GridPrediction;

// OpenCV's board for a ChArUco pattern, with the legacy marker layout when the
// pattern asks for it (OpenCV 4.6 cannot make one itself). Null for a chessboard.
cv::Ptr<cv::aruco::CharucoBoard> makeCharucoBoard(const PatternSpec &pattern);

struct CharucoOptions {
	// Fewest ChArUco corners a view must give; clipped to the board's corner
	// count. Lower it for small boards seen partly.
	int minCorners = 12;
	// Markers are searched on a copy downscaled to at most this width (bounded
	// time on large frames); corners are then found at full resolution. 0 =
	// never downscale. The Detector passes its own (DetectorOptions::maxSearchWidth).
	int maxSearchWidth = 640;
	// Refine each corner on the image (cornerSubPix, then the saddle fit of
	// corner_refine.h); off only to see the interpolated corners themselves.
	bool refine = true;
	bool saddleFit = true;
	// Once the grid is checked, each corner's saddle is fitted again with its
	// edges bent as the grid lines through it (CornerRefineOptions::bentEdges).
	bool bentEdges = true;
	// The chessboard's integrity check (corner_integrity.h): a refined corner
	// farther than maxGridResidual x the local spacing from where its
	// neighbours put it, or farther than maxShiftFraction x the spacing from
	// its interpolated estimate, is refined again from the prediction in a
	// window of at most recheckWindowFraction x the spacing, and dropped if it
	// is still off (a ChArUco view may hold any subset of the corners).
	double maxGridResidual = 0.15;
	double maxShiftFraction = 0.25;
	double recheckWindowFraction = 0.25;
};

// The markers of a board found in one image: their corners (full-resolution
// pixel centres, OpenCV's order) and their ids.
struct CharucoMarkers {
	std::vector<std::vector<cv::Point2f>> corners;
	std::vector<int> ids;
};

struct CharucoDetection {
	enum class Failure { None, NotCharuco, NoMarkers, TooFewCorners, Collinear, WrongLayout };

	Failure failure = Failure::NotCharuco;
	int markers = 0;                   // markers found
	int misplacedMarkers = 0;          // markers not where their neighbours put them (wrong layout or size)
	int misreadMarkers = 0;            // markers misread as others of the board, left out (a few at most)
	std::vector<int> ids;              // ChArUco corner ids = board point indices (q*cols + p)
	std::vector<cv::Point2f> corners;  // pixel-centre convention, as every calibd corner
	int dropped = 0;                   // corners that stayed off the grid, left out

	bool ok() const { return failure == Failure::None; }
	std::string reason() const;        // "" when ok
};

// Finds the corners of one ChArUco board in grey images. Holds the board and
// detector parameters; detect() is const and may run on several threads.
class CharucoDetector {
public:
	explicit CharucoDetector(const PatternSpec &pattern, CharucoOptions options = {});

	// findMarkers(), then cornersFrom().
	CharucoDetection detect(const cv::Mat &grey) const;

	// The marker search (downscaled to maxSearchWidth): most of the time a
	// detection takes, and what a bounded search runs under its deadline.
	CharucoMarkers findMarkers(const cv::Mat &grey) const;
	// The corners between the markers found in `grey`, refined on it.
	CharucoDetection cornersFrom(const cv::Mat &grey, const CharucoMarkers &markers) const;

	// Following the board from frame to frame (BoardTracker). The corners
	// near where `predicted` puts them (ids ascending, full-resolution pixels:
	// the corners of the frames before, moved), and every other corner of the
	// board the grid of those predicts (corner_integrity's predictCorner, grown
	// a ring of corners at a time from the predicted ones) in view as a search
	// would see it: its window fits in the image and one of its two nearest
	// markers lies wholly inside it. Each is refined and checked as a search's
	// corners (refineCorners, enforceGrid, bendEdges), from its prediction, and
	// the result judged as a search's (minCorners, collinear).
	CharucoDetection followCorners(const cv::Mat &grey, const std::vector<int> &ids,
				       const std::vector<cv::Point2f> &predicted) const;
	// For each corner (ids ascending): whether it is still an X junction of
	// the sign the board's layout gives its id, |xJunctionScore| >= minScore
	// sampled inside the white margin around the markers.
	std::vector<bool> junctionsHold(const cv::Mat &grey, const std::vector<int> &ids,
					const std::vector<cv::Point2f> &corners, double minScore) const;
	// The markers between the corners found, read where those corners put them
	// and compared with the dictionary's bits of the marker the ids name (the
	// board followed onto its neighbour by whole squares reads other markers).
	struct MarkerCheck {
		int matched = 0;              // the samples correlate with the marker's bits
		int mismatched = 0;           // readable, and not that marker
	};
	MarkerCheck checkMarkers(const cv::Mat &grey, const std::vector<int> &ids,
				 const std::vector<cv::Point2f> &corners) const;
	// At least minCorners, not collinear: what a search's view needs.
	bool enoughCorners(const std::vector<int> &ids) const;

	const PatternSpec &pattern() const { return pattern_; }

private:
	// Where the refinement of a ChArUco corner starts: the board corner
	// through the homographies of its nearest markers (their four corners
	// each), averaged (what OpenCV's interpolateCornersCharuco does before its
	// own cornerSubPix, whose window may reach a marker), or where the frames
	// before predict it; the grid steps there (px per square along the
	// board's axes, for the saddle fit); and the Chebyshev distance to the
	// nearest of those markers, which the refinement window must stay short of.
	struct Start {
		int id = -1;
		cv::Point2f at;
		cv::Point2d dirP, dirQ;
		double clearance = 0.0;
	};
	struct FoundGrid;

	std::vector<Start> startsFrom(const cv::Mat &grey, const std::vector<cv::Point2f> &grid,
				      const std::vector<bool> &absent) const;
	void finish(CharucoDetection *out) const;
	std::vector<cv::Point2d> markerOutline(int marker, cv::Point2f at, int cornerId, cv::Point2d dirP,
					       cv::Point2d dirQ) const;
	int readMarker(const cv::Mat &grey, int marker, const std::vector<cv::Point2f> &grid,
		       const std::vector<bool> &absent, std::vector<int> *cornerIds) const;

	int misplacedMarkers(const CharucoMarkers &markers, CharucoMarkers *kept, int *misread) const;
	std::vector<Start> interpolate(const CharucoMarkers &markers) const;
	bool localPerspective(const std::vector<Start> &starts, const Start &s, cv::Vec2d *g) const;
	bool symmetricCorner(const cv::Mat &grey, cv::Point2f from, const Start &s, const std::vector<Start> &starts,
			     double maxMoveFraction, cv::Point2f *out) const;
	bool refineFromGrid(const cv::Mat &grey, const Start &s, const std::vector<Start> &starts,
			    const GridPrediction &g, cv::Point2f *out) const;
	void refineCorners(const cv::Mat &grey, const std::vector<Start> &starts, CharucoDetection *out) const;
	void enforceGrid(const cv::Mat &grey, const std::vector<Start> &starts, CharucoDetection *out) const;
	void bendEdges(const cv::Mat &grey, const std::vector<Start> &starts, CharucoDetection *out) const;

	PatternSpec pattern_;
	CharucoOptions options_;
	cv::Ptr<cv::aruco::CharucoBoard> board_;
	double symmetricRadius_ = 0.0; // board units (squares) around a corner the image is point symmetric over
};

} // namespace calibd
