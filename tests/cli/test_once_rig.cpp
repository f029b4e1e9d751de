// calibd --once --rig end to end: a rendered stereo pair written as stills in two
// folders (the same instant, the same name), calibrated together; the files it
// writes load as OpenCV's, Kalibr's and ROS's readers load them; bad rigs are
// refused with a reason.
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sys/wait.h>
#include <unistd.h>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgcodecs.hpp>
#include <yaml-cpp/yaml.h>

#include "rendered_pair.h"

namespace fs = std::filesystem;
using namespace calibd;

namespace {

struct RunResult {
	int exitCode = -1;
	std::string out, err;
};

std::string readFile(const fs::path &p)
{
	std::ifstream in(p, std::ios::binary);
	return { std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>() };
}

RunResult runCalibd(const std::string &args, const fs::path &tmp)
{
	const fs::path out = tmp / "stdout", err = tmp / "stderr";
	const std::string cmd = std::string(CALIBD_BINARY) + " " + args + " >" + out.string() + " 2>" + err.string();
	const int status = std::system(cmd.c_str());
	return { WIFEXITED(status) ? WEXITSTATUS(status) : -1, readFile(out), readFile(err) };
}

const char *kPattern = test::kPairPattern;
using test::kRightFromLeft;

int writeStereoStills(const fs::path &dir, int count)
{
	return test::writeStereoPair(dir, count);
}

class OnceRig : public ::testing::Test {
protected:
	void SetUp() override
	{
		tmp_ = fs::temp_directory_path() / ("calibd-rig-" + std::to_string(::getpid()) + "-" +
						    ::testing::UnitTest::GetInstance()->current_test_info()->name());
		fs::remove_all(tmp_);
		fs::create_directories(tmp_);
	}
	void TearDown() override { fs::remove_all(tmp_); }
	fs::path tmp_;
};

} // namespace

TEST_F(OnceRig, StereoStillsCalibratedTogether)
{
	ASSERT_EQ(writeStereoStills(tmp_, 12), 12);
	const std::string rig = "--rig left=replay:" + (tmp_ / "left").string() + ",right=replay:" +
				(tmp_ / "right").string();
	const fs::path out = tmp_ / "front.yaml";
	const RunResult r = runCalibd("--once " + rig + " --pattern " + kPattern + " --output " + out.string() + " --json", tmp_);
	ASSERT_EQ(r.exitCode, 0) << r.err;
	ASSERT_TRUE(nlohmann::json::accept(r.out)) << r.out;
	const nlohmann::json j = nlohmann::json::parse(r.out);
	EXPECT_EQ(j["reference"], "left");
	EXPECT_EQ(j["instants"]["count"], 12);
	EXPECT_EQ(j["instants"]["seen_by_all"], 12);
	EXPECT_LT(j["rms"].get<double>(), 0.1);
	const auto &right = j["cameras"][1];
	EXPECT_EQ(right["name"], "right");
	const auto &t = right["rt_cam_ref"]["t"];
	for (int k = 0; k < 3; ++k)
		EXPECT_NEAR(t[k].get<double>(), kRightFromLeft.tvec[k], 0.0005) << k; // within half a millimetre
	EXPECT_NEAR(right["baseline_m"].get<double>(), cv::norm(kRightFromLeft.tvec), 0.0005);
	EXPECT_GT(right["sigma_translation_mm"].get<double>(), 0.0);
	EXPECT_EQ(j["output"], out.string());

	// The files beside it: OpenCV's stereo layout, Kalibr's camchain, ROS's camera_info pair.
	cv::FileStorage fs(out.string(), cv::FileStorage::READ);
	ASSERT_TRUE(fs.isOpened());
	cv::Mat M1, D1, M2, D2, R, T, P2;
	fs["M1"] >> M1, fs["D1"] >> D1, fs["M2"] >> M2, fs["D2"] >> D2, fs["R"] >> R, fs["T"] >> T, fs["P2"] >> P2;
	ASSERT_FALSE(M1.empty() || D2.empty() || R.empty() || T.empty() || P2.empty());
	EXPECT_NEAR(T.at<double>(0), -0.12, 0.0005);
	const YAML::Node chain = YAML::LoadFile((tmp_ / "front.camchain.yaml").string());
	EXPECT_EQ(chain["cam1"]["T_cn_cnm1"].size(), 4u);
	EXPECT_EQ(chain["cam1"]["rostopic"].as<std::string>(), "/right/image_raw");
	const YAML::Node ros = YAML::LoadFile((tmp_ / "front.right.ros.yaml").string());
	EXPECT_EQ(ros["camera_name"].as<std::string>(), "right");
	EXPECT_LT(ros["projection_matrix"]["data"][3].as<double>(), 0.0) << "Tx = -fx' * baseline";
	EXPECT_TRUE(fs::exists(tmp_ / "front.left.ros.yaml"));
}

TEST_F(OnceRig, BadRigsAreRefusedWithAReason)
{
	const std::string base = "--once --pattern " + std::string(kPattern) + " ";
	struct Case {
		std::string args, says;
	};
	ASSERT_EQ(writeStereoStills(tmp_, 4), 4);
	const std::string left = "replay:" + (tmp_ / "left").string();
	const Case cases[] = {
		{ "--rig left=" + left, "at least two cameras" },
		{ "--rig left=" + left + ",left=" + left, "camera 'left' is named twice" },
		{ "--rig left=" + left + ",right", "'right' is not NAME=SOURCE" },
		{ "--rig 'bad name=" + left + ",right=" + left + "'", "not a valid camera name" },
		{ "--rig left=" + left + ",right=replay:/no/such/dir", "right:" },
	};
	for (const Case &c : cases) {
		const RunResult r = runCalibd(base + c.args, tmp_);
		EXPECT_EQ(r.exitCode, 2) << c.args << "\n" << r.err;
		EXPECT_NE(r.err.find(c.says), std::string::npos) << c.args << "\n" << r.err;
	}
}

// Cameras that never see the board at the same instant: each calibrates alone, the
// rig cannot place the second, and says so (exit 3), writing nothing.
TEST_F(OnceRig, CamerasThatNeverSeeTheBoardTogether)
{
	ASSERT_EQ(writeStereoStills(tmp_, 12), 12);
	int i = 0;
	for (const auto &e : fs::directory_iterator(tmp_ / "right")) {
		(void)e;
		++i;
	}
	ASSERT_EQ(i, 12);
	// Rename the right camera's stills so no name is in both folders.
	for (const auto &e : std::vector<fs::directory_entry>(fs::directory_iterator(tmp_ / "right"), {}))
		fs::rename(e.path(), e.path().parent_path() / ("r_" + e.path().filename().string()));
	const fs::path out = tmp_ / "rig.yaml";
	const RunResult r = runCalibd("--once --rig left=replay:" + (tmp_ / "left").string() + ",right=replay:" +
					   (tmp_ / "right").string() + " --pattern " + kPattern + " --output " + out.string(),
				   tmp_);
	EXPECT_EQ(r.exitCode, 3) << r.err;
	EXPECT_NE(r.err.find("never sees the board at an instant another camera sees it"), std::string::npos) << r.err;
	EXPECT_FALSE(fs::exists(out));
}

// The real wide-angle pair of tests/data (26 pairs, a 31x16 ChArUco board that
// often fills the frame, the rational model): calibrated together, beside the
// figures OpenCV 4.6's cv::stereoCalibrate gave on the same images (the data's
// opencv_reference.json: all free, after its bad-minimum views were dropped).
// Its closed-form start puts some boards behind the camera, and a few corners
// of misread markers are in the views.
TEST_F(OnceRig, RealWideAnglePairBesideOpenCvsReference)
{
	const fs::path data = fs::path(CALIBD_TEST_DATA) / "stereo-wagh-charuco-800p";
	if (!fs::exists(data / "opencv_reference.json") || !fs::exists(data / "left"))
		GTEST_SKIP() << "no " << data;
	const nlohmann::json ref = nlohmann::json::parse(readFile(data / "opencv_reference.json"));
	const auto &stereo = ref["rational_k8"]["stereo_all_free_after_rejection"];
	const std::string rig = "--rig left=replay:" + (data / "left").string() + ",right=replay:" + (data / "right").string();
	const RunResult r = runCalibd("--once " + rig + " --pattern charuco:31x16:0.04933:0.03846:DICT_4X4_250 "
				      "--model opencv8 --output " + (tmp_ / "wagh.yaml").string() + " --json", tmp_);
	ASSERT_EQ(r.exitCode, 0) << r.err;
	const nlohmann::json j = nlohmann::json::parse(r.out);
	const auto &right = j["cameras"][1];
	printf("calibd --once --rig: RMS %.4f px (%d corners dropped, %zu views left out), baseline %.3f mm; "
	       "OpenCV stereoCalibrate: RMS %.4f px, baseline %.3f mm\n",
	       j["rms"].get<double>(), j["outliers_dropped"].get<int>(), j["unposed_views"].size(),
	       1e3 * right["baseline_m"].get<double>(), stereo["rms"].get<double>(), 1e3 * stereo["baseline"].get<double>());
	// Each camera's gate keeps what adds information until its stop rule is
	// met (with the boards' corners read by point symmetry the right camera
	// stops after 8 views): the instants seen by both are enough for the rig.
	EXPECT_GE(j["instants"]["seen_by_all"].get<int>(), 6);
	EXPECT_LE(j["rms"].get<double>(), stereo["rms"].get<double>());
	EXPECT_NEAR(right["baseline_m"].get<double>(), stereo["baseline"].get<double>(),
		    0.005 * stereo["baseline"].get<double>());
	EXPECT_TRUE(j["unposed_views"].empty());
}

// --rig ... --check CAMCHAIN: the rig's camchain checked against the pair
// holds (exit 0); the same camchain with the right camera turned by 0.5
// degrees in T_cn_cnm1 (a camera knocked on the rig) has moved (exit 4),
// each camera alone still holding; a camchain of another number of cameras
// is refused.
TEST_F(OnceRig, CheckOfASavedRig)
{
	ASSERT_EQ(writeStereoStills(tmp_, 12), 12);
	const std::string rig = "--rig left=replay:" + (tmp_ / "left").string() + ",right=replay:" +
				(tmp_ / "right").string() + " --pattern " + kPattern;
	const fs::path out = tmp_ / "front.yaml", chain = tmp_ / "front.camchain.yaml";
	ASSERT_EQ(runCalibd("--once " + rig + " --output " + out.string(), tmp_).exitCode, 0);

	RunResult r = runCalibd("--once " + rig + " --check " + chain.string() + " --json", tmp_);
	ASSERT_EQ(r.exitCode, 0) << r.out << r.err;
	nlohmann::json j = nlohmann::json::parse(r.out);
	EXPECT_EQ(j["verdict"], "holds");
	ASSERT_EQ(j["cameras"].size(), 2u);
	EXPECT_EQ(j["cameras"][1]["pose"]["instants"], 12);
	EXPECT_LT(j["cameras"][1]["pose"]["rotation_deg"].get<double>(), 0.05);

	YAML::Node c = YAML::LoadFile(chain.string());
	cv::Matx33d R;
	for (int i = 0; i < 3; ++i)
		for (int k = 0; k < 3; ++k)
			R(i, k) = c["cam1"]["T_cn_cnm1"][i][k].as<double>();
	cv::Matx33d turn;
	cv::Rodrigues(cv::Vec3d(0.0, 0.5 * CV_PI / 180.0, 0.0), turn);
	R = turn * R;
	for (int i = 0; i < 3; ++i)
		for (int k = 0; k < 3; ++k)
			c["cam1"]["T_cn_cnm1"][i][k] = R(i, k);
	const fs::path knocked = tmp_ / "knocked.camchain.yaml";
	std::ofstream(knocked) << YAML::Dump(c) << "\n";
	r = runCalibd("--once " + rig + " --check " + knocked.string() + " --json", tmp_);
	EXPECT_EQ(r.exitCode, 4) << r.out << r.err;
	j = nlohmann::json::parse(r.out);
	EXPECT_EQ(j["verdict"], "moved");
	EXPECT_EQ(j["cameras"][1]["verdict"], "holds") << "the lens is as it was";
	EXPECT_EQ(j["cameras"][1]["pose"]["verdict"], "moved");
	EXPECT_NEAR(j["cameras"][1]["pose"]["rotation_deg"].get<double>(), 0.5, 0.05);

	c.remove("cam1");
	const fs::path one = tmp_ / "one.camchain.yaml";
	std::ofstream(one) << YAML::Dump(c) << "\n";
	r = runCalibd("--once " + rig + " --check " + one.string(), tmp_);
	EXPECT_EQ(r.exitCode, 2);
	EXPECT_NE(r.err.find("has 1 cameras, the rig 2"), std::string::npos) << r.err;
	EXPECT_FALSE(fs::exists(tmp_ / "knocked.yaml"));
}
