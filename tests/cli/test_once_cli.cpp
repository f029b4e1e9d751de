// calibd --once end to end: the real binary on the bundled images and on bad input.
#include <algorithm>
#include <array>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <regex>
#include <string>
#include <sys/wait.h>
#include <unistd.h>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <yaml-cpp/yaml.h>

#include "camchain_io.h"

namespace fs = std::filesystem;

namespace {

const std::string kData = std::string(CALIBD_TEST_DATA) + "/opencv-left";
const std::string kPattern = "chessboard:9x6:0.025";

struct RunResult {
	int exitCode = -1;
	std::string out;
	std::string err;
};

std::string readFile(const fs::path &p)
{
	std::ifstream in(p, std::ios::binary);
	return { std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>() };
}

// Runs calibd with the given arguments (shell-quoted by the caller where needed).
RunResult runCalibd(const std::string &args, const fs::path &tmp)
{
	const fs::path out = tmp / "stdout", err = tmp / "stderr";
	const std::string cmd = std::string(CALIBD_BINARY) + " " + args + " >" + out.string() + " 2>" + err.string();
	const int status = std::system(cmd.c_str());
	RunResult r;
	r.exitCode = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
	r.out = readFile(out);
	r.err = readFile(err);
	return r;
}

std::string lastLine(const std::string &s)
{
	std::string t = s;
	while (!t.empty() && t.back() == '\n')
		t.pop_back();
	const auto nl = t.rfind('\n');
	return nl == std::string::npos ? t : t.substr(nl + 1);
}

class OnceCli : public ::testing::Test {
protected:
	void SetUp() override
	{
		tmp_ = fs::temp_directory_path() /
		       ("calibd-cli-" + std::to_string(::getpid()) + "-" +
			::testing::UnitTest::GetInstance()->current_test_info()->name());
		fs::remove_all(tmp_);
		fs::create_directories(tmp_);
	}
	void TearDown() override { fs::remove_all(tmp_); }

	// A directory with copies of some bundled images.
	fs::path imageDir(const std::string &name, const std::vector<std::string> &files)
	{
		fs::path d = tmp_ / name;
		fs::create_directories(d);
		for (const auto &f : files)
			fs::copy_file(fs::path(kData) / f, d / f);
		return d;
	}

	fs::path tmp_;
};

const std::vector<std::string> kAll = { "left01.jpg", "left02.jpg", "left03.jpg", "left04.jpg", "left05.jpg",
					"left06.jpg", "left07.jpg", "left08.jpg", "left09.jpg", "left11.jpg",
					"left12.jpg", "left13.jpg", "left14.jpg" };

TEST_F(OnceCli, BundledImagesCalibrateAndJsonHasEveryField)
{
	const fs::path yaml = tmp_ / "cam.yaml";
	RunResult r = runCalibd("--once --source replay:" + kData + " --pattern " + kPattern + " --output " + yaml.string() +
			       " --json --gate none",
		       tmp_);
	ASSERT_EQ(r.exitCode, 0) << r.err;

	const auto j = nlohmann::json::parse(r.out);
	ASSERT_EQ(j["camera_matrix"].size(), 3u);
	for (const auto &row : j["camera_matrix"])
		ASSERT_EQ(row.size(), 3u);
	ASSERT_EQ(j["distortion"].size(), 5u);
	EXPECT_EQ(j["image_width"], 640);
	EXPECT_EQ(j["image_height"], 480);
	for (const char *k : { "fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2", "k3" }) {
		ASSERT_TRUE(j["stddev"].contains(k)) << k;
		ASSERT_TRUE(j["stddev"][k].is_number()) << k;
		EXPECT_GT(j["stddev"][k].get<double>(), 0.0) << k;
	}
	EXPECT_EQ(j["frames"]["delivered"], 13);
	EXPECT_EQ(j["frames"]["detected"], 13);
	EXPECT_EQ(j["frames"]["kept"], 13);
	EXPECT_EQ(j["frames"]["processed"], 13);
	EXPECT_EQ(j["frames"]["skipped"], 0);
	// The provenance counts the frames the replay delivered, not those at its start.
	EXPECT_EQ(j["provenance"]["source_frames_delivered"], "13");
	std::vector<std::string> names = j["accepted_views"];
	EXPECT_EQ(names, kAll);
	EXPECT_TRUE(j["timing_ms"]["detect_median"].is_number());
	EXPECT_TRUE(j["timing_ms"]["solve"].is_number());

	// The acceptance figure of the bundled set: a window fitted to the squares gets 0.23 px.
	const double rms = j["rms"];
	EXPECT_LE(rms, 0.24);
	const double fx = j["camera_matrix"][0][0], fy = j["camera_matrix"][1][1];
	const double cx = j["camera_matrix"][0][2], cy = j["camera_matrix"][1][2];
	// Near OpenCV's fitted-window run (533.8, 533.9, 342.7, 234.1) and Bouguet's (533.0, 533.2, 341.6, 234.3).
	EXPECT_NEAR(fx, 533.8, 2.0);
	EXPECT_NEAR(fy, 533.9, 2.0);
	EXPECT_NEAR(cx, 342.6, 2.0);
	EXPECT_NEAR(cy, 234.1, 2.0);

	// cv::FileStorage reads the YAML back with the same numbers.
	cv::FileStorage fsr(yaml.string(), cv::FileStorage::READ);
	ASSERT_TRUE(fsr.isOpened());
	cv::Mat K, D;
	fsr["camera_matrix"] >> K;
	fsr["distortion_coefficients"] >> D;
	ASSERT_EQ(K.rows, 3);
	ASSERT_EQ(K.cols, 3);
	ASSERT_EQ(D.total(), 5u);
	EXPECT_DOUBLE_EQ(K.at<double>(0, 0), fx);
	EXPECT_DOUBLE_EQ(K.at<double>(1, 2), cy);
	EXPECT_DOUBLE_EQ(D.at<double>(0), j["distortion"][0].get<double>());
	EXPECT_EQ(static_cast<int>(fsr["image_width"]), 640);
	EXPECT_EQ(static_cast<int>(fsr["image_height"]), 480);
	EXPECT_NEAR(static_cast<double>(fsr["avg_reprojection_error"]), rms, 1e-12);

	// The file says how good it is: the stop rule's verdict and the worst
	// projection uncertainty, the same figure as the JSON's.
	const std::string text = readFile(yaml);
	EXPECT_NE(text.find("assessment: "), std::string::npos) << text;
	const auto at = text.find("projection_uncertainty_worst_px: ");
	ASSERT_NE(at, std::string::npos) << text;
	const double worst = std::stod(text.substr(at + 33, 20).substr(text.substr(at + 33, 1) == "\"" ? 1 : 0));
	EXPECT_NEAR(worst, j["uncertainty"]["worst_px"].get<double>(), 1e-4);
	EXPECT_TRUE(j["assessment"]["warnings"].empty()) << j["assessment"].dump();
}

// The robust solve's figures reach --json and the YAML. The bundled set has no
// gross outlier: every one of its 13 x 54 corners is kept, under a threshold no
// lower than the 1 px floor.
TEST_F(OnceCli, JsonAndYamlSayWhatTheRobustSolveDropped)
{
	const fs::path yaml = tmp_ / "cam.yaml";
	RunResult r = runCalibd("--once --source replay:" + kData + " --pattern " + kPattern + " --output " + yaml.string() +
			       " --json --gate none",
		       tmp_);
	ASSERT_EQ(r.exitCode, 0) << r.err;
	const auto j = nlohmann::json::parse(r.out);
	ASSERT_TRUE(j.contains("outliers_dropped")) << r.out;
	ASSERT_TRUE(j["outlier_threshold_px"].is_number()) << r.out;
	ASSERT_TRUE(j["dropped_views"].is_array()) << r.out;
	const int dropped = j["outliers_dropped"];
	EXPECT_EQ(dropped, 0);
	EXPECT_EQ(j["corners_used"].get<int>() + dropped, 13 * 54);
	EXPECT_TRUE(j["dropped_views"].empty());
	const double threshold = j["outlier_threshold_px"];
	EXPECT_GE(threshold, 1.0);

	cv::FileStorage fsr(yaml.string(), cv::FileStorage::READ);
	ASSERT_TRUE(fsr.isOpened());
	ASSERT_FALSE(fsr["outliers_dropped"].empty());
	ASSERT_FALSE(fsr["outlier_threshold_px"].empty());
	EXPECT_EQ(static_cast<int>(fsr["outliers_dropped"]), dropped);
	EXPECT_NEAR(static_cast<double>(fsr["outlier_threshold_px"]), threshold, 1e-9);
}

TEST_F(OnceCli, RosFormatIsCameraInfo)
{
	const fs::path yaml = tmp_ / "ros.yaml";
	RunResult r = runCalibd("--once --source replay:" + kData + " --pattern " + kPattern + " --output " + yaml.string() +
			       " --format ros --name left --gate none",
		       tmp_);
	ASSERT_EQ(r.exitCode, 0) << r.err;
	YAML::Node n = YAML::LoadFile(yaml.string());
	EXPECT_EQ(n["camera_name"].as<std::string>(), "left");
	EXPECT_EQ(n["distortion_model"].as<std::string>(), "plumb_bob");
	EXPECT_EQ(n["image_width"].as<int>(), 640);
	EXPECT_EQ(n["camera_matrix"]["data"].size(), 9u);
	EXPECT_EQ(n["distortion_coefficients"]["data"].size(), 5u);
	EXPECT_EQ(n["rectification_matrix"]["data"].size(), 9u);
	ASSERT_EQ(n["projection_matrix"]["data"].size(), 12u);
	// P = [K | 0]
	EXPECT_DOUBLE_EQ(n["projection_matrix"]["data"][0].as<double>(), n["camera_matrix"]["data"][0].as<double>());
	EXPECT_DOUBLE_EQ(n["projection_matrix"]["data"][3].as<double>(), 0.0);
}

TEST_F(OnceCli, HumanOutputWithoutJson)
{
	RunResult r = runCalibd("--once --source replay:" + kData + " --pattern " + kPattern + " --gate none", tmp_);
	ASSERT_EQ(r.exitCode, 0) << r.err;
	EXPECT_NE(r.out.find("RMS"), std::string::npos) << r.out;
	EXPECT_NE(r.out.find("fx"), std::string::npos) << r.out;
	EXPECT_NE(r.out.find("projection uncertainty (1 sigma): worst"), std::string::npos) << r.out;
	EXPECT_NE(r.out.find("not done"), std::string::npos) << r.out; // 13 views never reach the corners
}

// Exit 3 with one reason line, and an existing output left as it was.
void expectRefused(const RunResult &r, const fs::path &output, const std::string &before, const std::string &word)
{
	EXPECT_EQ(r.exitCode, 3) << r.err;
	const std::string line = lastLine(r.err);
	EXPECT_EQ(line.rfind("calibd: ", 0), 0u) << line;
	EXPECT_NE(line.find(word), std::string::npos) << line;
	EXPECT_EQ(readFile(output), before);
}

TEST_F(OnceCli, DirectoryWithoutBoardIsRefused)
{
	fs::path d = tmp_ / "blank";
	fs::create_directories(d);
	for (int i = 0; i < 4; ++i) {
		cv::Mat img(480, 640, CV_8UC1, cv::Scalar(90 + 20 * i));
		cv::randn(img, 120, 10);
		cv::imwrite((d / ("blank" + std::to_string(i) + ".png")).string(), img);
	}
	const fs::path out = tmp_ / "keep.yaml";
	std::ofstream(out) << "previous result\n";
	RunResult r = runCalibd("--once --source replay:" + d.string() + " --pattern " + kPattern + " --output " + out.string() +
			       " --gate none",
		       tmp_);
	expectRefused(r, out, "previous result\n", "view");
}

TEST_F(OnceCli, FewerThanThreeViewsIsRefused)
{
	fs::path d = imageDir("two", { "left01.jpg", "left03.jpg" });
	const fs::path out = tmp_ / "keep.yaml";
	std::ofstream(out) << "old\n";
	RunResult r = runCalibd("--once --source replay:" + d.string() + " --pattern " + kPattern + " --output " + out.string() +
			       " --gate none",
		       tmp_);
	expectRefused(r, out, "old\n", "3");
}

TEST_F(OnceCli, CorruptImageIsSkippedAndTheRunGoesOn)
{
	fs::path d = imageDir("corrupt", kAll);
	{
		std::ofstream bad(d / "left05.jpg", std::ios::binary | std::ios::trunc);
		bad << "\xff\xd8\xff\xe0 this is not a jpeg at all";
	}
	RunResult r = runCalibd("--once --source replay:" + d.string() + " --pattern " + kPattern + " --json --gate none", tmp_);
	ASSERT_EQ(r.exitCode, 0) << r.err;
	const auto j = nlohmann::json::parse(r.out);
	EXPECT_EQ(j["frames"]["detected"], 12);
	std::vector<std::string> names = j["accepted_views"];
	EXPECT_EQ(std::count(names.begin(), names.end(), "left05.jpg"), 0);
	EXPECT_NE(r.err.find("left05.jpg"), std::string::npos) << "the skipped file is named in a warning: " << r.err;
}

TEST_F(OnceCli, WrongPatternSizeIsRefused)
{
	const fs::path out = tmp_ / "keep.yaml";
	std::ofstream(out) << "x\n";
	RunResult r = runCalibd("--once --source replay:" + kData + " --pattern chessboard:7x5:0.025 --output " + out.string() +
			       " --gate none",
		       tmp_);
	expectRefused(r, out, "x\n", "view");
}

TEST_F(OnceCli, NonexistentPathIsAUsageError)
{
	RunResult r = runCalibd("--once --source replay:" + (tmp_ / "nope").string() + " --pattern " + kPattern, tmp_);
	EXPECT_EQ(r.exitCode, 2);
	const std::string line = lastLine(r.err);
	EXPECT_EQ(line.rfind("calibd: ", 0), 0u) << line;
	EXPECT_NE(line.find("nope"), std::string::npos) << line;
}

TEST_F(OnceCli, BadPatternAndFlagsAreUsageErrors)
{
	EXPECT_EQ(runCalibd("--once --source replay:" + kData + " --pattern chessboard:9by6", tmp_).exitCode, 2);
	EXPECT_EQ(runCalibd("--once --source replay:" + kData + " --pattern circles:9x6:0.02", tmp_).exitCode, 2);
	EXPECT_EQ(runCalibd("--once --pattern " + kPattern, tmp_).exitCode, 2);
	EXPECT_EQ(runCalibd("--once --source replay:" + kData + " --pattern " + kPattern + " --format xml", tmp_).exitCode, 2);
	EXPECT_EQ(runCalibd("--frobnicate", tmp_).exitCode, 2);
	EXPECT_EQ(runCalibd("--once --source nosuchscheme:/x --pattern " + kPattern, tmp_).exitCode, 2);
}

TEST_F(OnceCli, UnwritableOutputFailsWithoutPartialFile)
{
	const fs::path out = tmp_ / "missing-dir" / "cam.yaml";
	RunResult r = runCalibd("--once --source replay:" + kData + " --pattern " + kPattern + " --output " + out.string() +
			       " --gate none",
		       tmp_);
	EXPECT_EQ(r.exitCode, 1) << r.err;
	EXPECT_FALSE(fs::exists(out.parent_path()));
}

// --kalibr: Kalibr's camchain of the camera, written atomically beside the
// intrinsics (nothing else is left in the directory: no temporary, and a file
// that was there is replaced whole) with the intrinsics the YAML holds; k3,
// which Kalibr's radtan has not, is dropped and its cost said in a warning.
// Without --output, or where it cannot be written, nothing is written.
TEST_F(OnceCli, KalibrCamchainIsWrittenBesideTheIntrinsics)
{
	const fs::path dir = tmp_ / "out";
	fs::create_directories(dir);
	const fs::path yaml = dir / "cam.yaml", chain = dir / "camchain.yaml";
	std::ofstream(chain) << "previous camchain\n";
	RunResult r = runCalibd("--once --source replay:" + kData + " --pattern " + kPattern + " --output " + yaml.string() +
			       " --kalibr " + chain.string() + " --name left --gate none",
		       tmp_);
	ASSERT_EQ(r.exitCode, 0) << r.err;
	std::vector<std::string> files;
	for (const auto &e : fs::directory_iterator(dir))
		files.push_back(e.path().filename().string());
	std::sort(files.begin(), files.end());
	EXPECT_EQ(files, (std::vector<std::string>{ "cam.yaml", "camchain.yaml" }));

	std::string error;
	const auto cams = calibd::readCamchain(chain.string(), &error);
	ASSERT_TRUE(cams) << error << "\n" << readFile(chain);
	ASSERT_EQ(cams->size(), 1u);
	const calibd::CamchainCamera &cam = (*cams)[0];
	EXPECT_EQ(cam.rostopic, "/left/image_raw");
	EXPECT_FALSE(cam.tCnCnm1);
	EXPECT_EQ(cam.model.imageSize, cv::Size(640, 480));
	cv::FileStorage fsr(yaml.string(), cv::FileStorage::READ);
	ASSERT_TRUE(fsr.isOpened());
	cv::Mat K, D;
	fsr["camera_matrix"] >> K;
	fsr["distortion_coefficients"] >> D;
	ASSERT_EQ(D.total(), 5u);
	EXPECT_NEAR(cam.model.fx(), K.at<double>(0, 0), 1e-9 * K.at<double>(0, 0));
	EXPECT_NEAR(cam.model.fy(), K.at<double>(1, 1), 1e-9 * K.at<double>(1, 1));
	EXPECT_NEAR(cam.model.cx(), K.at<double>(0, 2), 1e-9 * K.at<double>(0, 2));
	EXPECT_NEAR(cam.model.cy(), K.at<double>(1, 2), 1e-9 * K.at<double>(1, 2));
	const std::vector<double> d = cam.model.distortion();
	for (int i = 0; i < 4; ++i)
		EXPECT_NEAR(d[i], D.at<double>(i), 1e-12 + 1e-9 * std::abs(D.at<double>(i))) << "coefficient " << i;
	EXPECT_EQ(d[4], 0.0);
	ASSERT_NE(D.at<double>(4), 0.0);
	EXPECT_NE(r.err.find("k3"), std::string::npos) << r.err;
	const YAML::Node n = YAML::LoadFile(chain.string());
	EXPECT_EQ(n["cam0"]["camera_model"].as<std::string>(), "pinhole");
	EXPECT_EQ(n["cam0"]["distortion_model"].as<std::string>(), "radtan");
	EXPECT_EQ(n["cam0"]["distortion_coeffs"].size(), 4u);

	const fs::path alone = tmp_ / "alone.yaml";
	r = runCalibd("--once --source replay:" + kData + " --pattern " + kPattern + " --kalibr " + alone.string(), tmp_);
	EXPECT_EQ(r.exitCode, 2) << r.err;
	EXPECT_NE(lastLine(r.err).find("--output"), std::string::npos) << r.err;
	EXPECT_FALSE(fs::exists(alone));

	const fs::path missing = tmp_ / "missing-dir" / "camchain.yaml";
	r = runCalibd("--once --source replay:" + kData + " --pattern " + kPattern + " --output " + yaml.string() +
			   " --kalibr " + missing.string() + " --gate none",
		   tmp_);
	EXPECT_EQ(r.exitCode, 1) << r.err;
	EXPECT_NE(r.err.find(missing.string()), std::string::npos) << r.err;
	EXPECT_FALSE(fs::exists(missing.parent_path()));
}

} // namespace

// --model fits the chosen lens; on the GoPro fisheye set each model's result
// names itself in the JSON and in the YAML, with the model's coefficients.
TEST_F(OnceCli, ModelFlagFitsThatLensModel)
{
	const std::string gopro = std::string(CALIBD_TEST_DATA) + "/gopro-hero3plus-fisheye";
	struct Case {
		const char *model, *name, *ros;
		size_t coefficients;
	};
	for (const Case &c : { Case{ "opencv8", "opencv8", "rational_polynomial", 8 },
			       Case{ "equidistant", "fisheye", "equidistant", 4 }, Case{ "ds", "ds", "ds", 2 },
			       Case{ "extended_unified", "eucm", "eucm", 2 } }) {
		SCOPED_TRACE(c.model);
		const fs::path yaml = tmp_ / (std::string(c.name) + ".yaml");
		RunResult r = runCalibd("--once --source replay:" + gopro + " --pattern chessboard:15x9:0.026 --model " +
					     c.model + " --output " + yaml.string() + " --json",
				     tmp_);
		ASSERT_EQ(r.exitCode, 0) << r.err;
		const auto j = nlohmann::json::parse(r.out);
		EXPECT_EQ(j["model"], c.name);
		EXPECT_EQ(j["distortion_model"], c.ros);
		EXPECT_EQ(j["distortion"].size(), c.coefficients);
		EXPECT_EQ(j["distortion_names"].size(), c.coefficients);
		EXPECT_LT(j["rms"].get<double>(), 0.4);
		EXPECT_EQ(j["stddev"].size(), 5 + c.coefficients); // fx fy cx cy skew + the coefficients
		const YAML::Node y = YAML::LoadFile(yaml.string());
		EXPECT_EQ(y["distortion_model"].as<std::string>(), c.ros);
	}
	// auto: the candidates, their held-out RMS and the reason travel with the result.
	RunResult r = runCalibd("--once --source replay:" + gopro + " --pattern chessboard:15x9:0.026 --model auto --json",
			     tmp_);
	ASSERT_EQ(r.exitCode, 0) << r.err;
	const auto j = nlohmann::json::parse(r.out);
	ASSERT_TRUE(j.contains("model_selection")) << r.out;
	const auto &s = j["model_selection"];
	EXPECT_EQ(s["chosen"], j["model"]);
	EXPECT_NE(j["model"], "opencv5");
	// A wide lens: ds and eucm are scored too.
	EXPECT_EQ(s["candidates"].size(), 5u);
	for (const auto &c : s["candidates"])
		EXPECT_TRUE(c["ok"].get<bool>()) << c.dump();
	EXPECT_FALSE(s["reason"].get<std::string>().empty());
	std::printf("model auto on the GoPro set: %s\n", s.dump().c_str());

	RunResult bad = runCalibd("--once --source replay:" + kData + " --pattern " + kPattern + " --model pinhole", tmp_);
	EXPECT_EQ(bad.exitCode, 2);
	EXPECT_NE(bad.err.find("--model: unknown lens model 'pinhole'"), std::string::npos) << bad.err;
}

// model: auto on small sessions: 7 views of the GoPro lens are chosen for by
// leave-one-out (the rule named in the JSON); 3 views by no rule, and the
// result says why.
TEST_F(OnceCli, AutoOnFewViewsNamesItsRule)
{
	const fs::path gopro = fs::path(CALIBD_TEST_DATA) / "gopro-hero3plus-fisheye";
	const fs::path seven = tmp_ / "seven";
	fs::create_directories(seven);
	for (const char *f : { "3D_L0478", "3D_L0480", "3D_L0485", "3D_L0488", "3D_L0491", "3D_L0494", "3D_L0498" })
		fs::copy_file(gopro / (std::string(f) + ".JPG"), seven / (std::string(f) + ".JPG"));
	RunResult r = runCalibd("--once --source replay:" + seven.string() +
				     " --pattern chessboard:15x9:0.026 --model auto --gate none --json",
			     tmp_);
	ASSERT_EQ(r.exitCode, 0) << r.err;
	auto j = nlohmann::json::parse(r.out);
	ASSERT_TRUE(j.contains("model_selection")) << r.out;
	std::printf("model auto on 7 GoPro views: %s\n", j["model_selection"].dump().c_str());
	EXPECT_EQ(j["model_selection"]["rule"], "leave_one_out");
	EXPECT_TRUE(j["model_selection"]["ran"].get<bool>());
	EXPECT_EQ(j["model_selection"]["views"], 7);
	EXPECT_EQ(j["model_selection"]["chosen"], j["model"]);
	EXPECT_EQ(j["model"], "fisheye");
	// The rational model's fits of a few views make Ceres retry steps; it
	// does not say so on stderr.
	EXPECT_EQ(r.err.find("Linear solver failure"), std::string::npos) << r.err;

	// From 4 views on (the pipeline's solver runs it at every solve until a
	// rule chose).
	const fs::path four = tmp_ / "four";
	fs::create_directories(four);
	for (const char *f : { "3D_L0478", "3D_L0485", "3D_L0491", "3D_L0498" })
		fs::copy_file(gopro / (std::string(f) + ".JPG"), four / (std::string(f) + ".JPG"));
	r = runCalibd("--once --source replay:" + four.string() +
			   " --pattern chessboard:15x9:0.026 --model auto --gate none --json",
		   tmp_);
	ASSERT_EQ(r.exitCode, 0) << r.err;
	j = nlohmann::json::parse(r.out);
	ASSERT_TRUE(j.contains("model_selection")) << r.out;
	std::printf("model auto on 4 GoPro views: %s\n", j["model_selection"].dump().c_str());
	EXPECT_EQ(j["model_selection"]["rule"], "leave_one_out");
	EXPECT_EQ(j["model_selection"]["views"], 4);
	EXPECT_EQ(j["model_selection"]["chosen"], j["model"]);

	const fs::path three = imageDir("three", { "left01.jpg", "left02.jpg", "left03.jpg" });
	r = runCalibd("--once --source replay:" + three.string() + " --pattern " + kPattern + " --model auto --gate none --json",
		   tmp_);
	ASSERT_EQ(r.exitCode, 0) << r.err;
	j = nlohmann::json::parse(r.out);
	ASSERT_TRUE(j.contains("model_selection")) << r.out;
	EXPECT_FALSE(j["model_selection"]["ran"].get<bool>());
	EXPECT_TRUE(j["model_selection"]["rule"].is_null());
	EXPECT_NE(j["model_selection"]["reason"].get<std::string>().find("needs at least 4 views, has 3"),
		  std::string::npos)
		<< r.out;
	EXPECT_EQ(j["model"], "opencv5");
}

// Every "reprojection RMS X px" a run prints, on stdout or stderr.
std::vector<std::string> printedRms(const std::string &text)
{
	static const std::regex re("reprojection RMS ([0-9.]+) px");
	std::vector<std::string> found;
	for (std::sregex_iterator it(text.begin(), text.end(), re), end; it != end; ++it)
		found.push_back((*it)[1]);
	return found;
}

std::string twoDecimals(double v)
{
	char buf[32];
	std::snprintf(buf, sizeof(buf), "%.2f", v);
	return buf;
}

// The GoPro set fitted with the 5-coefficient model under a stop rule of
// 0.30 px: the warnings (and done) printed are those of the calibration
// printed, not of a solve on fewer views, and they name the model that fits.
TEST_F(OnceCli, WarningsAreAboutTheCalibrationPrinted)
{
	const std::string gopro = std::string(CALIBD_TEST_DATA) + "/gopro-hero3plus-fisheye";
	const std::string args =
		"--once --source replay:" + gopro + " --pattern chessboard:15x9:0.026 --model opencv5 --max-rms 0.3";
	RunResult r = runCalibd(args + " --json", tmp_);
	ASSERT_EQ(r.exitCode, 0) << r.err;
	const auto j = nlohmann::json::parse(r.out);
	const std::string rms = twoDecimals(j["rms"].get<double>());
	ASSERT_GT(j["rms"].get<double>(), 0.3);
	const auto &warnings = j["assessment"]["warnings"];
	ASSERT_FALSE(warnings.empty()) << r.out;
	const std::string first = warnings[0].get<std::string>();
	EXPECT_NE(first.find("reprojection RMS " + rms + " px > 0.30 px"), std::string::npos) << first;
	EXPECT_NE(first.find("the fisheye model fits these views at 0.2"), std::string::npos) << first;
	EXPECT_NE(first.find("--model fisheye"), std::string::npos) << first;
	EXPECT_EQ(j["done"], j["assessment"]["done"]);
	EXPECT_FALSE(j["done"].get<bool>());
	for (const std::string &seen : printedRms(r.out + r.err))
		EXPECT_EQ(seen, rms) << r.err;

	RunResult human = runCalibd(args, tmp_);
	ASSERT_EQ(human.exitCode, 0) << human.err;
	std::smatch m;
	ASSERT_TRUE(std::regex_search(human.out, m, std::regex("RMS ([0-9.]+) px\n"))) << human.out;
	const std::string printed = twoDecimals(std::stod(m[1]));
	// A second run: on a loaded machine (an instrumented build) a still may
	// lose its search to the time budget, and the views differ by one. Within
	// a run the figures printed are one calibration's, checked below.
	EXPECT_NEAR(std::stod(printed), std::stod(rms), 0.02);
	const std::vector<std::string> seen = printedRms(human.out + human.err);
	ASSERT_FALSE(seen.empty()) << human.out;
	for (const std::string &s : seen)
		EXPECT_EQ(s, printed) << human.out << human.err;
	EXPECT_NE(human.out.find("  warning: reprojection RMS " + printed), std::string::npos) << human.out;
	EXPECT_NE(human.out.find("not done"), std::string::npos) << human.out;
}

// --target-uncertainty and --max-views set the stop rule of a --once run: a
// view budget ends it at that many views; a rule that can never end (no
// target, no budget) or a budget below the minimum views is a usage error.
TEST_F(OnceCli, StopRuleFlags)
{
	const std::string base = "--once --source replay:" + kData + " --pattern " + kPattern + " --json";
	RunResult r = runCalibd(base + " --target-uncertainty 0 --max-views 8", tmp_);
	ASSERT_EQ(r.exitCode, 0) << r.err;
	const auto j = nlohmann::json::parse(r.out);
	EXPECT_EQ(j["accepted_views"].size(), 8u);
	EXPECT_TRUE(j["done"].get<bool>());
	EXPECT_EQ(j["assessment"]["stop_reason"], "view_budget");

	r = runCalibd(base + " --target-uncertainty 0", tmp_);
	EXPECT_EQ(r.exitCode, 2);
	EXPECT_NE(lastLine(r.err).find("--target-uncertainty / --max-views: no criterion"), std::string::npos) << r.err;
	r = runCalibd(base + " --max-views 5", tmp_);
	EXPECT_EQ(r.exitCode, 2);
	// The flag the user gave is named, once, as the config's key would be.
	EXPECT_NE(lastLine(r.err).find("calibd: --max-views: must not be below stop.min_views"), std::string::npos)
		<< r.err;
	EXPECT_EQ(runCalibd(base + " --target-uncertainty -1", tmp_).exitCode, 2);
	EXPECT_EQ(runCalibd(base + " --max-views many", tmp_).exitCode, 2);
}

// On a terminal a run shows its progress on one updating line of stderr; with stderr
// a file (a log, a pipe) it prints the result alone.
TEST_F(OnceCli, ProgressOnATerminalOnly)
{
	const std::string args = "--once --source replay:" + kData + " --pattern " + kPattern + " --gate none";
	RunResult plain = runCalibd(args, tmp_);
	ASSERT_EQ(plain.exitCode, 0) << plain.err;
	EXPECT_EQ(plain.err.find("frames looked at"), std::string::npos) << plain.err;
	EXPECT_EQ(plain.err.find('\r'), std::string::npos) << "no line updates in a file";

	// script(1) (util-linux, in every Debian) runs calibd on a pseudo-terminal and
	// copies what it writes there.
	const fs::path typescript = tmp_ / "typescript";
	const std::string cmd = "script -qec \"" + std::string(CALIBD_BINARY) + " " + args + "\" " +
				typescript.string() + " >/dev/null 2>&1";
	const int status = std::system(cmd.c_str());
	ASSERT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << cmd;
	const std::string seen = readFile(typescript);
	EXPECT_NE(seen.find("\r13 frames looked at, 13 boards, 13 views kept"), std::string::npos) << seen;
	EXPECT_NE(seen.find("calibration of 640x480"), std::string::npos) << "the result follows" << seen;
}

// --check: a calibration of the even images checked against the odd ones
// holds (exit 0); against the odd ones zoomed by 1.5 % (a refocused lens,
// the focal length moved) it has moved (exit 4); the verdict as JSON; a
// camchain is read without a covariance; what cannot be checked is refused.
TEST_F(OnceCli, CheckSaysWhetherASavedCalibrationHolds)
{
	std::vector<std::string> even, odd;
	for (size_t i = 0; i < kAll.size(); ++i)
		(i % 2 ? odd : even).push_back(kAll[i]);
	const fs::path evenDir = imageDir("even", even), oddDir = imageDir("odd", odd);
	const fs::path zoomed = tmp_ / "zoomed", small = tmp_ / "small";
	fs::create_directories(zoomed);
	fs::create_directories(small);
	for (const std::string &f : odd) {
		const cv::Mat img = cv::imread((oddDir / f).string(), cv::IMREAD_GRAYSCALE);
		cv::Mat big, half;
		cv::resize(img, big, cv::Size(), 1.015, 1.015, cv::INTER_CUBIC);
		const cv::Rect crop((big.cols - img.cols) / 2, (big.rows - img.rows) / 2, img.cols, img.rows);
		cv::imwrite((zoomed / f).string(), big(crop));
		cv::resize(img, half, cv::Size(), 0.5, 0.5, cv::INTER_AREA);
		cv::imwrite((small / f).string(), half);
	}
	const fs::path cal = tmp_ / "cal.yaml", chain = tmp_ / "camchain.yaml";
	const std::string run = "--once --pattern " + kPattern + " --gate none --source replay:";
	ASSERT_EQ(runCalibd(run + evenDir.string() + " --output " + cal.string() + " --kalibr " + chain.string(), tmp_)
			  .exitCode,
		  0);

	RunResult r = runCalibd(run + oddDir.string() + " --check " + cal.string() + " --json", tmp_);
	ASSERT_EQ(r.exitCode, 0) << r.out << r.err;
	nlohmann::json j = nlohmann::json::parse(r.out);
	EXPECT_EQ(j["verdict"], "holds") << j["reason"];
	EXPECT_EQ(j["views"].size(), odd.size());
	EXPECT_TRUE(j["predicted_sigma"]["saved_covariance"].get<bool>());
	EXPECT_LT(j["rms_under_saved_px"].get<double>(), 1.2 * j["fresh"]["rms_px"].get<double>());
	EXPECT_FALSE(fs::exists(tmp_ / "odd" / "cal.yaml"));

	r = runCalibd(run + zoomed.string() + " --check " + cal.string(), tmp_);
	EXPECT_EQ(r.exitCode, 4) << r.out << r.err;
	EXPECT_NE(r.out.find("moved"), std::string::npos) << r.out;

	r = runCalibd(run + oddDir.string() + " --check " + chain.string() + " --json", tmp_);
	ASSERT_TRUE(r.exitCode == 0 || r.exitCode == 4) << r.out << r.err;
	j = nlohmann::json::parse(r.out);
	EXPECT_FALSE(j["predicted_sigma"]["saved_covariance"].get<bool>());
	EXPECT_NE(j["reason"].get<std::string>().find("the new views' alone"), std::string::npos) << j["reason"];

	struct Bad {
		std::string args, says;
	};
	const Bad bad[] = {
		{ run + small.string() + " --check " + cal.string(), "640x480" },
		{ run + oddDir.string() + " --check " + (tmp_ / "none.yaml").string(), "none.yaml" },
		{ run + oddDir.string() + " --check " + chain.string() + " --check-camera 3", "cam3" },
		{ run + oddDir.string() + " --check " + cal.string() + " --output " + (tmp_ / "x.yaml").string(), "--output" },
		{ "--source replay:" + oddDir.string() + " --pattern " + kPattern + " --check " + cal.string(), "--once" },
	};
	for (const Bad &b : bad) {
		r = runCalibd(b.args, tmp_);
		EXPECT_EQ(r.exitCode, 2) << b.args << "\n" << r.err;
		EXPECT_NE(r.err.find(b.says), std::string::npos) << r.err;
	}
	EXPECT_FALSE(fs::exists(tmp_ / "x.yaml"));
}
