#pragma once

#include <cstdint>
#include <optional>
#include <vector>

#include <opencv2/core/mat.hpp>

#include "board_print.h"
#include "calibration.h"
#include "camera_model.h"
#include "lens_model.h"
#include "pattern.h"

namespace calibd {

// Synthetic chessboard (and AprilGrid) images and poses with known truth, for
// tests and benchmarks.

struct RenderOptions {
	// Samples per pixel along each axis (anti-aliasing). Area coverage of an
	// edge pixel is quantized to 1/supersample^2: at 2 the corners the
	// detector finds are off by ~0.1 px, at 8 by ~0.01 px.
	int supersample = 4;
	// Supersample only pixels an edge crosses (the others have one shade);
	// the same image, several times faster at high supersampling.
	bool adaptive = true;
	// White border around the outer squares, in squares (detectors need a quiet zone).
	double marginSquares = 1.0;
	// Grey levels: board squares, margin, everything off the board.
	int black = 25;
	int white = 230;
	int background = 128;
	// Gaussian blur after rendering (optics), sigma in px; 0 = none.
	double blurSigma = 0.0;
	// Sub-poses averaged over the exposure when a moving board is rendered.
	int motionSteps = 8;
	// Additive Gaussian noise, sigma in grey levels; 0 = none.
	double noiseSigma = 0.0;
};

struct RenderedView {
	cv::Mat image;                    // CV_8UC1, the camera's image size
	std::vector<cv::Point2f> corners; // true inner corners, board order (mid-exposure pose)
	RtCamBoard pose;                   // the mid-exposure pose
	bool cornersInside = false;       // every true corner lies inside the image
};

// Renders boards seen by one camera. The rays of all pixel corners are
// computed once (undistortion is the costly part), so reuse one Renderer per camera.
class Renderer {
public:
	explicit Renderer(const CameraModel &camera, RenderOptions options = {});
	// The same through any lens model. A fisheye's (ds's, eucm's) rays beyond
	// 90 degrees off the axis (z <= 0) render too, so boards can reach the corners of a
	// 180-degree image; pixels outside the model's valid region show the background.
	explicit Renderer(const LensModel &lens, RenderOptions options = {});

	// The board at `pose`; with `poseEnd`, the board moves linearly from pose to
	// poseEnd during the exposure (motion blur). `seed` drives the noise. An
	// AprilGrid is drawn by drawBoard() (24 px a tag bit) and rendered as a texture.
	RenderedView render(const PatternSpec &pattern, const RtCamBoard &pose, uint64_t seed = 0,
			    const RtCamBoard *poseEnd = nullptr) const;

	// The texture render() draws an AprilGrid from (nullopt for a chessboard):
	// a caller rendering many frames draws it once and calls renderTexture().
	std::optional<BoardImage> texture(const PatternSpec &pattern) const;

	// An arbitrary board texture (e.g. drawBoard()'s raster of a ChArUco board)
	// at `pose`, sampled bilinearly at `supersample`^2 points per pixel; texel
	// grey 0..255 maps to black..white. `pattern` gives the true corners.
	// With `poseEnd`, the board moves during the exposure as in render().
	RenderedView renderTexture(const BoardImage &texture, const PatternSpec &pattern, const RtCamBoard &pose,
				   uint64_t seed = 0, const RtCamBoard *poseEnd = nullptr) const;

	// The 5-coefficient model; for a Renderer built from a LensModel only its
	// imageSize is set (use lens()).
	const CameraModel &camera() const { return camera_; }
	// The lens model the Renderer was built from, or null.
	const LensModel *lens() const { return lens_ ? &*lens_ : nullptr; }
	const RenderOptions &options() const { return options_; }

private:
	CameraModel camera_;
	std::optional<LensModel> lens_;
	RenderOptions options_;
	int gridW_ = 0, gridH_ = 0;    // (width + 1) x (height + 1) pixel corners
	std::vector<double> rays_;     // ray (x, y, z) per pixel corner: (x, y, 1) normalized, or a unit ray
	std::vector<uint8_t> rayOk_;   // undistortion converged

	void allocateRays(cv::Size imageSize);
};

// The pose a fraction s of the way from a to b (rotation vector and
// translation each linear: small steps of a hand-held board).
RtCamBoard lerpPose(const RtCamBoard &a, const RtCamBoard &b, double s);

// Projects the board's inner corners through a camera (board order).
std::vector<cv::Point2f> projectBoard(const CameraModel &camera, const PatternSpec &pattern, const RtCamBoard &pose);
// The same through a lens model; a corner the model cannot project is NaN.
std::vector<cv::Point2f> projectBoard(const LensModel &lens, const PatternSpec &pattern, const RtCamBoard &pose);

struct PoseSetOptions {
	double minTiltDeg = 15.0;    // tilt of the board normal away from the optical axis
	double maxTiltDeg = 50.0;
	double maxRollDeg = 25.0;    // in-plane rotation
	double minCoverage = 0.15;   // board area (outer squares) / image area
	double maxCoverage = 0.45;
	double marginSquares = 1.0;  // the white border must stay in the image too
	double borderPx = 4.0;       // keep the board this far from the image edge
};

// A varied, well-conditioned set of poses: boards spread over the image
// (centre, edges and corners in turn), tilted in varying directions, all of
// the board (with its margin) inside the image. Deterministic for a seed.
std::vector<RtCamBoard> generatePoses(const CameraModel &camera, const PatternSpec &pattern, int count,
				     uint32_t seed, const PoseSetOptions &options = {});

// The same for a lens model: each board's centre on the ray of a pixel in
// the region's part of the image, the board facing the camera, then tilted
// and rolled; kept when its outline (with margin) projects inside the image.
// On a fisheye the corner boards sit far off the axis (65-74 degrees on a
// 200-degree lens). May return fewer poses when a region cannot take one.
std::vector<RtCamBoard> generatePoses(const LensModel &lens, const PatternSpec &pattern, int count, uint32_t seed,
				     const PoseSetOptions &options = {});

// Corners of the given poses with Gaussian pixel noise (sigma px), one
// observation per pose named "view<N>".
std::vector<ViewObservation> syntheticObservations(const CameraModel &camera, const PatternSpec &pattern,
						   const std::vector<RtCamBoard> &poses, double noiseSigma,
						   uint32_t seed);

} // namespace calibd
