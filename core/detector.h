#pragma once

#include <memory>
#include <string>

#include <opencv2/core/mat.hpp>

#include "aprilgrid.h"
#include "charuco.h"
#include "corner_refine.h"
#include "detection.h"
#include "frame.h"
#include "pattern.h"

namespace calibd {

struct DetectorOptions {
	enum class Method {
		Classic,   // findChessboardCorners (on a downscaled copy) + cornerSubPix; SB as fallback
		SectorBased, // findChessboardCornersSB only
	};
	Method method = Method::Classic;
	// When the fast search (a global threshold) finds nothing but the quick
	// check says a board is likely there, try findChessboardCorners with
	// adaptive thresholds (boards under uneven light, which a global threshold
	// misses). It can take seconds on a board partly out of view, so it runs on
	// a second worker (see Detector).
	bool adaptiveThreshold = true;
	// Then try findChessboardCornersSB (board-less frames never pay for it).
	bool fallbackToSB = true;
	// The SB fallback is slow; it is only started when at least this much of
	// the time budget is left (so with the default 40 ms budget a live stream
	// never pays for it; an offline run with a budget of a second or more gets it).
	double fallbackMinBudgetMs = 150.0;
	// Frames wider than this are searched on a downscaled copy (the corners are
	// then refined at full resolution). 0 disables downscaling. An exhaustive
	// search (stills) looks for a ChArUco board's markers at full resolution.
	int maxSearchWidth = 640;
	// Time budget per frame in ms, from the call to detect() to its return; the
	// search is given up (Failure::Timeout) early enough to leave the refinement
	// its share (20% of the budget, at most 5 ms).
	double timeBudgetMs = 40.0;
	// Stills: every frame was chosen and is looked at (a directory of images;
	// the pipeline sets this for a lossless source that is not a video, with a
	// budget of seconds). The quick check no longer ends the search
	// (checkChessboard says "no board" on strongly distorted boards that
	// adaptive thresholds find), SB runs before adaptive thresholds, and a
	// search that finds nothing on the downscaled copy is repeated at full
	// resolution (findChessboardCorners with its default flags, then SB) before
	// the frame counts as no board. Never for a video: frames with the board
	// partly out of view would each cost seconds.
	bool exhaustive = false;
	// Corners closer to the image border than this margin (in multiples of the
	// corner spacing) make the board partial. At 0 only the refinement window
	// decides: it shrinks to fit inside the image, down to minHalfWindow; a
	// corner whose window cannot fit refuses the view as partial.
	double borderMarginSquares = 0.0;
	// Refinement window: see CornerRefineOptions (corner_refine.h), as a
	// fraction of the distance to the nearest corner: a wider window lets the
	// neighbouring edges in (DESIGN.md, "Threads", has the RMS per fraction).
	double halfWindowFraction = 0.35;
	int minHalfWindow = 2;
	int maxHalfWindow = 11;
	// Fit a blurred X-junction model after cornerSubPix (fitSaddle), its edges
	// bent as the grid lines through the corner (CornerRefineOptions::bentEdges).
	bool saddleFit = true;
	bool bentEdges = true;
	// Once the grid is checked, fit every corner's saddle again with its edge
	// bends from the checked corners (refitSaddles): near a wide lens' rim,
	// where cornerSubPix's corners (which the first fit's bends come from) can
	// be a pixel off. Elsewhere it moves corners by thousandths of a pixel.
	bool refitSaddles = true;
	// Corner integrity (corner_integrity.h): a refined corner farther than
	// maxGridResidual x the local spacing from where its neighbours put it, or
	// farther than maxShiftFraction x the spacing from the search's estimate,
	// is refined again from the prediction with a window of at most
	// recheckWindowFraction x the spacing (it cannot reach the next saddle);
	// if it is still off the grid the view is refused (Failure::OffGrid).
	double maxGridResidual = 0.15;
	double maxShiftFraction = 0.25;
	double recheckWindowFraction = 0.25;

	bool isValid(std::string *error) const;
};

// The ChArUco detector's options a Detector with these options uses (and the
// tracker that follows its boards).
CharucoOptions charucoOptions(const DetectorOptions &options);

// The options of a live stream's (or a video replay's) detector and tracker:
// `options` without the saddle refit, about 1.8 ms of a 1280x720 board frame,
// a frame's budget (a held board's view is averaged over its frames anyway).
// Stills keep it.
DetectorOptions liveStreamOptions(DetectorOptions options);

// Finds a chessboard, or a ChArUco board, in 8-bit grey images.
//
// ChArUco (pattern.isCharuco()): CharucoDetector finds the markers and the
// corners it can (any subset of the board, Detection::ids); a view with fewer
// than 6 corners or collinear ones is NoBoard. The gate decides whether a
// partial view holds enough (GateOptions::minCharucoCorners). An AprilGrid
// (pattern.isAprilgrid()) is found the same way by AprilgridDetector, its tags
// searched on the fast stage's worker under the frame's deadline. The rest of
// this comment is the chessboard's search.
//
// Search: the frame is downscaled to maxSearchWidth. The fast stage runs
// checkChessboard on the image stretched to the full grey range (a frame
// without a board ends there, cheaply), then findChessboardCorners with a
// global threshold (NORMALIZE_IMAGE), on a copy blurred by sigma 0.8 px when the
// image noise reads 1.5 grey levels or more (noise makes the search slow). When
// that finds nothing, the fallback stage tries adaptive thresholds on the
// unblurred copy (adaptiveThreshold), then findChessboardCornersSB (fallbackToSB).
// Each stage runs on its own worker thread under one deadline, timeBudgetMs
// from the start of detect(): a search that overruns is abandoned (its result
// is discarded) and reported as Failure::Timeout; while an abandoned search is
// still running, a later frame that needs its worker is reported as Timeout at
// once, so at most one search per stage is ever outstanding. Adaptive
// thresholds take seconds on some frames with a board partly out of view,
// where the global threshold gives up quickly: on their own worker they cost
// later frames their fallback, not their fast search.
//
// An exhaustive search (DetectorOptions::exhaustive, for stills) is not ended by
// the quick check, and one that fails on the downscaled copy is repeated at
// full resolution.
//
// Refinement: at full resolution, each corner with a half-window of
// halfWindowFraction x the distance to its nearest neighbouring corner, shrunk
// to fit inside the image (a corner whose window cannot fit makes the board
// Partial): cornerSubPix, then a least-squares fit of a blurred X junction
// (saddleFit); corners whose window changes when fitted to the refined corners
// are refined again. Then every corner is checked against the grid (see
// DetectorOptions::maxGridResidual): a corner that jumped is refined again from
// where its neighbours put it, or the view is refused as OffGrid. Last, with
// refitSaddles, every corner's saddle is fitted again, its edge bends taken
// from the checked corners, unless that takes a corner off the grid.
//
// Corner order (canonical): row-major k = q*cols + p, rows of `cols` corners.
// Of the four orderings of the grid OpenCV may return, the detector keeps the
// two where the board is seen from its front: the image-plane cross product of
// the row direction p (corner 0 -> cols-1) and the column direction q (corner
// 0 -> (rows-1)*cols) is positive with y down, i.e. the board's z axis points
// away from the camera and poses of all views have the same handedness. Of these
// two (the 180° ambiguity of a cols != rows board) it keeps the one whose row
// direction has an angle in (-135°, 45°] (image axes, y down): rows run to the
// right (a landscape board: corner 0 top-left, q downwards) or upwards (a
// portrait board: corner 0 bottom-left, q to the right). The switch between the
// two lies on a diagonal, as far as possible from the usual landscape and
// portrait poses, so a board held either way keeps its order across frames.
//
// Sharpness: at each corner, the mean of the strongest 10% gradient magnitudes
// (Sobel, scaled to grey levels per pixel) in its refinement window divided by
// the local contrast (the grey level range of that window), averaged over the
// corners. About 1 for an ideal step edge, about 0.4/sigma for a Gaussian blur
// of sigma px; independent of exposure.
//
// Thread-safety: detect() may be called from any thread; concurrent calls on one
// Detector share its two search workers (a call that needs one while another
// call's search runs on it gets Timeout). A Detector owns its search threads:
// it can be moved, not copied.
class Detector {
public:
	Detector(const PatternSpec &pattern, DetectorOptions options = {});
	Detector(const Detector &) = delete;
	Detector &operator=(const Detector &) = delete;
	Detector(Detector &&) noexcept;
	Detector &operator=(Detector &&) noexcept;
	~Detector();

	// grey: CV_8UC1 (CV_8UC3/CV_8UC4 are converted as BGR/BGRA). Never throws on image content.
	Detection detect(const cv::Mat &grey) const;
	// Same, and copies the frame's sequence, timestamp and name into the result.
	Detection detect(const Frame &frame) const;

	// True while a fast search (possibly an abandoned one) is still running: a
	// detect() call now would report Timeout at once.
	bool searching() const;
	// True while a fallback search (possibly an abandoned one) is still
	// running: a frame the fast search finds nothing in would report Timeout.
	bool fallbackSearching() const;

	const PatternSpec &pattern() const { return pattern_; }
	const DetectorOptions &options() const { return options_; }

private:
	class SearchWorker;
	struct Search;

	Detection::Failure detectInto(const cv::Mat &input, const Search &search, Detection *d) const;
	Detection::Failure search(const cv::Mat &grey, const Search &search, std::vector<cv::Point2f> *corners) const;
	Detection::Failure detectMarkerBoard(const cv::Mat &grey, const Search &search, Detection *d) const;

	PatternSpec pattern_;
	DetectorOptions options_;
	std::unique_ptr<SearchWorker> worker_;         // the fast stage
	std::unique_ptr<SearchWorker> fallbackWorker_; // adaptive thresholds, SB
	std::shared_ptr<const CharucoDetector> charuco_; // ChArUco patterns only
	std::shared_ptr<const AprilgridDetector> aprilgrid_; // AprilGrid patterns only
};

} // namespace calibd
