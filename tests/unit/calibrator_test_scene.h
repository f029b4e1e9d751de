#pragma once

// The scene the calibrator's tests share: a 9x6 board of 25 mm squares seen
// by a 1280x720 camera of the 5-coefficient model, its poses and corners
// drawn by the renderer's generator.
#include <cstdint>
#include <string>
#include <vector>

#include "camera_model.h"
#include "pattern.h"
#include "renderer.h"

namespace calibd::testing {

inline PatternSpec board96()
{
	std::string why;
	return *PatternSpec::parse("chessboard:9x6:0.025", &why);
}

inline CameraModel trueCamera()
{
	return CameraModel::fromOpenCv(cv::Matx33d(900.0, 0.0, 642.3, 0.0, 903.5, 358.7, 0.0, 0.0, 1.0),
				       { -0.25, 0.08, 0.0012, -0.0007, -0.01 }, { 1280, 720 });
}

struct Scene {
	CameraModel camera = trueCamera();
	PatternSpec pattern = board96();
	std::vector<RtCamBoard> poses;
	std::vector<ViewObservation> views;
};

inline Scene makeScene(int nViews, double noise, uint32_t seed, uint32_t noiseSeed = 100)
{
	Scene s;
	s.poses = generatePoses(s.camera, s.pattern, nViews, seed);
	s.views = syntheticObservations(s.camera, s.pattern, s.poses, noise, noiseSeed);
	return s;
}

} // namespace calibd::testing
