// The check of a saved calibration against new views: the same lens holds
// (on every pose set drawn, not only one), a lens whose focal length or
// distortion moved is found moved, and a Kalibr camchain is read as the
// calibration to check (stricter without a covariance, and saying so).
#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>
#include <fstream>

#include "calibration_check.h"
#include "camchain_io.h"
#include "renderer.h"

using namespace calibd;

namespace {

PatternSpec board()
{
	PatternSpec p;
	p.cols = 9;
	p.rows = 6;
	p.squareSize = 0.025;
	return p;
}

CameraModel mildLens(double fScale = 1.0, double k1 = -0.05)
{
	return CameraModel::fromOpenCv(LensKind::OpenCv5,
				       cv::Matx33d(520.0 * fScale, 0.0, 321.4, 0.0, 519.0 * fScale, 238.7, 0.0, 0.0, 1.0),
				       { k1, 0.01, 0.0006, -0.0004, 0.0 }, { 640, 480 });
}

std::vector<ViewObservation> views(const CameraModel &lens, uint32_t seed, int count = 12)
{
	const auto poses = generatePoses(lens, board(), count, seed);
	return syntheticObservations(lens, board(), poses, 0.1, seed + 100);
}

Calibration savedCalibration(bool fixK3 = false)
{
	CalibratorOptions o;
	o.fixK3 = fixK3; // as for Kalibr's radtan
	CalibrationError err;
	const auto c = Calibrator(o).calibrate(board(), { 640, 480 }, views(mildLens(), 1, 16), &err);
	EXPECT_TRUE(c) << err.message;
	return c ? *c : Calibration{};
}

void print(const char *what, const CalibrationCheck &c)
{
	printf("%-12s %-9s rms %.3f under saved / %.3f own, diff %.3f px, %.2f sigma\n", what,
	       checkVerdictName(c.verdict), c.rmsUnderSaved, c.rmsFree, c.meanDiffPx, c.sigmas);
}

} // namespace

TEST(CalibrationCheck, TheSameLensHoldsOnEveryPoseSet)
{
	const Calibration saved = savedCalibration();
	const Calibrator calibrator{ CalibratorOptions{} };
	for (uint32_t seed = 2; seed < 10; ++seed) {
		const CalibrationCheck c = checkCalibration(saved, calibrator, board(), views(mildLens(), seed));
		print("same lens", c);
		EXPECT_EQ(c.verdict, CheckVerdict::Holds) << c.reason;
		EXPECT_TRUE(c.predicted);
		EXPECT_LT(c.sigmas, 2.5) << "a difference the uncertainty explains";
		EXPECT_TRUE(c.savedCovariance);
		EXPECT_EQ(c.views, 12);
		EXPECT_EQ(c.perViewRms.size(), 12u);
		EXPECT_LT(c.rmsUnderSaved, 1.25 * c.rmsFree) << "the saved model fits as well as the views' own";
		EXPECT_NE(c.reason.find("holds"), std::string::npos);
	}
}

TEST(CalibrationCheck, AMovedLensIsFoundMoved)
{
	const Calibration saved = savedCalibration();
	const Calibrator calibrator{ CalibratorOptions{} };
	struct Case {
		const char *name;
		CameraModel lens;
	};
	for (const Case &k : { Case{ "focus +1%", mildLens(1.01) }, Case{ "k1 -0.05>-0.08", mildLens(1.0, -0.08) } })
		for (uint32_t seed = 2; seed < 6; ++seed) {
			const CalibrationCheck c = checkCalibration(saved, calibrator, board(), views(k.lens, seed));
			print(k.name, c);
			EXPECT_EQ(c.verdict, CheckVerdict::Moved) << k.name << ": " << c.reason;
			EXPECT_GT(c.sigmas, 3.0);
			EXPECT_GT(c.rmsUnderSaved, c.rmsFree);
			EXPECT_NE(c.reason.find("moved"), std::string::npos);
		}
}

TEST(CalibrationCheck, KalibrCamchainIsReadAsTheCalibrationToCheck)
{
	const Calibration saved = savedCalibration(true);
	std::vector<CamchainCamera> chain(2);
	chain[0].model = chain[1].model = saved.model;
	chain[1].tCnCnm1 = RtCamBoard{};
	std::string why;
	const auto text = renderCamchain(chain, nullptr, &why);
	ASSERT_TRUE(text) << why;
	const std::string path = (std::filesystem::temp_directory_path() / "calibd_check_camchain.yaml").string();
	std::ofstream(path) << *text;

	std::string err;
	const auto read = readCalibrationToCheck(path, 1, &err);
	ASSERT_TRUE(read) << err;
	EXPECT_EQ(read->model.fx(), saved.model.fx());
	EXPECT_TRUE(read->covariance.empty());
	const CalibrationCheck c = checkCalibration(*read, Calibrator(CalibratorOptions{}), board(), views(mildLens(), 3));
	print("camchain", c);
	EXPECT_TRUE(c.predicted);
	EXPECT_FALSE(c.savedCovariance);
	EXPECT_NE(c.reason.find("the new views' alone"), std::string::npos) << c.reason;
	EXPECT_EQ(c.verdict, CheckVerdict::Holds) << c.reason;

	EXPECT_FALSE(readCalibrationToCheck(path, 2, &err));
	EXPECT_NE(err.find("cam2"), std::string::npos) << err;
	EXPECT_FALSE(readCalibrationToCheck("/nonexistent/cal.yaml", 0, &err));
	EXPECT_NE(err.find("/nonexistent/cal.yaml"), std::string::npos) << err;
	std::ofstream(path) << "%YAML:1.0\n---\nimage_width: -3\n";
	EXPECT_FALSE(readCalibrationToCheck(path, 0, &err));
	EXPECT_NE(err.find(path), std::string::npos) << err;
	std::filesystem::remove(path);
}
