#pragma once

// Kalibr's camchain.yaml, written and read: one key per camera (cam0, cam1,
// ...), each with camera_model, intrinsics, distortion_model,
// distortion_coeffs, resolution, rostopic and, for camN with N >= 1,
// T_cn_cnm1 (4x4 rows: camera N-1's coordinates into camera N's; a chain, not
// a star). calibd's lens kinds map to Kalibr's names as kalibrModelNames()
// says. Kalibr's radtan has k1 k2 p1 p2 and no k3: an opencv5 camera's k3 is
// dropped, and what that costs (droppedK3CostPx) is said in a warning and in
// a comment in the file, so the user sees whether the Kalibr file is good enough.
#include <optional>
#include <string>
#include <vector>

#include "calibration.h"
#include "camera_model.h"
#include "rig_calibration.h"

namespace calibd {

// One camera of a camchain.
struct CamchainCamera {
	CameraModel model;                  // skew 0; opencv5 read from radtan has k3 = 0
	std::string rostopic;               // "" = none
	std::optional<RtCamBoard> tCnCnm1;  // cam1..: camera n-1's coordinates into camera n's
};

// A YAML flow list of numbers with 17 significant digits ("[1, 2.5]"): every
// bit of each double, as the camchain and the rig's ROS files write them.
std::string yamlNumberList(const std::vector<double> &v);

// Kalibr's camera_model and distortion_model of a lens kind; false (and
// nothing set) for a kind Kalibr has no name for (opencv8, the rational model).
bool kalibrModelNames(LensKind kind, std::string *cameraModel, std::string *distortionModel);

// How far an opencv5 camera's pixels move when its k3 is dropped: the largest
// distance, over a grid of pixels covering the image, between a pixel and the
// projection without k3 of the ray the model with k3 gives it. 0 for other
// kinds and for k3 = 0.
double droppedK3CostPx(const CameraModel &model);

// The cameras as camchain.yaml. nullopt with *why when a camera has no Kalibr
// form; each dropped k3 adds a warning (camera, k3, cost) to *warnings (optional).
std::optional<std::string> renderCamchain(const std::vector<CamchainCamera> &cameras,
					   std::vector<std::string> *warnings, std::string *why);

// A rig's cameras as a chain, rostopic /NAME/image_raw (NAME cam<i> past `names`).
std::vector<CamchainCamera> camchainOfRig(const RigCalibration &rig, const std::vector<std::string> &names);
// renderCamchain(camchainOfRig(rig, names)).
std::optional<std::string> renderKalibrCamchain(const RigCalibration &rig, const std::vector<std::string> &names,
						 std::string *why, std::vector<std::string> *warnings = nullptr);

// Renders and writes atomically; nothing is written when a camera has no Kalibr
// form or the file cannot be written (false, *why).
bool writeCamchain(const std::string &path, const std::vector<CamchainCamera> &cameras,
		   std::vector<std::string> *warnings, std::string *why);

// Parses a camchain as Kalibr writes it (cam0, cam1, ... in order; other keys,
// such as cam_overlaps or T_cam_imu, ignored). Refuses, with the file, the key
// and what is wrong in *error: a camera_model or distortion_model calibd cannot
// take (omni; fov; ds or eucm with a distortion on top), the wrong number of intrinsics or coefficients,
// sizes that are not positive, a T_cn_cnm1 that is no 4x4 rigid transform.
std::optional<std::vector<CamchainCamera>> parseCamchain(const std::string &text, const std::string &file,
							  std::string *error);
std::optional<std::vector<CamchainCamera>> readCamchain(const std::string &path, std::string *error);

} // namespace calibd
