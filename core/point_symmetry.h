#pragma once

#include <opencv2/core/mat.hpp>
#include <opencv2/core/types.hpp>

namespace calibd {

// How well the image around a point is point symmetric (see fitPointSymmetry).
struct PointSymmetry {
	// sum (I(c+d) - I(c-d))^2 / sum ((I(c+d) - m)^2 + (I(c-d) - m)^2) over the
	// sampled offsets d, m their mean: 0 about a centre of symmetry, about 1
	// for unrelated halves, 2 across a straight edge.
	double asymmetry = 2.0;
	// Standard deviation of the samples (grey levels): no contrast, no corner.
	double contrast = 0.0;
	// Smallest over largest eigenvalue of the fit's normal matrix: near 0 where
	// the image is symmetric about every point of a line (a thin straight bar).
	double conditioning = 0.0;
	int samples = 0;
};

// A chessboard corner is a centre of point symmetry of the image: the squares
// at +d and -d have one colour, and blur (defocus included) keeps that. So are
// a ChArUco corner's surroundings out to the markers' first row of bits. This
// moves *at (Gauss-Newton on the 2 coordinates) to the point about which the
// image is most nearly symmetric over the region {dirP u + dirQ v : u^2 + v^2
// <= radius^2} (dirP, dirQ: image px per board unit along the board's axes,
// radius in board units). Unlike a saddle model it needs no white quadrant
// wider than the blur.
// Perspective breaks the symmetry in the image: the board offset that maps
// to d on one side maps to -d/(1 - g.d) on the other, with g the image's
// perspective gradient at the corner (1/px; see perspectiveGradient). The
// samples are paired so, the centre unbiased on a board seen at a slant; g = 0
// pairs c + d with c - d (an affine view). False (*at left) when the region does not fit in the
// image, the fit moves *at farther than maxMovePx, or does not converge;
// `fit` then still says how symmetric the image is where it stopped.
bool fitPointSymmetry(const cv::Mat &grey, cv::Point2d dirP, cv::Point2d dirQ, cv::Vec2d perspective,
		      double radius, double maxMovePx, cv::Point2f *at, PointSymmetry *fit);

// The perspective gradient g at board point b of the homography H (board
// plane to image): H(b + x) - H(b) = J x / (1 + g.(J x)) for every offset x,
// with J the Jacobian of H at b. Zero where H is singular there.
cv::Vec2d perspectiveGradient(const cv::Matx33d &H, cv::Point2d b);

} // namespace calibd
