#pragma once

// The files a rig's users load as they are: OpenCV FileStorage (each camera's
// intrinsics and pose in the rig with its standard deviations; for each camera
// paired with the reference R T E F as cv::stereoCalibrate returns them, and the
// rectification R1 R2 P1 P2 Q as cv::stereoRectify, or cv::fisheye::stereoRectify
// for a fisheye pair, gives them), ROS camera_info with the pair's rectification
// (as ROS's stereo calibrator writes them) and Kalibr's camchain.yaml.
#include <optional>
#include <string>
#include <vector>

#include <opencv2/core/mat.hpp>

#include "camchain_io.h"
#include "rig_calibration.h"

namespace calibd {

// The rectification of camera `camera` with the reference (camera 0): cv::stereoRectify's
// outputs; R1/P1 the reference's, R2/P2 the camera's. nullopt when the two cameras'
// lens kinds differ (one rectification model cannot serve both), for ds and eucm
// (OpenCV rectifies neither) or for camera 0.
struct StereoRectification {
	cv::Mat R, T, E, F;         // X_cam = R X_ref + T (stereoCalibrate's), E = [T]x R, F on pixels
	cv::Mat R1, R2, P1, P2, Q;  // stereoRectify's (zero alpha: valid pixels only)
};
std::optional<StereoRectification> rectifyWithReference(const RigCalibration &rig, int camera);

// The rig as OpenCV FileStorage YAML: `cameras` names and, per camera i,
// `camera_i_matrix`, `camera_i_distortion`, `camera_i_model`, `camera_i_R`,
// `camera_i_T` (rt_cam_ref as a matrix and a vector), `camera_i_sigma_rotation_deg`,
// `camera_i_sigma_translation_mm`; per camera i >= 1 paired with the reference,
// `pair_i_R T E F R1 R2 P1 P2 Q`; with `M1 D1 M2 D2 R T E F R1 R2 P1 P2 Q` of the
// first pair at the top level as OpenCV's samples write a stereo file.
std::string renderRigOpenCv(const RigCalibration &rig, const std::vector<std::string> &names);

// ROS camera_info of camera `camera` of a stereo pair with the reference: its
// intrinsics, and `rectification_matrix` / `projection_matrix` from the pair's
// rectification (for the reference itself, its pair with camera 1).
std::optional<std::string> renderRosStereoCamera(const RigCalibration &rig, const std::vector<std::string> &names,
						  int camera);

// Writes the rig's files, each atomically: the OpenCV file at `path`, and beside
// it (the same name without its extension) `.camchain.yaml` and each camera's
// `.NAME.ros.yaml`. A file the rig has no form for (no camchain for the rational
// model, no ROS pair across lens kinds) is not written and is said in *notes,
// and so is each k3 the camchain drops, with its cost (camchain_io.h).
// False with the reason in *why when a file cannot be written.
bool writeRigFiles(const std::string &path, const RigCalibration &rig, const std::vector<std::string> &names,
		   std::vector<std::string> *notes, std::string *why);

} // namespace calibd
