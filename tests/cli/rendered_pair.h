#pragma once

// The rendered stereo pair the rig's end-to-end tests write as recordings: two
// lenses, the right camera 12 cm along x and turned by about 2 degrees.
#include <cstdio>
#include <filesystem>
#include <string>

#include <opencv2/imgcodecs.hpp>

#include "renderer.h"
#include "rig_calibration.h"

namespace calibd::test {

inline constexpr const char *kPairPattern = "chessboard:9x6:0.03";
inline const RtCamBoard kRightFromLeft{ cv::Vec3d(0.010, -0.035, 0.006), cv::Vec3d(-0.12, 0.002, 0.003) };

// Writes `count` instants into dir/left and dir/right (poses whole in both
// cameras), each `hold` times (the same image: a board held still), named
// cal00.png... (hold 1) or f000.png... (one name per frame). Returns the instants.
inline int writeStereoPair(const std::filesystem::path &dir, int count, int hold = 1)
{
	namespace fs = std::filesystem;
	const CameraModel left = CameraModel::fromOpenCv(cv::Matx33d(610.0, 0, 322.0, 0, 608.0, 241.0, 0, 0, 1),
							 { -0.21, 0.05, 0.0004, -0.0003, 0.0 }, { 640, 480 });
	const CameraModel right = CameraModel::fromOpenCv(cv::Matx33d(596.0, 0, 316.5, 0, 597.5, 244.0, 0, 0, 1),
							  { -0.18, 0.03, -0.0002, 0.0005, 0.0 }, { 640, 480 });
	std::string error;
	const PatternSpec pattern = *PatternSpec::parse(kPairPattern, &error);
	RenderOptions ro;
	ro.noiseSigma = 2.0;
	ro.blurSigma = 0.6;
	const Renderer rl(left, ro), rr(right, ro);
	fs::create_directories(dir / "left");
	fs::create_directories(dir / "right");
	PoseSetOptions po;
	po.maxCoverage = 0.35;
	int written = 0, frame = 0;
	uint64_t seed = 1;
	for (const RtCamBoard &pose : generatePoses(left, pattern, count + 10, 7, po)) {
		const RenderedView l = rl.render(pattern, pose, ++seed);
		const RenderedView r = rr.render(pattern, composePoses(kRightFromLeft, pose), ++seed);
		if (!l.cornersInside || !r.cornersInside)
			continue;
		for (int h = 0; h < hold; ++h, ++frame) {
			char name[32];
			snprintf(name, sizeof(name), hold == 1 ? "cal%02d.png" : "f%03d.png", hold == 1 ? written : frame);
			cv::imwrite((dir / "left" / name).string(), l.image);
			cv::imwrite((dir / "right" / name).string(), r.image);
		}
		if (++written == count)
			break;
	}
	return written;
}

} // namespace calibd::test
