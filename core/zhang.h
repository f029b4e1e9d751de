#pragma once

#include <optional>
#include <string>
#include <vector>

#include <opencv2/core/matx.hpp>

#include "calibration.h"

namespace calibd {

// Zhang's closed form: K from the r1 ⟂ r2, |r1| = |r2| constraints every
// homography puts on B = K^-T K^-1 (seed eqs. 14-15). With fixSkew the s = 0
// constraint is added (2 views suffice). Returns nullopt with a reason when the
// views are degenerate (B not positive definite, all boards parallel, ...).
std::optional<cv::Matx33d> zhangIntrinsics(const std::vector<cv::Matx33d> &homographies, bool fixSkew,
					   std::string *error);

// Board pose from a homography and K: [r1 r2 t] = λ K^-1 H, r3 = r1 x r2, R made
// orthonormal (nearest rotation by SVD), board in front of the camera (t_z > 0).
RtCamBoard poseFromHomography(const cv::Matx33d &K, const cv::Matx33d &H);

} // namespace calibd
