#include "intrinsics_io.h"

#include <sys/stat.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <random>
#include <string>

#include <gtest/gtest.h>
#include <opencv2/calib3d.hpp>
#include <opencv2/core/persistence.hpp>
#include <yaml-cpp/yaml.h>

#include "calibd_version.h"

using namespace calibd;

namespace {

// The parameters of the opencv5 model (fx fy cx cy s k1 k2 p1 p2 k3) in CameraModel::params.
constexpr int kOpenCv5Count = 10;

Calibration sample()
{
	Calibration c;
	auto &p = c.model.params;
	p[CameraModel::Fx] = 533.15217391304348;
	p[CameraModel::Fy] = 533.2093023255814;
	p[CameraModel::Cx] = 342.10000000000002;
	p[CameraModel::Cy] = 234.08333333333334;
	p[CameraModel::K1] = -0.28123456789012345;
	p[CameraModel::K2] = 0.071234567890123456;
	p[CameraModel::P1] = 0.0012345678901234567;
	p[CameraModel::P2] = -0.00017654321;
	p[CameraModel::K3] = 1e-17;
	c.model.imageSize = { 640, 480 };
	for (int i = 0; i < kOpenCv5Count; ++i)
		c.stddev[i] = i == CameraModel::Skew ? 0.0 : 0.1 / (i + 1) + 1e-9 * i;
	c.covariance.assign(CameraModel::kIntrinsicCount * CameraModel::kIntrinsicCount, 0.0);
	for (int i = 0; i < kOpenCv5Count; ++i)
		c.covariance[i * CameraModel::kIntrinsicCount + i] = c.stddev[i] * c.stddev[i];
	c.rms = 0.17614000000000001;
	c.perViewRms = { 0.15, 0.2, 1.0 / 3.0 };
	c.viewNames = { "left01.jpg", "with space: and colon.png", "quote\"back\\slash'apos#hash" };
	c.poses = { { { 0.1, -0.2, 0.3 }, { -0.05, 0.02, 0.5 } },
		    { { 1e-3, 2e-3, -3.0 }, { 0.1, 0.2, 0.3 } },
		    { { -0.7, 0.0, 0.25 }, { 0.0, -0.1, 1.25 } } };
	c.cornersUsed = 162;
	c.outliersDropped = 3;
	std::string err;
	c.pattern = *PatternSpec::parse("chessboard:9x6:0.025", &err);
	c.pattern.squareSize = 0.0254000000001;
	c.summary.run = true;
	c.summary.converged = true;
	c.summary.usable = true;
	c.summary.iterations = 17;
	c.summary.initialCost = 1234.5;
	c.summary.finalCost = 2.25;
	c.summary.timeMs = 3.75;
	c.summary.termination = "CONVERGENCE";
	c.summary.warmStarted = true;
	c.provenance = { { "source", "replay:/data/left?fps=30&loop=1" },
			 { "device.card", "UVC Camera (046d:0825)" },
			 { "weird key: #1", "multi\nline\tvalue" } };
	return c;
}

void expectSame(const Calibration &a, const Calibration &b, bool provenanceKeysSafe)
{
	for (int i = 0; i < kOpenCv5Count; ++i) {
		EXPECT_EQ(a.model.params[i], b.model.params[i]) << i;
		EXPECT_EQ(a.stddev[i], b.stddev[i]) << i;
	}
	EXPECT_EQ(a.model.imageSize, b.model.imageSize);
	EXPECT_EQ(a.covariance, b.covariance);
	EXPECT_EQ(a.rms, b.rms);
	EXPECT_EQ(a.perViewRms, b.perViewRms);
	EXPECT_EQ(a.viewNames, b.viewNames);
	ASSERT_EQ(a.poses.size(), b.poses.size());
	for (size_t v = 0; v < a.poses.size(); ++v) {
		EXPECT_EQ(a.poses[v].rvec, b.poses[v].rvec);
		EXPECT_EQ(a.poses[v].tvec, b.poses[v].tvec);
	}
	EXPECT_EQ(a.cornersUsed, b.cornersUsed);
	EXPECT_EQ(a.outliersDropped, b.outliersDropped);
	EXPECT_EQ(a.pattern.cols, b.pattern.cols);
	EXPECT_EQ(a.pattern.rows, b.pattern.rows);
	EXPECT_EQ(a.pattern.squareSize, b.pattern.squareSize);
	EXPECT_EQ(a.summary.run, b.summary.run);
	EXPECT_EQ(a.summary.converged, b.summary.converged);
	EXPECT_EQ(a.summary.usable, b.summary.usable);
	EXPECT_EQ(a.summary.iterations, b.summary.iterations);
	EXPECT_EQ(a.summary.initialCost, b.summary.initialCost);
	EXPECT_EQ(a.summary.finalCost, b.summary.finalCost);
	EXPECT_EQ(a.summary.timeMs, b.summary.timeMs);
	EXPECT_EQ(a.summary.termination, b.summary.termination);
	EXPECT_EQ(a.summary.warmStarted, b.summary.warmStarted);
	if (provenanceKeysSafe) {
		EXPECT_EQ(a.provenance, b.provenance);
	} else {
		// Keys are made safe for both readers; the values survive unchanged.
		ASSERT_EQ(a.provenance.size(), b.provenance.size());
		auto ia = a.provenance.begin();
		for (const auto &[k, v] : b.provenance)
			EXPECT_EQ(v, (ia++)->second) << k;
	}
}

std::string tempDir()
{
	char tmpl[] = "/tmp/calibd-intrinsics-XXXXXX";
	const char *d = mkdtemp(tmpl);
	EXPECT_NE(d, nullptr);
	return d ? d : "/tmp";
}

} // namespace

TEST(IntrinsicsIo, OpenCvLayoutRoundTripsExactly)
{
	Calibration c = sample();
	c.provenance.erase("weird key: #1");
	const std::string text = renderIntrinsics(c, OutputFormat::OpenCv, "left camera");
	EXPECT_EQ(text.rfind("%YAML:1.0\n---\n", 0), 0u) << text.substr(0, 40);
	std::string err;
	const auto back = parseIntrinsics(text, &err);
	ASSERT_TRUE(back) << err << "\n" << text;
	expectSame(c, *back, true);
	// Rendering the reloaded result gives the same document (but for the time stamp).
	auto dropTime = [](std::string s) {
		const auto a = s.find("calibration_time:");
		return s.erase(a, s.find('\n', a) - a);
	};
	EXPECT_EQ(dropTime(renderIntrinsics(*back, OutputFormat::OpenCv, "left camera")), dropTime(text));
}

TEST(IntrinsicsIo, OddProvenanceKeysAreMadeSafeValuesSurvive)
{
	const Calibration c = sample();
	std::string err;
	const auto back = parseIntrinsics(renderIntrinsics(c, OutputFormat::OpenCv, "cam"), &err);
	ASSERT_TRUE(back) << err;
	expectSame(c, *back, false);
	EXPECT_EQ(back->provenance.count("weird_key___1"), 1u);
}

TEST(IntrinsicsIo, OpenCvFileStorageReadsIt)
{
	const Calibration c = sample();
	const std::string text = renderIntrinsics(c, OutputFormat::OpenCv, "cam: \"left\"");
	cv::FileStorage fs(text, cv::FileStorage::READ | cv::FileStorage::MEMORY | cv::FileStorage::FORMAT_YAML);
	ASSERT_TRUE(fs.isOpened());
	cv::Mat K, D, perView, stds, ext;
	fs["camera_matrix"] >> K;
	fs["distortion_coefficients"] >> D;
	fs["per_view_reprojection_errors"] >> perView;
	fs["std_deviations"] >> stds;
	fs["extrinsic_parameters"] >> ext;
	ASSERT_EQ(K.rows, 3);
	ASSERT_EQ(K.cols, 3);
	EXPECT_EQ(K.at<double>(0, 0), c.model.fx());
	EXPECT_EQ(K.at<double>(1, 1), c.model.fy());
	EXPECT_EQ(K.at<double>(0, 2), c.model.cx());
	EXPECT_EQ(K.at<double>(1, 2), c.model.cy());
	EXPECT_EQ(K.at<double>(2, 2), 1.0);
	ASSERT_EQ(D.total(), 5u);
	const auto d = c.model.distortion();
	for (int i = 0; i < 5; ++i)
		EXPECT_EQ(D.at<double>(i), d[i]) << i;
	EXPECT_EQ(static_cast<int>(fs["image_width"]), 640);
	EXPECT_EQ(static_cast<int>(fs["image_height"]), 480);
	EXPECT_EQ(static_cast<double>(fs["avg_reprojection_error"]), c.rms);
	ASSERT_EQ(perView.total(), 3u);
	EXPECT_EQ(perView.at<double>(2), 1.0 / 3.0);
	ASSERT_EQ(stds.total(), 9u);
	EXPECT_EQ(stds.at<double>(0), c.stddev[CameraModel::Fx]);
	EXPECT_EQ(stds.at<double>(4), c.stddev[CameraModel::K1]);
	ASSERT_EQ(ext.rows, 3);
	EXPECT_EQ(ext.at<double>(1, 2), -3.0);
	EXPECT_EQ(ext.at<double>(2, 5), 1.25);
	EXPECT_EQ(static_cast<std::string>(fs["camera_name"]), "cam: \"left\"");
	EXPECT_EQ(static_cast<std::string>(fs["software_version"]), CALIBD_VERSION);
	EXPECT_EQ(static_cast<std::string>(fs["pattern"]), "chessboard:9x6:0.0254");
	EXPECT_EQ(static_cast<int>(fs["board_width"]), 9);
	EXPECT_EQ(static_cast<int>(fs["board_height"]), 6);
	EXPECT_EQ(static_cast<std::string>(fs["solver_termination"]), "CONVERGENCE");
	std::vector<std::string> views;
	for (const auto &n : fs["views"])
		views.push_back(static_cast<std::string>(n));
	EXPECT_EQ(views, c.viewNames);
	EXPECT_EQ(static_cast<std::string>(fs["provenance"]["source"]), "replay:/data/left?fps=30&loop=1");
	EXPECT_EQ(static_cast<std::string>(fs["provenance"]["device.card"]), "UVC Camera (046d:0825)");
	EXPECT_EQ(static_cast<std::string>(fs["provenance"]["weird_key___1"]), "multi\nline\tvalue");
}

TEST(IntrinsicsIo, RosLayoutParsesWithYamlCpp)
{
	const Calibration c = sample();
	const std::string text = renderIntrinsics(c, OutputFormat::Ros, "left_cam");
	const YAML::Node n = YAML::Load(text);
	EXPECT_EQ(n["image_width"].as<int>(), 640);
	EXPECT_EQ(n["image_height"].as<int>(), 480);
	EXPECT_EQ(n["camera_name"].as<std::string>(), "left_cam");
	EXPECT_EQ(n["distortion_model"].as<std::string>(), "plumb_bob");
	EXPECT_EQ(n["camera_matrix"]["rows"].as<int>(), 3);
	EXPECT_EQ(n["camera_matrix"]["cols"].as<int>(), 3);
	const auto K = n["camera_matrix"]["data"].as<std::vector<double>>();
	ASSERT_EQ(K.size(), 9u);
	EXPECT_EQ(K[0], c.model.fx());
	EXPECT_EQ(K[2], c.model.cx());
	EXPECT_EQ(K[4], c.model.fy());
	EXPECT_EQ(K[5], c.model.cy());
	EXPECT_EQ(n["distortion_coefficients"]["rows"].as<int>(), 1);
	EXPECT_EQ(n["distortion_coefficients"]["cols"].as<int>(), 5);
	const auto D = n["distortion_coefficients"]["data"].as<std::vector<double>>();
	ASSERT_EQ(D.size(), 5u);
	EXPECT_EQ(D[0], c.model.params[CameraModel::K1]);
	EXPECT_EQ(D[4], c.model.params[CameraModel::K3]);
	const auto R = n["rectification_matrix"]["data"].as<std::vector<double>>();
	EXPECT_EQ(R, (std::vector<double>{ 1, 0, 0, 0, 1, 0, 0, 0, 1 }));
	EXPECT_EQ(n["projection_matrix"]["rows"].as<int>(), 3);
	EXPECT_EQ(n["projection_matrix"]["cols"].as<int>(), 4);
	const auto P = n["projection_matrix"]["data"].as<std::vector<double>>();
	ASSERT_EQ(P.size(), 12u);
	EXPECT_EQ(P[0], c.model.fx());
	EXPECT_EQ(P[2], c.model.cx());
	EXPECT_EQ(P[3], 0.0);
	EXPECT_EQ(P[5], c.model.fy());
	EXPECT_EQ(P[6], c.model.cy());
	EXPECT_EQ(P[10], 1.0);

	std::string err;
	const auto back = parseIntrinsics(text, &err);
	ASSERT_TRUE(back) << err;
	expectSame(c, *back, false);
}

TEST(IntrinsicsIo, ReadsOpenCvsOwnFile)
{
	// Written by OpenCV's calibration sample: 5x1 distortion, fx = fy.
	std::string err;
	const auto c = readIntrinsics(std::string(CALIBD_TEST_DATA) + "/opencv-left/left_intrinsics.yml", &err);
	ASSERT_TRUE(c) << err;
	EXPECT_EQ(c->model.imageSize, cv::Size(640, 480));
	EXPECT_DOUBLE_EQ(c->model.fx(), 5.3591573396163199e+02);
	EXPECT_DOUBLE_EQ(c->model.fy(), 5.3591573396163199e+02);
	EXPECT_DOUBLE_EQ(c->model.cx(), 3.4228315473308373e+02);
	EXPECT_DOUBLE_EQ(c->model.params[CameraModel::K3], 2.3839153080878486e-01);
	EXPECT_DOUBLE_EQ(c->rms, 3.9259098975581364e-01);
	EXPECT_EQ(c->perViewRms.size(), 13u);
	EXPECT_EQ(c->pattern.cols, 9);
	EXPECT_EQ(c->pattern.rows, 6);
}

TEST(IntrinsicsIo, WriteReadBackAndAtomicFailure)
{
	const std::string dir = tempDir();
	const Calibration c = sample();
	std::string err;
	for (OutputFormat f : { OutputFormat::OpenCv, OutputFormat::Ros }) {
		const std::string path = dir + "/out.yaml";
		ASSERT_EQ(writeIntrinsics(path, c, f, "cam", &err), 0) << err;
		const auto back = readIntrinsics(path, &err);
		ASSERT_TRUE(back) << err;
		expectSame(c, *back, false);
	}
	// Into a directory that does not exist: an error that names the path, nothing left behind.
	const std::string missing = dir + "/no/such/dir/out.yaml";
	err.clear();
	EXPECT_LT(writeIntrinsics(missing, c, OutputFormat::OpenCv, "cam", &err), 0);
	EXPECT_NE(err.find("no/such/dir"), std::string::npos) << err;
	EXPECT_FALSE(std::filesystem::exists(dir + "/no"));
	size_t entries = 0;
	for (const auto &e : std::filesystem::directory_iterator(dir)) {
		EXPECT_EQ(e.path().filename(), "out.yaml"); // no temporary files
		++entries;
	}
	EXPECT_EQ(entries, 1u);
	EXPECT_FALSE(readIntrinsics(missing, &err));
	EXPECT_NE(err.find("cannot open"), std::string::npos);
	std::filesystem::remove_all(dir);
}

TEST(IntrinsicsIo, MalformedInputIsRefusedWithAMessage)
{
	const std::string good = renderIntrinsics(sample(), OutputFormat::OpenCv, "cam");
	const char *bad[] = {
		"",
		"%YAML:1.0\n",
		"just a string",
		"[1, 2, 3]",
		"image_width: 640\n",
		"{{{{[[[[",
		"image_width: abc\nimage_height: 480\ncamera_matrix: {rows: 3, cols: 3, data: [1,0,0,0,1,0,0,0,1]}\n"
		"distortion_coefficients: {rows: 1, cols: 5, data: [0,0,0,0,0]}\n",
		"image_width: 640\nimage_height: 480\ncamera_matrix: {rows: 3, cols: 3, data: [1,0,0,0,1,0,0,0]}\n"
		"distortion_coefficients: {rows: 1, cols: 5, data: [0,0,0,0,0]}\n",
		"image_width: 640\nimage_height: 480\ncamera_matrix: {rows: 3, cols: 3, data: [-1,0,0,0,1,0,0,0,1]}\n"
		"distortion_coefficients: {rows: 1, cols: 5, data: [0,0,0,0,0]}\n",
		"image_width: 640\nimage_height: 480\ncamera_matrix: {rows: 3, cols: 3, data: [.nan,0,0,0,1,0,0,0,1]}\n"
		"distortion_coefficients: {rows: 1, cols: 5, data: [0,0,0,0,0]}\n",
		"image_width: -640\nimage_height: 480\ncamera_matrix: {rows: 3, cols: 3, data: [1,0,0,0,1,0,0,0,1]}\n"
		"distortion_coefficients: {rows: 1, cols: 5, data: [0,0,0,0,0]}\n",
		"image_width: 640\nimage_height: 480\ncamera_matrix: {rows: 3, cols: 3, data: [1,0,0,0,1,0,0,0,1]}\n"
		"distortion_coefficients: {rows: 1, cols: 2, data: [0,0]}\n",
		"image_width: 640\nimage_height: 480\ncamera_matrix: {rows: 99999999999, cols: 3, data: []}\n",
	};
	for (const char *text : bad) {
		std::string err;
		EXPECT_FALSE(parseIntrinsics(text, &err)) << text;
		EXPECT_FALSE(err.empty()) << text;
	}
	// Deep nesting, truncation and random byte damage never crash or throw.
	EXPECT_FALSE(parseIntrinsics(std::string(100000, '['), nullptr));
	std::mt19937 rng(1);
	for (size_t cut = 0; cut < good.size(); cut += 7)
		parseIntrinsics(good.substr(0, cut), nullptr);
	for (int i = 0; i < 300; ++i) {
		std::string t = good;
		for (int j = 0; j < 5; ++j)
			t[rng() % t.size()] = static_cast<char>(rng() % 256);
		parseIntrinsics(t, nullptr);
	}
	SUCCEED();
}

TEST(IntrinsicsIo, OutputFormatNames)
{
	EXPECT_EQ(parseOutputFormat("opencv"), OutputFormat::OpenCv);
	EXPECT_EQ(parseOutputFormat("ros"), OutputFormat::Ros);
	EXPECT_FALSE(parseOutputFormat("json"));
}

namespace {

// A calibration of the given kind: the sample's K, the kind's coefficients,
// standard deviations and a covariance over the kind's parameters.
Calibration sampleOfKind(LensKind kind)
{
	Calibration c = sample();
	c.model.kind = kind;
	for (int i = CameraModel::kDistortion; i < CameraModel::kIntrinsicCount; ++i)
		c.model.params[i] = 0.0;
	const std::vector<double> d =
		kind == LensKind::OpenCv8	? std::vector<double>{ 0.61, -0.08, 0.0011, -0.0004, -0.009, 0.95, 0.05, -0.02 }
		: kind == LensKind::DoubleSphere ? std::vector<double>{ -0.183, 0.5911 }
		: kind == LensKind::Eucm	? std::vector<double>{ 0.6123, 1.0871 }
						: std::vector<double>{ 0.041, 0.038, -0.031, 0.0081 };
	for (size_t i = 0; i < d.size(); ++i)
		c.model.params[CameraModel::kDistortion + i] = d[i];
	constexpr int n = CameraModel::kIntrinsicCount;
	c.stddev.fill(0.0);
	c.covariance.assign(n * n, 0.0);
	for (int i = 0; i < c.model.parameterCount(); ++i) {
		if (i == CameraModel::Skew)
			continue;
		c.stddev[i] = 0.01 * (i + 1);
		c.covariance[i * n + i] = c.stddev[i] * c.stddev[i];
	}
	c.covariance[CameraModel::Fx * n + CameraModel::K1] = c.covariance[CameraModel::K1 * n + CameraModel::Fx] = 1e-5;
	return c;
}

// Pixels over the image (every 20 px).
std::vector<cv::Point2d> imageGrid(cv::Size size)
{
	std::vector<cv::Point2d> px;
	for (int v = 0; v < size.height; v += 20)
		for (int u = 0; u < size.width; u += 20)
			px.emplace_back(u, v);
	return px;
}

} // namespace

// The rational and fisheye results load as they are: cv::FileStorage reads 8
// coefficients that cv::undistortPoints takes, or 4 that cv::fisheye takes, and
// both undistort like calibd's own unprojection; the file reads back
// (parseIntrinsics) to the same calibration.
TEST(IntrinsicsIo, RationalAndFisheyeLoadIntoOpenCv)
{
	for (LensKind kind : { LensKind::OpenCv8, LensKind::Fisheye }) {
		SCOPED_TRACE(lensKindName(kind));
		const Calibration c = sampleOfKind(kind);
		const std::string text = renderIntrinsics(c, OutputFormat::OpenCv, "wide");
		cv::FileStorage fs(text, cv::FileStorage::READ | cv::FileStorage::MEMORY | cv::FileStorage::FORMAT_YAML);
		ASSERT_TRUE(fs.isOpened());
		cv::Mat K, D, stds;
		fs["camera_matrix"] >> K;
		fs["distortion_coefficients"] >> D;
		fs["std_deviations"] >> stds;
		EXPECT_EQ(static_cast<std::string>(fs["distortion_model"]), rosDistortionModel(kind));
		ASSERT_EQ(D.total(), static_cast<size_t>(lensDistortionCount(kind)));
		ASSERT_EQ(stds.total(), 4u + lensDistortionCount(kind));

		const std::vector<cv::Point2d> px = imageGrid(c.model.imageSize);
		std::vector<cv::Point2d> theirs;
		if (kind == LensKind::Fisheye)
			cv::fisheye::undistortPoints(px, theirs, K, D);
		else
			cv::undistortPoints(px, theirs, K, D, cv::noArray(), cv::noArray(),
					    cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 200, 1e-12));
		double worst = 0.0;
		int compared = 0;
		for (size_t i = 0; i < px.size(); ++i) {
			cv::Point2d ours;
			if (!c.model.undistort(px[i], &ours))
				continue;
			// In pixels at the focal length: how far apart the two rays land.
			worst = std::max(worst, cv::norm(ours - theirs[i]) * c.model.fx());
			++compared;
		}
		std::printf("%s: %d pixels, calibd's and OpenCV's undistortion within %.2e px\n", lensKindName(kind),
			    compared, worst);
		EXPECT_GT(compared, static_cast<int>(px.size()) * 9 / 10);
		EXPECT_LT(worst, 1e-6);

		std::string err;
		const auto back = parseIntrinsics(text, &err);
		ASSERT_TRUE(back) << err;
		EXPECT_EQ(back->model.kind, kind);
		EXPECT_EQ(back->model.params, c.model.params);
		EXPECT_EQ(back->stddev, c.stddev);
		EXPECT_EQ(back->covariance, c.covariance);
	}
}

// ds and eucm: both formats name the model and carry its 2 coefficients by
// name, say that ROS and OpenCV do not know it, and read back to the same
// calibration; a wrong count or an alpha outside [0, 1] is refused.
TEST(IntrinsicsIo, UnifiedModelsWriteAndReadBack)
{
	for (LensKind kind : { LensKind::DoubleSphere, LensKind::Eucm }) {
		SCOPED_TRACE(lensKindName(kind));
		const Calibration c = sampleOfKind(kind);
		for (OutputFormat format : { OutputFormat::OpenCv, OutputFormat::Ros }) {
			const std::string text = renderIntrinsics(c, format, "wide");
			const std::string name = lensKindName(kind);
			EXPECT_NE(text.find("distortion_model: " + name + "\n"), std::string::npos) << text;
			if (format == OutputFormat::Ros)
				EXPECT_NE(text.find("# " + name + " is no ROS distortion_model"), std::string::npos) << text;
			else
				EXPECT_NE(text.find(kind == LensKind::DoubleSphere ? "# xi alpha (double sphere"
										   : "# alpha beta (extended unified"),
					  std::string::npos)
					<< text;
			std::string err;
			const auto back = parseIntrinsics(text, &err);
			ASSERT_TRUE(back) << err;
			EXPECT_EQ(back->model.kind, kind);
			EXPECT_EQ(back->model.params, c.model.params);
			EXPECT_EQ(back->stddev, c.stddev);
			EXPECT_EQ(back->covariance, c.covariance);
		}
		const std::string text = renderIntrinsics(c, OutputFormat::Ros, "wide");
		// The coefficients' list, replaced.
		auto withCoefficients = [&](const std::string &values, int cols) {
			std::string t = text;
			const size_t at = t.find("distortion_coefficients:");
			const size_t open = t.find("data: [", at) + 7, close = t.find(']', open);
			t.replace(open, close - open, " " + values + " ");
			const size_t colsAt = t.find("cols: 2", at);
			t.replace(colsAt, 7, "cols: " + std::to_string(cols));
			return t;
		};
		std::string err;
		ASSERT_TRUE(parseIntrinsics(withCoefficients(kind == LensKind::DoubleSphere ? "-0.183, 0.5911" : "0.6123, 1.0871", 2), &err))
			<< err;
		EXPECT_FALSE(parseIntrinsics(withCoefficients("0.5, 0.5, 0.1", 3), &err));
		EXPECT_NE(err.find("needs 2 distortion_coefficients"), std::string::npos) << err;
		EXPECT_FALSE(parseIntrinsics(withCoefficients(kind == LensKind::DoubleSphere ? "-0.183, 1.5" : "1.5, 1.0871", 2), &err));
		EXPECT_NE(err.find("alpha must lie in [0, 1]"), std::string::npos) << err;
	}
}

// model: auto's choice is in the file; FileStorage and calibd read it.
TEST(IntrinsicsIo, ModelSelectionIsWritten)
{
	Calibration c = sampleOfKind(LensKind::Fisheye);
	c.modelSelection.ran = true;
	c.modelSelection.chosen = LensKind::Fisheye;
	c.modelSelection.views = 22;
	c.modelSelection.rule = "even_odd";
	c.modelSelection.reason = "fisheye: the lowest held-out RMS (0.310 px)";
	c.modelSelection.candidates = { { LensKind::Fisheye, 8, true, 0.3098, "" },
					{ LensKind::OpenCv5, 9, true, 1.3528, "" },
					{ LensKind::OpenCv8, 12, false, 0.0, "even half: degenerate: \"quoted\"" } };
	const std::string text = renderIntrinsics(c, OutputFormat::OpenCv, "wide");
	cv::FileStorage fs(text, cv::FileStorage::READ | cv::FileStorage::MEMORY | cv::FileStorage::FORMAT_YAML);
	ASSERT_TRUE(fs.isOpened());
	const cv::FileNode s = fs["model_selection"];
	EXPECT_EQ(static_cast<std::string>(s["chosen"]), "fisheye");
	EXPECT_EQ(static_cast<std::string>(s["rule"]), "even_odd");
	EXPECT_EQ(static_cast<int>(s["ran"]), 1);
	EXPECT_EQ(static_cast<int>(s["views"]), 22);
	ASSERT_EQ(s["candidates"].size(), 3u);
	EXPECT_EQ(static_cast<double>(s["candidates"][1]["held_out_rms_px"]), 1.3528);
	EXPECT_EQ(static_cast<std::string>(s["candidates"][2]["error"]), "even half: degenerate: \"quoted\"");
	std::string err;
	EXPECT_TRUE(parseIntrinsics(text, &err)) << err;
	EXPECT_TRUE(parseIntrinsics(renderIntrinsics(c, OutputFormat::Ros, "wide"), &err)) << err;

	// No rule chose: the file says why; a model given says nothing.
	c.modelSelection = {};
	c.modelSelection.views = 3;
	c.modelSelection.reason = "no rule chose: leave-one-out needs at least 4 views, has 3";
	const std::string none = renderIntrinsics(c, OutputFormat::OpenCv, "wide");
	cv::FileStorage fs2(none, cv::FileStorage::READ | cv::FileStorage::MEMORY | cv::FileStorage::FORMAT_YAML);
	ASSERT_TRUE(fs2.isOpened());
	EXPECT_EQ(static_cast<int>(fs2["model_selection"]["ran"]), 0);
	EXPECT_EQ(static_cast<std::string>(fs2["model_selection"]["rule"]), "");
	EXPECT_EQ(static_cast<std::string>(fs2["model_selection"]["reason"]), c.modelSelection.reason);
	c.modelSelection = {};
	EXPECT_EQ(renderIntrinsics(c, OutputFormat::OpenCv, "wide").find("model_selection"), std::string::npos);
}

// ROS camera_info: rational_polynomial with 8 values, equidistant with 4; it
// reads back; a file that says one model and carries another's count is refused.
TEST(IntrinsicsIo, RosLayoutNamesTheModel)
{
	for (LensKind kind : { LensKind::OpenCv8, LensKind::Fisheye }) {
		SCOPED_TRACE(lensKindName(kind));
		const Calibration c = sampleOfKind(kind);
		const std::string text = renderIntrinsics(c, OutputFormat::Ros, "wide");
		const YAML::Node n = YAML::Load(text);
		EXPECT_EQ(n["distortion_model"].as<std::string>(), rosDistortionModel(kind));
		const auto D = n["distortion_coefficients"]["data"].as<std::vector<double>>();
		EXPECT_EQ(D, c.model.distortion());
		EXPECT_EQ(n["distortion_coefficients"]["cols"].as<int>(), lensDistortionCount(kind));
		std::string err;
		const auto back = parseIntrinsics(text, &err);
		ASSERT_TRUE(back) << err;
		EXPECT_EQ(back->model.kind, kind);
		EXPECT_EQ(back->model.params, c.model.params);
	}
	std::string text = renderIntrinsics(sampleOfKind(LensKind::OpenCv8), OutputFormat::Ros, "wide");
	text.replace(text.find("rational_polynomial"), 19, "equidistant");
	std::string err;
	EXPECT_FALSE(parseIntrinsics(text, &err));
	EXPECT_NE(err.find("equidistant needs 4 distortion_coefficients"), std::string::npos) << err;
	// OpenCV's own 8-coefficient file without distortion_model is rational.
	const std::string plain = "%YAML:1.0\n---\nimage_width: 640\nimage_height: 480\ncamera_matrix: !!opencv-matrix\n"
				  "   rows: 3\n   cols: 3\n   dt: d\n   data: [ 500., 0., 320., 0., 500., 240., 0., 0., 1. ]\n"
				  "distortion_coefficients: !!opencv-matrix\n   rows: 1\n   cols: 8\n   dt: d\n"
				  "   data: [ 0.1, 0.01, 0., 0., 0.001, 0.2, 0.02, 0.002 ]\n";
	const auto rational = parseIntrinsics(plain, &err);
	ASSERT_TRUE(rational) << err;
	EXPECT_EQ(rational->model.kind, LensKind::OpenCv8);
	EXPECT_EQ(rational->model.params[CameraModel::K6], 0.002);
}
