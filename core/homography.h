#pragma once

#include <optional>
#include <vector>

#include <opencv2/core/matx.hpp>
#include <opencv2/core/types.hpp>

namespace calibd {

// Homography H with image ~ H * (X, Y, 1), by the Hartley-normalized DLT over all
// correspondences (the seed's L h = 0, h the right singular vector of the
// smallest singular value). Needs >= 4 points in general position; returns
// nullopt for fewer, for non-finite input or a rank-deficient system.
std::optional<cv::Matx33d> estimateHomography(const std::vector<cv::Point2d> &board,
					      const std::vector<cv::Point2d> &image);

} // namespace calibd
