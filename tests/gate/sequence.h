#pragma once

// A synthetic hand-held calibration session at 30 fps: the board held still at
// informative poses (with sub-pixel hand jitter), fast moves between them with
// motion blur, holds with the board partly out of view and a stretch with no
// board at all. Rendered with the project's Renderer; the truth of every frame
// (its corners and how far they moved since the frame before) is kept.

#include <cmath>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>
#include <opencv2/core/mat.hpp>

#include "calibration.h"
#include "camera_model.h"
#include "cross_validation.h"
#include "pattern.h"

namespace calibd::testing {

struct SequenceFrame {
	std::string name;                 // file name in the directory
	enum class Kind { Hold, Move, Partial, Empty } kind = Kind::Hold;
	int hold = -1;                    // index of the informative hold, -1 otherwise
	std::vector<cv::Point2f> corners; // true corners at mid-exposure (empty: none rendered)
	bool cornersInside = false;       // every true corner inside the image
	double motionPx = 0.0;            // largest true corner motion since the previous frame, px
};

struct SequenceOptions {
	int framesPerHold = 12;
	int framesPerMove = 10;
	int emptyFrames = 30;
	double jitterPx = 0.15;           // hand jitter during holds, ~px per frame
	double noiseSigma = 2.0;          // grey levels
	// The draws: frame i's noise is seeded noiseSeed + i, the hand jitter of
	// every hold comes from one generator seeded jitterSeed (the defaults are
	// the session the gate tests' figures come from).
	uint64_t noiseSeed = 1000;
	uint32_t jitterSeed = 2024;
	double blurSigma = 0.5;           // optics, px
	// Samples per pixel along each axis: 8 for still frames (at 2 the area
	// quantization of edge pixels moves the detected corners by ~0.1 px, more
	// than the noise), fewer for moving ones.
	int supersample = 8;
	int supersampleMoving = 2;
	// How far the board's outer corners stay from the image edges when a hold
	// reaches them, in squares (the outer squares and a little white border
	// must stay in view for the detector).
	double edgeMarginSquares = 1.4;
	// The camera (default: trueCamera(), 640x480 with barrel distortion) and
	// a factor on every hold's depth (a wider lens wants the board nearer).
	std::optional<CameraModel> camera;
	double depthScale = 1.0;
	// The board (default: board9x6(), a chessboard). A ChArUco board or an
	// AprilGrid is drawn (drawBoard, Renderer::texture) and rendered as a
	// texture, moving frames included; its holds at the image edges may take
	// a negative edgeMarginSquares (part of the board out of view), which a
	// chessboard cannot.
	std::optional<PatternSpec> pattern;
};

struct Sequence {
	CameraModel camera;
	PatternSpec pattern;
	std::vector<SequenceFrame> frames;
	std::vector<RtCamBoard> holdPoses; // every hold, in order
	std::vector<bool> holdInformative; // false: a hold that adds little (the centre again)
};

// Builds the session's poses and renders every frame into `dir` as PNG
// (frame_0000.png, ...), plus truth.json. Returns the truth.
Sequence renderSequence(const std::string &dir, const SequenceOptions &options = {});

// One still per informative hold (its middle frame), for the stills replay.
void writeStills(const Sequence &seq, const std::string &fromDir, const std::string &toDir,
		 std::vector<std::string> *names);

// Projection error against the truth over the image (rotation of the camera
// frame taken out), px: mean and worst over a 16x12 grid; infinite when the
// models cannot be compared.
struct ModelError {
	double mean = INFINITY;
	double worst = INFINITY;
};

inline ModelError modelError(const CameraModel &truth, const CameraModel &est)
{
	ModelError e;
	cv::Point2d at;
	if (!modelDifference(truth, est, 16, 12, true, &e.mean, &e.worst, &at))
		return {};
	return e;
}

// The worst model error against the truth (rotation of the camera frame taken
// out) at the image corners: the points of the 16x12 grid in the two cells
// nearest each corner along both axes.
double cornerModelError(const CameraModel &truth, const CameraModel &est);

// A five-coefficient model from calibd's JSON result (camera_matrix,
// distortion), of `like`'s kind and image size.
CameraModel modelOf(const nlohmann::json &result, const CameraModel &like);

} // namespace calibd::testing
