#pragma once

// A rig's guidance toward a place and tilt: which board pose, seen whole by the
// reference and by the camera whose pose is least certain, would add the most to
// that camera's pose, and where that board is in each camera's picture.
#include <string>
#include <vector>

#include "rig_session.h"

namespace calibd {

// The tilt of the candidate boards, as the single camera's guidance's default.
inline constexpr double kRigGuidanceTiltDeg = 40.0;

// The next instant for `rig` (solved from `kept`, instant i of the solve being
// kept[i]): candidates as HypotheticalView's (9 regions of the reference's
// picture x 5 tilts at `distanceM`, each slid towards the centre until the
// whole board is in both pictures, 1.5 squares inside), the camera the one of
// `cameras` (c > 0) with the largest projection sigma. A candidate is scored
// by the sigma of that camera's pose it would leave: the information of every
// instant both saw on rt_cam_ref (the board's pose marginalized, the
// intrinsics held), the candidate's added, as the ratio to that without it
// times the sigma the solve reports. Candidates whose board centre lies on no
// kept board in either picture come first; those within duplicatePx of a kept
// instant in both are left out. Invalid when no candidate fits.
RigTarget guideRig(const PatternSpec &pattern, const RigCalibration &rig, const std::vector<RigInstant> &kept,
		   const std::vector<RigCameraStatus> &cameras, double distanceM, double duplicatePx);

// The board's outline at `target` in each camera (RigCameraStatus::targetOutline).
std::vector<std::vector<cv::Point2d>> rigTargetOutlines(const PatternSpec &pattern, const RigCalibration &rig,
							 const RigTarget &target);

// Each kept instant's board in camera `camera`: the convex outline of its corners.
std::vector<std::vector<cv::Point2d>> keptBoardOutlines(const std::vector<RigInstant> &kept, size_t camera);

// The sentence: where both cameras see it, the region, the tilt, the distance, the gain.
std::string rigTargetText(const RigTarget &target, const std::vector<std::string> &names);

} // namespace calibd
