#include <algorithm>
#include <cmath>
#include <iostream>

#include <gtest/gtest.h>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

#include "renderer.h"

using namespace calibd;

namespace {

PatternSpec board(int cols, int rows, double square)
{
	PatternSpec p;
	p.cols = cols;
	p.rows = rows;
	p.squareSize = square;
	return p;
}

LensModel makeModel(LensKind kind, const cv::Matx33d &K, const std::vector<double> &d, cv::Size size)
{
	std::string error;
	const std::optional<LensModel> m = LensModel::create(kind, K, d, size, &error);
	EXPECT_TRUE(m) << error;
	return m ? *m : LensModel{};
}

// 800x600, about 200 degrees across the diagonal (the image corners see 97
// degrees off the axis).
LensModel fisheye200()
{
	return makeModel(LensKind::Fisheye, { 280.0, 0.0, 399.5, 0.0, 280.5, 299.5, 0.0, 0.0, 1.0 },
			 { 0.012, -0.002, 0.0002, -0.00001 }, { 800, 600 });
}

cv::Matx33d rotation(const cv::Vec3d &rvec)
{
	cv::Matx33d R;
	cv::Rodrigues(rvec, R);
	return R;
}

// A board whose centre lies on the ray of `pixel`, `distance` metres away,
// facing the camera, then tilted by `tilt` (angle-axis in board axes).
RtCamBoard boardOnRay(const LensModel &lens, const PatternSpec &pattern, cv::Point2d pixel, double distance,
		     const cv::Vec3d &tilt)
{
	cv::Vec3d d;
	EXPECT_TRUE(lens.unproject(pixel, &d));
	const cv::Vec3d e1 = cv::normalize(cv::Vec3d(0, 1, 0).cross(d));
	const cv::Vec3d e2 = d.cross(e1);
	const cv::Matx33d R0(e1[0], e2[0], d[0], e1[1], e2[1], d[1], e1[2], e2[2], d[2]);
	const cv::Matx33d R = R0 * rotation(tilt);
	const cv::Vec3d centre((pattern.cols - 1) * pattern.squareSize / 2.0, (pattern.rows - 1) * pattern.squareSize / 2.0,
			       0.0);
	RtCamBoard pose;
	cv::Rodrigues(R, pose.rvec);
	pose.tvec = d * distance - R * centre;
	return pose;
}

// Largest distance between found and true corners (either order: the
// detector may start from the other end of a symmetric board); +inf when
// the board is not found.
double detectionError(const cv::Mat &image, const PatternSpec &pattern, const std::vector<cv::Point2f> &truth)
{
	std::vector<cv::Point2f> found;
	if (!cv::findChessboardCorners(image, pattern.size(), found,
				       cv::CALIB_CB_ADAPTIVE_THRESH | cv::CALIB_CB_NORMALIZE_IMAGE))
		return std::numeric_limits<double>::infinity();
	cv::cornerSubPix(image, found, { 5, 5 }, { -1, -1 },
			 cv::TermCriteria(cv::TermCriteria::EPS + cv::TermCriteria::COUNT, 100, 1e-4));
	double forward = 0.0, backward = 0.0;
	for (size_t i = 0; i < truth.size(); ++i) {
		forward = std::max(forward, double(cv::norm(found[i] - truth[i])));
		backward = std::max(backward, double(cv::norm(found[truth.size() - 1 - i] - truth[i])));
	}
	return std::min(forward, backward);
}

RenderOptions sharp()
{
	RenderOptions o;
	o.supersample = 8; // corners to ~0.01 px
	o.blurSigma = 0.6;
	return o;
}

} // namespace

TEST(LensRender, Opencv5LensRendersAsTheCameraModel)
{
	const cv::Matx33d K(901.0, 0.0, 643.2, 0.0, 899.2, 357.6, 0.0, 0.0, 1.0);
	const std::vector<double> d = { -0.25, 0.08, 0.0008, -0.0005, 0.01 };
	const CameraModel camera = CameraModel::fromOpenCv(K, { d[0], d[1], d[2], d[3], d[4] }, { 1280, 720 });
	const LensModel lens = makeModel(LensKind::OpenCv5, K, d, { 1280, 720 });
	const PatternSpec pattern = board(9, 6, 0.025);
	const Renderer a(camera), b(lens);
	ASSERT_NE(b.lens(), nullptr);
	EXPECT_EQ(a.lens(), nullptr);
	EXPECT_EQ(b.camera().imageSize, camera.imageSize);
	for (const RtCamBoard &pose : generatePoses(camera, pattern, 3, 5)) {
		const RenderedView va = a.render(pattern, pose), vb = b.render(pattern, pose);
		cv::Mat diff;
		cv::absdiff(va.image, vb.image, diff);
		double maxDiff;
		cv::minMaxLoc(diff, nullptr, &maxDiff);
		// The two undistort by different iterations: rays that differ in the
		// last bits can put a sample on the other side of an edge, a change
		// of one sample's weight in a few pixels.
		const RenderOptions &o = a.options();
		EXPECT_LE(maxDiff, std::ceil(double(o.white - o.black) / (o.supersample * o.supersample)));
		EXPECT_LT(cv::countNonZero(diff), 20);
		ASSERT_EQ(va.corners.size(), vb.corners.size());
		for (size_t i = 0; i < va.corners.size(); ++i)
			EXPECT_LE(cv::norm(va.corners[i] - vb.corners[i]), 1e-3);
		EXPECT_TRUE(vb.cornersInside);
	}
}

TEST(LensRender, EachModelRendersADetectableBoard)
{
	const std::vector<LensModel> lenses = {
		makeModel(LensKind::OpenCv5, { 700, 0, 399.5, 0, 702, 299.5, 0, 0, 1 }, { -0.3, 0.1, 0.001, -0.0005, -0.02 },
			  { 800, 600 }),
		makeModel(LensKind::OpenCv8, { 610, 0, 401, 0, 612, 298, 0, 0, 1 },
			  { 2.1, 0.55, 0.0006, -0.0003, 0.012, 2.45, 1.1, 0.09 }, { 800, 600 }),
		fisheye200(),
	};
	const PatternSpec pattern = board(7, 5, 0.03);
	for (const LensModel &lens : lenses) {
		SCOPED_TRACE(lensKindName(lens.kind));
		const Renderer renderer(lens, sharp());
		const RtCamBoard pose = boardOnRay(lens, pattern, { 430, 280 }, 0.55, { 0.35, -0.25, 0.1 });
		const RenderedView view = renderer.render(pattern, pose);
		ASSERT_TRUE(view.cornersInside);
		EXPECT_EQ(view.corners, projectBoard(lens, pattern, pose));
		const double error = detectionError(view.image, pattern, view.corners);
		std::cout << lensKindName(lens.kind) << ": corners found within " << error << " px\n";
		EXPECT_LE(error, 0.1);
	}
}

TEST(LensRender, FisheyeBoardNearTheImageCorner)
{
	const LensModel lens = fisheye200();
	// At least 180 degrees across the diagonal: the image corners look backwards.
	cv::Vec3d ray;
	ASSERT_TRUE(lens.unproject({ -0.5, -0.5 }, &ray));
	ASSERT_LT(ray[2], 0.0);
	ASSERT_TRUE(lens.unproject({ 799.5, 599.5 }, &ray));
	ASSERT_LT(ray[2], 0.0);

	const PatternSpec pattern = board(7, 5, 0.03);
	const Renderer renderer(lens, sharp());
	const RtCamBoard pose = boardOnRay(lens, pattern, { 150, 120 }, 0.45, { 0.0, 0.0, 0.3 });
	const RenderedView view = renderer.render(pattern, pose);
	ASSERT_TRUE(view.cornersInside);
	// The board reaches far off the axis: its outermost corner is beyond 70 degrees.
	double maxTheta = 0.0;
	for (const cv::Point2f &c : view.corners) {
		ASSERT_TRUE(lens.unproject(c, &ray));
		maxTheta = std::max(maxTheta, std::acos(ray[2]));
	}
	EXPECT_GT(maxTheta * 180.0 / CV_PI, 70.0);
	const double error = detectionError(view.image, pattern, view.corners);
	std::cout << "board out to " << maxTheta * 180.0 / CV_PI << " degrees: corners found within " << error
		  << " px\n";
	EXPECT_LE(error, 0.1);
}

TEST(LensRender, FisheyeRendersBeyondNinetyDegrees)
{
	// A board beside the camera, seen only through the image corner (97
	// degrees off the axis): its squares fill the corner of the image.
	const LensModel lens = fisheye200();
	const PatternSpec pattern = board(5, 4, 0.05);
	RenderOptions options;
	options.marginSquares = 0.0;
	const Renderer renderer(lens, options);
	const RtCamBoard pose = boardOnRay(lens, pattern, { 8, 6 }, 0.4, { 0.0, 0.0, 0.0 });
	const RenderedView view = renderer.render(pattern, pose);
	const cv::Mat patch = view.image(cv::Rect(0, 0, 24, 24));
	int dark = 0, light = 0;
	for (int j = 0; j < patch.rows; ++j)
		for (int i = 0; i < patch.cols; ++i) {
			dark += patch.at<uint8_t>(j, i) <= options.black + 5;
			light += patch.at<uint8_t>(j, i) >= options.white - 5;
		}
	EXPECT_GT(dark, 50);
	EXPECT_GT(light, 50);
	// Those pixels' rays point behind the image plane.
	cv::Vec3d ray;
	ASSERT_TRUE(lens.unproject({ 12, 12 }, &ray));
	EXPECT_LT(ray[2], 0.0);
	// And the same board is invisible to a pinhole of the same focal length.
	const Renderer pinhole(LensModel::fromPinhole(LensKind::OpenCv5, lens.cameraMatrix(), lens.imageSize), options);
	const cv::Mat flat = pinhole.render(pattern, pose).image(cv::Rect(0, 0, 24, 24));
	EXPECT_EQ(cv::countNonZero(flat != options.background), 0);
}

TEST(LensRender, PosesForALensReachTheImageCorners)
{
	const LensModel lens = fisheye200();
	const PatternSpec pattern = board(7, 5, 0.03);
	const std::vector<RtCamBoard> poses = generatePoses(lens, pattern, 9, 3);
	ASSERT_EQ(poses.size(), 9u);
	const double W = lens.imageSize.width, H = lens.imageSize.height;
	for (size_t n = 0; n < poses.size(); ++n) {
		const std::vector<cv::Point2f> corners = projectBoard(lens, pattern, poses[n]);
		double maxTheta = 0.0;
		cv::Point2d mean(0, 0);
		for (const cv::Point2f &c : corners) {
			ASSERT_TRUE(c.x >= 0.0f && c.y >= 0.0f && c.x <= W - 1 && c.y <= H - 1) << n << " " << c;
			cv::Vec3d ray;
			ASSERT_TRUE(lens.unproject(c, &ray));
			maxTheta = std::max(maxTheta, std::acos(ray[2]) * 180.0 / CV_PI);
			mean += cv::Point2d(c) / double(corners.size());
		}
		std::cout << "pose " << n << ": centre " << mean << ", out to " << maxTheta << " degrees\n";
		if (n >= 1 && n <= 4) {
			// The corner regions: the board in that quadrant, far off the axis.
			EXPECT_GT(maxTheta, 60.0) << n;
			const bool left = n == 1 || n == 4, top = n == 1 || n == 3;
			EXPECT_EQ(mean.x < W / 2, left) << n;
			EXPECT_EQ(mean.y < H / 2, top) << n;
		}
	}
}

// A textured board (ChArUco, AprilGrid) renders to the same image with the
// shortcut for pixels whose samples all fall on one shade (or off the board)
// as with every sample taken: still and moving, pinhole and fisheye.
TEST(LensRender, TexturedBoardsRenderAsWithEverySample)
{
	const CameraModel pinhole = CameraModel::fromOpenCv(
		LensKind::OpenCv5, cv::Matx33d(520, 0, 320, 0, 519, 240, 0, 0, 1), { -0.28, 0.09, 0.0, 0.0, 0.0 }, { 640, 480 });
	RenderOptions ro;
	ro.supersample = 4;
	ro.motionSteps = 4;
	ro.blurSigma = 0.5;
	ro.noiseSigma = 2.0;
	RenderOptions every = ro;
	every.adaptive = false;
	std::string error;
	for (const char *spec : { "charuco:10x7:0.025:0.018:DICT_4X4_50", "aprilgrid:4x3:0.04:0.3" }) {
		const auto p = PatternSpec::parse(spec, &error);
		ASSERT_TRUE(p) << error;
		const BoardImage texture = drawBoard(*p, 96);
		RtCamBoard pose, end;
		pose.rvec = cv::Vec3d(0.3, -0.2, 0.05);
		pose.tvec = cv::Vec3d(-0.1, -0.08, 0.45);
		end = pose;
		end.tvec += cv::Vec3d(0.004, 0.002, 0.0);
		for (const bool fish : { false, true }) {
			const Renderer fast = fish ? Renderer(fisheye200(), ro) : Renderer(pinhole, ro);
			const Renderer slow = fish ? Renderer(fisheye200(), every) : Renderer(pinhole, every);
			for (const RtCamBoard *to : { static_cast<const RtCamBoard *>(nullptr), static_cast<const RtCamBoard *>(&end) }) {
				const auto draw = [&](const Renderer &r) {
					return p->isAprilgrid() ? r.render(*p, pose, 7, to) : r.renderTexture(texture, *p, pose, 7, to);
				};
				const cv::Mat a = draw(fast).image, b = draw(slow).image;
				ASSERT_EQ(a.size(), b.size());
				EXPECT_EQ(cv::countNonZero(a != b), 0) << spec << (fish ? " fisheye" : " pinhole") << (to ? " moving" : "");
				EXPECT_GT(cv::countNonZero(a < 100), 1000) << "the board is in view";
			}
		}
	}
}
