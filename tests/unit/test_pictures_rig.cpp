// A rig's report (drawRigReport): the picture has its size, each camera is
// drawn where its pose puts it (read through the layout it returns, and the
// pixels there), and the drawing follows the poses.
#include <cmath>
#include <string>

#include <gtest/gtest.h>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgcodecs.hpp>

#include "pictures.h"

using namespace calibd;

namespace {

PatternSpec board()
{
	std::string error;
	return *PatternSpec::parse("chessboard:9x6:0.03", &error);
}

// Two cameras, the right one `rightFromLeft` from the reference, five kept boards.
RigCalibration rigWith(const RtCamBoard &rightFromLeft, double sigmaMm)
{
	RigCalibration rig;
	const CameraModel m = CameraModel::fromOpenCv(cv::Matx33d(600, 0, 319.5, 0, 600, 239.5, 0, 0, 1),
						      { 0, 0, 0, 0, 0 }, { 640, 480 });
	rig.cameras = { m, m };
	rig.rtCamRef = { RtCamBoard{ { 0, 0, 0 }, { 0, 0, 0 } }, rightFromLeft };
	const double s = sigmaMm / 1000.0;
	rig.rtCamRefSigma = { {}, { 1e-4, 2e-4, 1e-4, s, s / 2, 2 * s } };
	for (int i = 0; i < 5; ++i) {
		rig.rtRefBoard.push_back({ { 0.1 * i, 0.2, 0 }, { -0.2 + 0.05 * i, -0.1, 0.5 + 0.05 * i } });
		rig.instantSeen.push_back(true);
	}
	rig.rms = 0.12;
	rig.cornersUsed = 540;
	return rig;
}

bool background(const cv::Mat &img, cv::Point p)
{
	const cv::Vec3b c = img.at<cv::Vec3b>(p);
	return (c[0] == 255 && c[1] == 255 && c[2] == 255) || (c[0] == 245 && c[1] == 245 && c[2] == 245);
}

RigReportPicture draw(const RigCalibration &rig)
{
	static const std::string name = "front";
	static const std::vector<std::string> cameras = { "left", "right" }, status = { "state: collecting" };
	static const PatternSpec pattern = board();
	return drawRigReport({ name, cameras, pattern, rig, status });
}

} // namespace

TEST(RigReport, DrawsEachCameraWhereItsPosePutsIt)
{
	const RigCalibration near = rigWith({ { 0, 0.035, 0 }, { -0.12, 0, 0 } }, 0.05);
	const RigCalibration far = rigWith({ { 0, -0.2, 0 }, { -0.30, 0, 0.06 } }, 0.05);
	for (const RigCalibration *rig : { &near, &far }) {
		const RigReportPicture pic = draw(*rig);
		ASSERT_EQ(pic.image.size(), kRigReportSize);
		ASSERT_EQ(pic.cameraAt.size(), 2u);
		EXPECT_EQ(pic.boards, 5);
		EXPECT_GT(pic.sigmaMagnification, 1.0);
		for (const cv::Point &p : pic.cameraAt) {
			EXPECT_TRUE(pic.plot.contains(p)) << p;
			EXPECT_FALSE(background(pic.image, p)) << "nothing drawn at the camera at " << p;
		}
		// The right camera's centre in the reference: -R^T t, drawn x to the right and z up.
		cv::Matx33d R;
		cv::Rodrigues(rig->rtCamRef[1].rvec, R);
		const cv::Vec3d c = -(R.t() * rig->rtCamRef[1].tvec);
		const cv::Point d = pic.cameraAt[1] - pic.cameraAt[0];
		EXPECT_NEAR(d.x, c[0] * pic.pxPerMetre, 1.5);
		EXPECT_NEAR(-d.y, c[2] * pic.pxPerMetre, 1.5);
		// Between the two cameras, off the drawing, the plot stays blank.
		const cv::Point mid = (pic.cameraAt[0] + pic.cameraAt[1]) / 2 + cv::Point(0, 25);
		EXPECT_TRUE(background(pic.image, mid)) << mid;
		std::vector<uint8_t> png;
		ASSERT_TRUE(cv::imencode(".png", pic.image, png));
		EXPECT_EQ(cv::imdecode(png, cv::IMREAD_COLOR).size(), kRigReportSize);
	}
	const RigReportPicture a = draw(near), b = draw(far);
	EXPECT_GT(cv::norm(a.cameraAt[1] - b.cameraAt[1]), 20.0) << "the drawing does not follow the pose";
	double diff = cv::norm(a.image, b.image, cv::NORM_L1);
	EXPECT_GT(diff, 0.0);
}

// Without a covariance (sigmas NaN) no ellipse is drawn, and the picture says so.
TEST(RigReport, SaysWhenThereIsNoSigma)
{
	RigCalibration rig = rigWith({ { 0, 0, 0 }, { -0.12, 0, 0 } }, 0.05);
	rig.rtCamRefSigma[1].fill(NAN);
	const RigReportPicture pic = draw(rig);
	EXPECT_EQ(pic.sigmaMagnification, 0.0);
	bool said = false;
	for (const PictureText &t : pic.texts)
		said = said || t.text.find("no sigma") != std::string::npos;
	EXPECT_TRUE(said);
}
