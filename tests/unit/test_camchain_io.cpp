// Kalibr's camchain.yaml: read as Kalibr writes it (its documentation's
// sample), written for one camera and a chain, what a dropped k3 costs, and
// malformed files refused with the file, the key and what is wrong.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include <opencv2/calib3d.hpp>
#include <yaml-cpp/yaml.h>

#include "camchain_io.h"

using namespace calibd;

namespace {

// Kalibr's wiki, "YAML formats", the example chain.yaml (T_cam_imu and
// timeshift_cam_imu of its camera-IMU chain kept: a reader must skip them).
const char *kKalibrSample = R"(cam0:
  camera_model: pinhole
  intrinsics: [461.629, 460.152, 362.680, 246.049]
  distortion_model: radtan
  distortion_coeffs: [-0.27695497, 0.06712482, 0.00087538, 0.00011556]
  T_cam_imu:
  - [0.01779318, 0.99967549,-0.01822936, 0.07008565]
  - [-0.9998017, 0.01795239, 0.00860714,-0.01771023]
  - [0.00893160, 0.01807260, 0.99979678, 0.00399246]
  - [0.0, 0.0, 0.0, 1.0]
  timeshift_cam_imu: -8.121e-05
  rostopic: /cam0/image_raw
  resolution: [752, 480]
cam1:
  camera_model: omni
  intrinsics: [0.80065662, 833.006, 830.345, 373.850, 253.749]
  distortion_model: radtan
  distortion_coeffs: [-0.33518750, 0.13211436, 0.00055967, 0.00057686]
  T_cn_cnm1:
  - [ 0.99998854, 0.00216014, 0.00427195,-0.11003785]
  - [-0.00221074, 0.99992702, 0.01187697, 0.00045792]
  - [-0.00424598,-0.01188627, 0.99992034,-0.00064487]
  - [0.0, 0.0, 0.0, 1.0]
  rostopic: /cam1/image_raw
  resolution: [752, 480]
)";

// The sample's second camera as a pinhole one (calibd has no omni model).
std::string pinholeSample()
{
	std::string s = kKalibrSample;
	s.replace(s.find("camera_model: omni"), 18, "camera_model: pinhole");
	s.replace(s.find("[0.80065662, "), 13, "[");
	return s;
}

CameraModel radtanCamera(double k3)
{
	return CameraModel::fromOpenCv(LensKind::OpenCv5, cv::Matx33d(1100, 0, 640, 0, 1101, 360, 0, 0, 1),
				       { -0.12, 0.02, 0.001, -0.0005, k3 }, { 1280, 720 });
}

} // namespace

TEST(Camchain, KalibrsSampleParsesAsKalibrWritesIt)
{
	std::string err;
	const auto omni = parseCamchain(kKalibrSample, "chain.yaml", &err);
	EXPECT_FALSE(omni);
	EXPECT_NE(err.find("chain.yaml"), std::string::npos) << err;
	EXPECT_NE(err.find("cam1.camera_model"), std::string::npos) << err;
	EXPECT_NE(err.find("omni"), std::string::npos) << err;

	const auto chain = parseCamchain(pinholeSample(), "chain.yaml", &err);
	ASSERT_TRUE(chain) << err;
	ASSERT_EQ(chain->size(), 2u);
	const CameraModel &c0 = (*chain)[0].model;
	EXPECT_EQ(c0.kind, LensKind::OpenCv5);
	EXPECT_DOUBLE_EQ(c0.fx(), 461.629);
	EXPECT_DOUBLE_EQ(c0.fy(), 460.152);
	EXPECT_DOUBLE_EQ(c0.cx(), 362.680);
	EXPECT_DOUBLE_EQ(c0.cy(), 246.049);
	EXPECT_EQ(c0.distortion(), (std::vector<double>{ -0.27695497, 0.06712482, 0.00087538, 0.00011556, 0.0 }));
	EXPECT_EQ(c0.imageSize, cv::Size(752, 480));
	EXPECT_EQ((*chain)[0].rostopic, "/cam0/image_raw");
	EXPECT_FALSE((*chain)[0].tCnCnm1);
	// Rows of the 4x4: the rotation's first row, then the translation in the last column.
	ASSERT_TRUE((*chain)[1].tCnCnm1);
	cv::Matx33d R;
	cv::Rodrigues((*chain)[1].tCnCnm1->rvec, R);
	EXPECT_NEAR(R(0, 1), 0.00216014, 1e-7);
	EXPECT_NEAR(R(1, 0), -0.00221074, 1e-7);
	EXPECT_NEAR(R(2, 1), -0.01188627, 1e-7);
	EXPECT_DOUBLE_EQ((*chain)[1].tCnCnm1->tvec[0], -0.11003785);
	EXPECT_DOUBLE_EQ((*chain)[1].tCnCnm1->tvec[2], -0.00064487);
	EXPECT_DOUBLE_EQ((*chain)[1].model.fx(), 833.006);
}

TEST(Camchain, WrittenFileReadsBackTheSameCameras)
{
	std::vector<CamchainCamera> cams(2);
	cams[0].model = radtanCamera(0.0);
	cams[0].rostopic = "/left/image_raw";
	cams[1].model = CameraModel::fromOpenCv(LensKind::Fisheye, cv::Matx33d(280, 0, 399.5, 0, 280.5, 299.5, 0, 0, 1),
						{ 0.012, -0.002, 0.0002, -0.00001 }, { 800, 600 });
	RtCamBoard t;
	t.rvec = cv::Vec3d(0.01, -0.02, 0.003);
	t.tvec = cv::Vec3d(-0.12, 0.001, 0.002);
	cams[1].tCnCnm1 = t;
	std::vector<std::string> warnings;
	std::string why;
	const auto text = renderCamchain(cams, &warnings, &why);
	ASSERT_TRUE(text) << why;
	EXPECT_TRUE(warnings.empty()) << "k3 = 0 drops nothing";
	const YAML::Node y = YAML::Load(*text);
	EXPECT_EQ(y["cam1"]["distortion_model"].as<std::string>(), "equidistant");
	EXPECT_EQ(y["cam0"]["distortion_coeffs"].size(), 4u);
	const auto back = parseCamchain(*text, "x", &why);
	ASSERT_TRUE(back) << why;
	for (size_t c = 0; c < 2; ++c) {
		EXPECT_EQ((*back)[c].model.kind, cams[c].model.kind);
		EXPECT_EQ((*back)[c].model.imageSize, cams[c].model.imageSize);
		for (int i = 0; i < CameraModel::kIntrinsicCount; ++i)
			EXPECT_DOUBLE_EQ((*back)[c].model.params[i], cams[c].model.params[i]) << c << " " << i;
	}
	EXPECT_NEAR(cv::norm((*back)[1].tCnCnm1->rvec - t.rvec), 0.0, 1e-12);
	EXPECT_EQ((*back)[1].tCnCnm1->tvec, t.tvec);

	cams[0].model.kind = LensKind::OpenCv8;
	EXPECT_FALSE(renderCamchain(cams, nullptr, &why));
	EXPECT_NE(why.find("opencv8"), std::string::npos) << why;
	const std::string path = (std::filesystem::temp_directory_path() / "calibd_camchain_none.yaml").string();
	std::filesystem::remove(path);
	EXPECT_FALSE(writeCamchain(path, cams, nullptr, &why));
	EXPECT_FALSE(std::filesystem::exists(path)) << "nothing written";
}

// The cost of a dropped k3 is what the pixels move: about k3 r^7 fx at the
// image corner (r ~ 0.7 here: 1.8 px for k3 = -0.02), in the warning and the file.
TEST(Camchain, DroppedK3IsCountedInPixels)
{
	EXPECT_EQ(droppedK3CostPx(radtanCamera(0.0)), 0.0);
	const double cost = droppedK3CostPx(radtanCamera(-0.02));
	EXPECT_GT(cost, 0.9);
	EXPECT_LT(cost, 3.6);
	EXPECT_GT(droppedK3CostPx(radtanCamera(-0.04)), 1.5 * cost) << "twice the k3, about twice the cost";
	std::vector<CamchainCamera> cams(1);
	cams[0].model = radtanCamera(-0.02);
	std::vector<std::string> warnings;
	std::string why;
	const auto text = renderCamchain(cams, &warnings, &why);
	ASSERT_TRUE(text) << why;
	ASSERT_EQ(warnings.size(), 1u);
	EXPECT_NE(warnings[0].find("k3"), std::string::npos);
	char px[32];
	snprintf(px, sizeof(px), "%.3g px", cost);
	EXPECT_NE(warnings[0].find(px), std::string::npos) << warnings[0] << " / " << px;
	EXPECT_NE(text->find(std::string("# k3 = -0.02")), std::string::npos) << *text;
	EXPECT_NE(text->find(px), std::string::npos) << *text;
}

TEST(Camchain, MalformedFilesAreRefusedWithFileAndKey)
{
	struct Case {
		std::string from, to, key;
	};
	const Case cases[] = {
		{ "camera_model: pinhole\n  intrinsics: [461", "camera_model: kb4\n  intrinsics: [461", "cam0.camera_model" },
		{ "distortion_model: radtan\n  distortion_coeffs: [-0.27", "distortion_model: brown\n  distortion_coeffs: [-0.27",
		  "cam0.distortion_model" },
		{ "0.00087538, 0.00011556]", "0.00087538]", "cam0.distortion_coeffs" },
		{ "[461.629, 460.152, 362.680, 246.049]", "[461.629, 460.152, 362.680]", "cam0.intrinsics" },
		{ "[461.629, 460.152", "[-461.629, 460.152", "cam0.intrinsics" },
		{ "resolution: [752, 480]\ncam1", "resolution: [-752, 480]\ncam1", "cam0.resolution" },
		{ "resolution: [752, 480]\ncam1", "resolution: [752]\ncam1", "cam0.resolution" },
		{ "[ 0.99998854, 0.00216014", "[ 1.5, 0.00216014", "cam1.T_cn_cnm1" },
		{ "[0.0, 0.0, 0.0, 1.0]\n  rostopic: /cam1", "[0.0, 0.0, 1.0, 1.0]\n  rostopic: /cam1", "cam1.T_cn_cnm1" },
		{ "  - [-0.00424598,-0.01188627, 0.99992034,-0.00064487]\n", "", "cam1.T_cn_cnm1" },
		{ "[0.00893160, 0.01807260", "[0.00893160, zero", "" }, // T_cam_imu is not read: accepted
	};
	for (const Case &c : cases) {
		std::string text = pinholeSample();
		const size_t at = text.rfind(c.from);
		ASSERT_NE(at, std::string::npos) << c.from;
		text.replace(at, c.from.size(), c.to);
		std::string err;
		const auto chain = parseCamchain(text, "/data/rig.camchain.yaml", &err);
		if (c.key.empty()) {
			EXPECT_TRUE(chain) << err;
			continue;
		}
		EXPECT_FALSE(chain) << c.to;
		EXPECT_NE(err.find("/data/rig.camchain.yaml"), std::string::npos) << err;
		EXPECT_NE(err.find(c.key), std::string::npos) << err;
	}
	std::string err;
	EXPECT_FALSE(parseCamchain("cam0: [\n", "f.yaml", &err));
	EXPECT_NE(err.find("f.yaml"), std::string::npos);
	EXPECT_FALSE(parseCamchain("cam1: {}\n", "f.yaml", &err));
	EXPECT_NE(err.find("cam0"), std::string::npos) << err;
	EXPECT_FALSE(readCamchain("/nonexistent/camchain.yaml", &err));
	EXPECT_NE(err.find("/nonexistent/camchain.yaml"), std::string::npos);
}

// Kalibr's ds and eucm: their two coefficients lead the intrinsics
// ([xi alpha fu fv pu pv], [alpha beta fu fv pu pv]), distortion_model none,
// as Kalibr's camchain of a double-sphere lens is written.
TEST(Camchain, DoubleSphereAndEucmAsKalibrWritesThem)
{
	const char *kDs = R"(cam0:
  camera_model: ds
  intrinsics: [-0.2, 0.59, 348.5, 348.1, 640.2, 512.3]
  distortion_model: none
  distortion_coeffs: []
  resolution: [1280, 1024]
  rostopic: /cam0/image_raw
cam1:
  camera_model: eucm
  intrinsics: [0.64, 1.08, 351.0, 350.7, 639.1, 511.0]
  distortion_model: none
  distortion_coeffs: []
  T_cn_cnm1:
  - [1.0, 0.0, 0.0, -0.1]
  - [0.0, 1.0, 0.0, 0.0]
  - [0.0, 0.0, 1.0, 0.0]
  - [0.0, 0.0, 0.0, 1.0]
  resolution: [1280, 1024]
)";
	std::string err;
	const auto chain = parseCamchain(kDs, "ds.yaml", &err);
	ASSERT_TRUE(chain) << err;
	const CameraModel &ds = (*chain)[0].model, &eucm = (*chain)[1].model;
	EXPECT_EQ(ds.kind, LensKind::DoubleSphere);
	EXPECT_EQ(ds.distortion(), (std::vector<double>{ -0.2, 0.59 }));
	EXPECT_DOUBLE_EQ(ds.fx(), 348.5);
	EXPECT_DOUBLE_EQ(ds.cy(), 512.3);
	EXPECT_EQ(eucm.kind, LensKind::Eucm);
	EXPECT_EQ(eucm.distortion(), (std::vector<double>{ 0.64, 1.08 }));
	EXPECT_DOUBLE_EQ(eucm.cx(), 639.1);

	std::string why;
	const auto text = renderCamchain(*chain, nullptr, &why);
	ASSERT_TRUE(text) << why;
	const YAML::Node y = YAML::Load(*text);
	EXPECT_EQ(y["cam0"]["camera_model"].as<std::string>(), "ds");
	EXPECT_EQ(y["cam1"]["camera_model"].as<std::string>(), "eucm");
	EXPECT_EQ(y["cam0"]["distortion_model"].as<std::string>(), "none");
	EXPECT_EQ(y["cam0"]["distortion_coeffs"].size(), 0u);
	EXPECT_EQ(y["cam0"]["intrinsics"].as<std::vector<double>>(),
		  (std::vector<double>{ -0.2, 0.59, 348.5, 348.1, 640.2, 512.3 }));
	const auto back = parseCamchain(*text, "x", &why);
	ASSERT_TRUE(back) << why;
	for (size_t c = 0; c < 2; ++c)
		for (int i = 0; i < CameraModel::kIntrinsicCount; ++i)
			EXPECT_DOUBLE_EQ((*back)[c].model.params[i], (*chain)[c].model.params[i]) << c << " " << i;

	const std::pair<std::string, std::string> bad[] = {
		{ "[-0.2, 0.59, 348.5", "[-0.2, 1.59, 348.5" },              // alpha beyond 1
		{ "[0.64, 1.08, 351.0", "[0.64, -1.08, 351.0" },             // beta <= 0
		{ "[-0.2, 0.59, 348.5, 348.1, 640.2, 512.3]", "[348.5, 348.1, 640.2, 512.3]" },
		{ "distortion_model: none\n  distortion_coeffs: []\n  resolution: [1280, 1024]\n  rostopic",
		  "distortion_model: radtan\n  distortion_coeffs: [0, 0, 0, 0]\n  resolution: [1280, 1024]\n  rostopic" },
	};
	for (const auto &[from, to] : bad) {
		std::string s = kDs;
		ASSERT_NE(s.find(from), std::string::npos) << from;
		s.replace(s.find(from), from.size(), to);
		EXPECT_FALSE(parseCamchain(s, "ds.yaml", &err)) << to;
		EXPECT_NE(err.find("ds.yaml"), std::string::npos) << err;
		EXPECT_NE(err.find(s.find(to) < s.find("cam1") ? "cam0." : "cam1."), std::string::npos) << err;
	}
}
