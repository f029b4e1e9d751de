// Renders a hand-held calibration session for the daemon benchmark
// (bench_daemon_cameras.py) into a directory: a 9x6 chessboard (25 mm) held
// still at five poses spread over the image (hand jitter of a few hundredths of
// a pixel, fresh sensor noise each frame) and moved between them with motion
// blur, then the same path back, so that a looping replay never jumps. The
// board is in view in every frame. The lens is bench_detect's (900 px at
// 1280x720, mild barrel distortion), scaled with the image.
//
//   render_hand_held --size 1920x1080 --out DIR [--format jpg|png|pgm] [--quality 95]
//
// Frames are grey, f0000.jpg, ...; a file "complete" is written last, so a
// directory without it is rendered again.
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include <opencv2/imgcodecs.hpp>

#include "renderer.h"

using namespace calibd;

namespace {

constexpr int kPoses = 5;
constexpr int kHoldFrames = 15; // half a second at 30 fps
constexpr int kMoveFrames = 15;

struct Args {
	cv::Size size{ 1920, 1080 };
	std::string out;
	std::string format = "jpg";
	int quality = 95;
};

bool parseArgs(int argc, char **argv, Args *a)
{
	for (int i = 1; i + 1 < argc; i += 2) {
		const std::string k = argv[i], v = argv[i + 1];
		if (k == "--size" && std::sscanf(v.c_str(), "%dx%d", &a->size.width, &a->size.height) == 2)
			continue;
		if (k == "--out")
			a->out = v;
		else if (k == "--format" && (v == "jpg" || v == "png" || v == "pgm"))
			a->format = v;
		else if (k == "--quality")
			a->quality = std::atoi(v.c_str());
		else
			return false;
	}
	return !a->out.empty() && a->size.width > 0 && a->size.height > 0 && argc % 2 == 1;
}

// The session's poses, one a frame, and for a moving frame where the board is
// at the end of its exposure (a third of the way to the next frame's pose).
struct Step {
	RtCamBoard pose, end;
	bool moving = false;
};

std::vector<Step> sessionPath(const CameraModel &cam, const PatternSpec &pattern)
{
	const std::vector<RtCamBoard> anchors = generatePoses(cam, pattern, kPoses, 23);
	std::vector<Step> forwards;
	for (size_t a = 0; a < anchors.size(); ++a) {
		for (int i = 0; i < kHoldFrames; ++i) {
			// Hand jitter: tens of micro-radians and micrometres, under 0.1 px.
			RtCamBoard p = anchors[a];
			const double w = 2e-5 * std::sin(1.7 * i), t = 2e-5 * std::cos(2.3 * i);
			p.rvec += cv::Vec3d(w, -w, 0.5 * w);
			p.tvec += cv::Vec3d(t, 0.5 * t, 0.0);
			forwards.push_back({ p, p, false });
		}
		if (a + 1 == anchors.size())
			break;
		for (int i = 1; i <= kMoveFrames; ++i) {
			const double s = i / double(kMoveFrames + 1);
			forwards.push_back({ lerpPose(anchors[a], anchors[a + 1], s),
					     lerpPose(anchors[a], anchors[a + 1], s + 0.33 / (kMoveFrames + 1)), true });
		}
	}
	std::vector<Step> path = forwards;
	for (size_t i = forwards.size() - 1; i-- > 1;) {
		Step back = forwards[i];
		if (back.moving)
			back.end = lerpPose(forwards[i].pose, forwards[i - 1].pose, 0.33);
		path.push_back(back);
	}
	return path;
}

} // namespace

int main(int argc, char **argv)
{
	Args a;
	if (!parseArgs(argc, argv, &a)) {
		std::fprintf(stderr, "usage: render_hand_held --size WxH --out DIR [--format jpg|png|pgm] [--quality N]\n");
		return 2;
	}
	namespace fs = std::filesystem;
	fs::create_directories(a.out);
	fs::remove(fs::path(a.out) / "complete");
	const double s = a.size.height / 720.0;
	const CameraModel cam = CameraModel::fromOpenCv(
		cv::Matx33d(900.0 * s, 0.0, 0.5 * a.size.width + 2.3, 0.0, 903.5 * s, 0.5 * a.size.height - 1.3, 0.0, 0.0, 1.0),
		{ -0.08, 0.02, 0.0, 0.0, 0.0 }, a.size);
	std::string err;
	const PatternSpec pattern = *PatternSpec::parse("chessboard:9x6:0.025", &err);
	RenderOptions ro;
	ro.supersample = 2;
	ro.blurSigma = 0.6;
	ro.noiseSigma = 2.0;
	ro.motionSteps = 3;
	const Renderer renderer(cam, ro);
	const std::vector<Step> path = sessionPath(cam, pattern);
	const std::vector<int> params = a.format == "jpg" ? std::vector<int>{ cv::IMWRITE_JPEG_QUALITY, a.quality }
							  : std::vector<int>{};
	int inside = 0;
	for (size_t i = 0; i < path.size(); ++i) {
		const RenderedView v = renderer.render(pattern, path[i].pose, 11 + i, path[i].moving ? &path[i].end : nullptr);
		inside += v.cornersInside;
		char name[32];
		std::snprintf(name, sizeof(name), "f%04zu.%s", i, a.format.c_str());
		if (!cv::imwrite((fs::path(a.out) / name).string(), v.image, params)) {
			std::fprintf(stderr, "cannot write %s in %s\n", name, a.out.c_str());
			return 1;
		}
	}
	std::ofstream(fs::path(a.out) / "complete") << path.size() << " frames, " << inside << " with every corner inside\n";
	std::printf("%zu frames %dx%d (%s) in %s, %d with every corner inside\n", path.size(), a.size.width,
		    a.size.height, a.format.c_str(), a.out.c_str(), inside);
	return 0;
}
