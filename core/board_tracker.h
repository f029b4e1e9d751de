#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include <opencv2/core/mat.hpp>
#include <opencv2/core/types.hpp>

#include "charuco.h"
#include "detection.h"
#include "detector.h"
#include "pattern.h"

namespace calibd {

struct TrackerOptions {
	// Follow the board from frame to frame on a video (the detection worker
	// tries it before a search on each frame after one where the board was
	// found). Off: every frame is searched.
	bool enabled = true;
	// Follow a ChArUco board too (by its corners' ids). Off by default: its
	// followed corners are as many and as accurate as a search's, but on the
	// rendered gate session (tests/gate, gate_charuco_session) the views the
	// gate keeps from a followed board give a whole-session model error of
	// 0.0125 px against 0.0065 px with every frame searched. Until the gate's
	// choice is understood, a ChArUco board is searched in every frame unless
	// this is set (config: detector.tracking_charuco).
	bool charuco = false;
	// The board is followed only from a detection at most this many frames
	// (sequence numbers) back; from further back the frame is searched.
	int maxFrameGap = 2;
	// Median distance of the refined corners from their prediction, x the
	// local spacing, beyond which the board jumped and the frame is searched:
	// a corner predicted half a square off may settle on the next saddle.
	double maxJumpFraction = 0.2;
	// Every corner must look like an X junction, |xJunctionScore| at least
	// this (1 for an ideal one), with the sign it had in the frame before: a
	// corner on the background, under an occluder, or on a board followed an
	// odd number of squares off fails. (A board followed an even number of
	// squares off has the grid going on beyond it: refineBoard refuses it.)
	// A ChArUco corner's sign is its id's on the board, sampled in the white
	// margin around the markers; one that fails is dropped.
	double minJunctionScore = 0.6;

	bool isValid(std::string *error) const;
};

// Follows a chessboard or a ChArUco board from frame to frame: from the board
// found in the frames before (the last one, moved at the velocity of the last
// two when they are close in time), predicts each corner in the new frame and
// refines it there, through the same refinement and checks as a search's
// corners, then checks that the board did not jump (TrackerOptions::
// maxJumpFraction) and that every corner is still an X junction of the sign it
// should have (minJunctionScore). What it cannot follow it returns as not
// found, and the caller searches the same frame.
//
// A chessboard: refineBoard (board_corners.h: windows sized by the local
// spacing and fitted to the image, cornerSubPix and the saddle fit, the grid
// check, no grid beyond the board's sides), every corner's junction sign as in
// the frame before; the result in canonical order, as a search's.
//
// A ChArUco board, by ids (CharucoDetector::followCorners): the corners of the
// frame before, moved, and every other corner the grid of those predicts in
// view (so a followed board gets back the corners a search would find: a
// partial view stays partial, and grows as the board comes into view), each
// refined and checked as a search's (the windows short of the markers, the
// saddle fit or the centre of symmetry, the grid check); a corner that is no
// X junction of the sign its id has on the board is dropped; the markers
// between the corners are read where the corners put them, and a board whose
// markers are not those its ids name (followed by whole squares off) is lost,
// as is one with fewer corners than a search's view needs.
//
// An AprilGrid is never followed (its outer tag corners have no black square
// beyond them to refine as a junction; track() returns not found). One tracker
// follows one camera's frames; not thread-safe.
class BoardTracker {
public:
	BoardTracker(const PatternSpec &pattern, DetectorOptions detector, TrackerOptions options = {});

	// The board in `grey` (CV_8UC1), frame `sequence`, followed from the
	// detections given to update(); found == false when there is nothing to
	// follow from or the board was lost. Sets corners, ids (ChArUco), spacing,
	// sharpness, time taken and `tracked`; the caller sets the frame's fields.
	Detection track(const cv::Mat &grey, uint64_t sequence) const;
	// The detection of frame detection.sequence in `grey`, found or not, by a
	// search or by track(): the next frame is followed from it (a frame without
	// the board ends the following).
	void update(const cv::Mat &grey, const Detection &detection);
	void reset();
	// True when the next frame can be followed from a detection.
	bool following() const { return !last_.corners.empty(); }

	const TrackerOptions &options() const { return options_; }

private:
	struct Seen {
		uint64_t sequence = 0;
		std::vector<cv::Point2f> corners;
		std::vector<int8_t> signs; // the sign of each corner's X junction (chessboard)
		std::vector<int> ids;      // ChArUco: each corner's id, ascending
		double spacing = 0.0;
	};

	std::vector<cv::Point2f> predict(uint64_t sequence) const;
	std::vector<int8_t> junctionSigns(const cv::Mat &grey, const std::vector<cv::Point2f> &corners) const;
	Detection::Failure follow(const cv::Mat &grey, uint64_t sequence, Detection *d) const;
	bool predictCharuco(uint64_t sequence, std::vector<int> *ids, std::vector<cv::Point2f> *predicted) const;
	Detection::Failure followCharuco(const cv::Mat &grey, uint64_t sequence, Detection *d) const;

	PatternSpec pattern_;
	DetectorOptions detector_;
	std::shared_ptr<const CharucoDetector> charuco_; // ChArUco patterns only
	TrackerOptions options_;
	Seen last_, before_;
	// The junction signs follow() took of the corners it returned, kept for
	// update() of the same frame (they were computed twice for every frame
	// followed); only when canonicalize() kept their order, since a sign
	// depends on the grid's directions.
	mutable Seen followed_;
};

} // namespace calibd
