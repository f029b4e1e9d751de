#include "rig_io.h"

#include <cmath>
#include <filesystem>
#include <sstream>

#include <opencv2/calib3d.hpp>
#include <opencv2/core/persistence.hpp>

#include "atomic_file.h"

namespace calibd {

namespace {

cv::Mat cameraMatrix(const CameraModel &m)
{
	return (cv::Mat_<double>(3, 3) << m.fx(), m.skew(), m.cx(), 0.0, m.fy(), m.cy(), 0.0, 0.0, 1.0);
}

cv::Mat distortion(const CameraModel &m)
{
	const std::vector<double> d = m.distortion();
	return cv::Mat(d, true).reshape(1, 1);
}

cv::Mat rotationMatrix(const RtCamBoard &p)
{
	cv::Mat R;
	cv::Rodrigues(cv::Mat(p.rvec), R);
	return R;
}

cv::Mat skewOf(const cv::Mat &t)
{
	const double x = t.at<double>(0), y = t.at<double>(1), z = t.at<double>(2);
	return (cv::Mat_<double>(3, 3) << 0, -z, y, z, 0, -x, -y, x, 0);
}

std::string name(const std::vector<std::string> &names, size_t i)
{
	return i < names.size() ? names[i] : "cam" + std::to_string(i);
}

void writePair(cv::FileStorage &fs, const std::string &prefix, const StereoRectification &s)
{
	const std::pair<const char *, const cv::Mat *> fields[] = {
		{ "R", &s.R },	 { "T", &s.T },	  { "E", &s.E },   { "F", &s.F },  { "R1", &s.R1 },
		{ "R2", &s.R2 }, { "P1", &s.P1 }, { "P2", &s.P2 }, { "Q", &s.Q },
	};
	for (const auto &[key, m] : fields)
		fs << prefix + key << *m;
}

} // namespace

std::optional<StereoRectification> rectifyWithReference(const RigCalibration &rig, int camera)
{
	if (camera <= 0 || camera >= int(rig.cameras.size()) || rig.cameras[0].kind != rig.cameras[camera].kind)
		return std::nullopt;
	if (rig.cameras[0].kind == LensKind::DoubleSphere || rig.cameras[0].kind == LensKind::Eucm)
		return std::nullopt;
	const CameraModel &a = rig.cameras[0], &b = rig.cameras[camera];
	StereoRectification s;
	s.R = rotationMatrix(rig.rtCamRef[camera]);
	s.T = cv::Mat(rig.rtCamRef[camera].tvec, true);
	s.E = skewOf(s.T) * s.R;
	s.F = cameraMatrix(b).inv().t() * s.E * cameraMatrix(a).inv();
	s.F /= s.F.at<double>(2, 2);
	const cv::Mat K1 = cameraMatrix(a), K2 = cameraMatrix(b), D1 = distortion(a), D2 = distortion(b);
	if (a.kind == LensKind::Fisheye)
		cv::fisheye::stereoRectify(K1, D1, K2, D2, a.imageSize, s.R, s.T, s.R1, s.R2, s.P1, s.P2, s.Q,
					   cv::CALIB_ZERO_DISPARITY, a.imageSize, 0.0, 1.0);
	else
		cv::stereoRectify(K1, D1, K2, D2, a.imageSize, s.R, s.T, s.R1, s.R2, s.P1, s.P2, s.Q,
				  cv::CALIB_ZERO_DISPARITY, 0.0);
	return s;
}

std::string renderRigOpenCv(const RigCalibration &rig, const std::vector<std::string> &names)
{
	cv::FileStorage fs(".yaml", cv::FileStorage::WRITE | cv::FileStorage::MEMORY);
	fs << "cameras" << "[";
	for (size_t c = 0; c < rig.cameras.size(); ++c)
		fs << name(names, c);
	fs << "]";
	fs << "reference" << name(names, 0) << "rms" << rig.rms;
	for (size_t c = 0; c < rig.cameras.size(); ++c) {
		const std::string p = "camera_" + std::to_string(c) + "_";
		const CameraModel &m = rig.cameras[c];
		const PoseSigma sigma = poseSigmaOf(rig, c);
		fs << p + "image_width" << m.imageSize.width << p + "image_height" << m.imageSize.height;
		fs << p + "matrix" << cameraMatrix(m) << p + "distortion" << distortion(m);
		fs << p + "model" << lensKindName(m.kind) << p + "distortion_model" << rosDistortionModel(m.kind);
		fs << p + "R" << rotationMatrix(rig.rtCamRef[c]) << p + "T" << cv::Mat(rig.rtCamRef[c].tvec, true);
		fs << p + "sigma_rotation_deg" << sigma.rotationDeg << p + "sigma_translation_mm" << sigma.translationMm;
		fs << p + "rms" << (c < rig.cameraRms.size() ? rig.cameraRms[c] : 0.0);
	}
	for (size_t c = 1; c < rig.cameras.size(); ++c)
		if (const auto s = rectifyWithReference(rig, int(c))) {
			writePair(fs, "pair_" + std::to_string(c) + "_", *s);
			if (c == 1) {
				fs << "M1" << cameraMatrix(rig.cameras[0]) << "D1" << distortion(rig.cameras[0]);
				fs << "M2" << cameraMatrix(rig.cameras[1]) << "D2" << distortion(rig.cameras[1]);
				writePair(fs, "", *s);
			}
		}
	return fs.releaseAndGetString();
}

std::optional<std::string> renderRosStereoCamera(const RigCalibration &rig, const std::vector<std::string> &names,
						  int camera)
{
	const auto s = rectifyWithReference(rig, camera == 0 ? 1 : camera);
	if (!s || camera < 0)
		return std::nullopt;
	const CameraModel &m = rig.cameras[camera];
	const cv::Mat R = camera == 0 ? s->R1 : s->R2, P = camera == 0 ? s->P1 : s->P2, K = cameraMatrix(m);
	auto rows = [](const cv::Mat &M) {
		std::vector<double> v;
		for (int r = 0; r < M.rows; ++r)
			for (int c = 0; c < M.cols; ++c)
				v.push_back(M.at<double>(r, c));
		return v;
	};
	std::ostringstream o;
	o << "image_width: " << m.imageSize.width << "\nimage_height: " << m.imageSize.height << "\n";
	o << "camera_name: " << name(names, camera) << "\n";
	o << "camera_matrix:\n  rows: 3\n  cols: 3\n  data: " << yamlNumberList(rows(K)) << "\n";
	o << "distortion_model: " << rosDistortionModel(m.kind) << "\n";
	o << "distortion_coefficients:\n  rows: 1\n  cols: " << m.distortion().size()
	  << "\n  data: " << yamlNumberList(m.distortion()) << "\n";
	o << "rectification_matrix:\n  rows: 3\n  cols: 3\n  data: " << yamlNumberList(rows(R)) << "\n";
	o << "projection_matrix:\n  rows: 3\n  cols: 4\n  data: " << yamlNumberList(rows(P)) << "\n";
	return o.str();
}

bool writeRigFiles(const std::string &path, const RigCalibration &rig, const std::vector<std::string> &names,
		   std::vector<std::string> *notes, std::string *why)
{
	const std::filesystem::path base = std::filesystem::path(path).replace_extension();
	if (writeFileAtomic(path, renderRigOpenCv(rig, names), why) < 0)
		return false;
	std::string noKalibr;
	if (const auto chain = renderKalibrCamchain(rig, names, &noKalibr, notes)) {
		if (writeFileAtomic(base.string() + ".camchain.yaml", *chain, why) < 0)
			return false;
	} else {
		notes->push_back("no camchain written: " + noKalibr);
	}
	for (size_t c = 0; c < rig.cameras.size() && c < names.size(); ++c) {
		if (const auto ros = renderRosStereoCamera(rig, names, int(c))) {
			if (writeFileAtomic(base.string() + "." + names[c] + ".ros.yaml", *ros, why) < 0)
				return false;
		} else {
			notes->push_back("no ROS stereo file for " + names[c] + ": no rectification with the reference");
		}
	}
	return true;
}

} // namespace calibd
