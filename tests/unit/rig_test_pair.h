#pragma once

// The rendered stereo pair the rig's start and warm-start tests share: a 9x6
// board of 25 mm squares, two 640x480 cameras of different lenses 12 cm apart.
#include <vector>

#include "camera_model.h"
#include "pattern.h"
#include "rig_calibration.h"

namespace calibd::testing {

inline PatternSpec rigTestBoard()
{
	PatternSpec p;
	p.cols = 9;
	p.rows = 6;
	p.squareSize = 0.025;
	return p;
}

inline std::vector<CameraModel> rigTestTruth()
{
	return { CameraModel::fromOpenCv(LensKind::OpenCv5, cv::Matx33d(610.0, 0, 322.0, 0, 608.0, 241.0, 0, 0, 1),
					 { -0.21, 0.05, 0.0004, -0.0003, 0.0 }, { 640, 480 }),
		 CameraModel::fromOpenCv(LensKind::OpenCv5, cv::Matx33d(596.0, 0, 316.5, 0, 597.5, 244.0, 0, 0, 1),
					 { -0.18, 0.03, -0.0002, 0.0005, 0.0 }, { 640, 480 }) };
}

inline const RtCamBoard kRigTestRightFromLeft{ cv::Vec3d(0.010, -0.035, 0.006), cv::Vec3d(-0.12, 0.002, 0.003) };

} // namespace calibd::testing
