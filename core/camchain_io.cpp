#include "camchain_io.h"

#include <cmath>
#include <fstream>
#include <sstream>

#include <opencv2/calib3d.hpp>
#include <yaml-cpp/yaml.h>

#include "atomic_file.h"

namespace calibd {

std::string yamlNumberList(const std::vector<double> &v)
{
	std::ostringstream o;
	o.precision(17);
	o << "[";
	for (size_t i = 0; i < v.size(); ++i)
		o << (i ? ", " : "") << v[i];
	o << "]";
	return o.str();
}

namespace {

// rt_b_a (camera a's coordinates into b's) as Kalibr's 4x4 rows.
std::string transformRows(const RtCamBoard &p, const char *indent)
{
	cv::Matx33d R;
	cv::Rodrigues(p.rvec, R);
	std::ostringstream o;
	for (int r = 0; r < 3; ++r)
		o << indent << "- " << yamlNumberList({ R(r, 0), R(r, 1), R(r, 2), p.tvec[r] }) << "\n";
	o << indent << "- [0.0, 0.0, 0.0, 1.0]\n";
	return o.str();
}

std::string numberText(double v, int digits = 3)
{
	std::ostringstream o;
	o.precision(digits);
	o << v;
	return o.str();
}

} // namespace

bool kalibrModelNames(LensKind kind, std::string *cameraModel, std::string *distortionModel)
{
	// Kalibr's camera models: pinhole, omni (Mei's unified model, intrinsics
	// [xi fu fv pu pv]), ds (double sphere, [xi alpha fu fv pu pv]) and eucm
	// ([alpha beta fu fv pu pv]), each with distortion_model none for the last
	// two. A double-sphere or EUCM lens kind maps to ds or eucm with none here.
	switch (kind) {
	case LensKind::DoubleSphere:
		*cameraModel = "ds", *distortionModel = "none";
		return true;
	case LensKind::Eucm:
		*cameraModel = "eucm", *distortionModel = "none";
		return true;
	case LensKind::OpenCv5:
		*cameraModel = "pinhole", *distortionModel = "radtan";
		return true;
	case LensKind::Fisheye:
		*cameraModel = "pinhole", *distortionModel = "equidistant";
		return true;
	case LensKind::OpenCv8:
		return false;
	}
	return false;
}

double droppedK3CostPx(const CameraModel &model)
{
	if (model.kind != LensKind::OpenCv5 || model.params[CameraModel::K3] == 0.0)
		return 0.0;
	CameraModel without = model;
	without.params[CameraModel::K3] = 0.0;
	const cv::Size size = model.imageSize;
	constexpr int kSteps = 32;
	double worst = 0.0;
	for (int j = 0; j <= kSteps; ++j)
		for (int i = 0; i <= kSteps; ++i) {
			const cv::Point2d px(i * (size.width - 1.0) / kSteps, j * (size.height - 1.0) / kSteps);
			cv::Point2d xy;
			// Only where the model maps the pixel back to itself (beyond its
			// range a strong radial term folds, and undistortion has no answer).
			if (!model.undistort(px, &xy) || !(cv::norm(model.projectNormalized(xy) - px) < 1e-3))
				continue;
			const cv::Point2d moved = without.projectNormalized(xy);
			if (std::isfinite(moved.x) && std::isfinite(moved.y))
				worst = std::max(worst, cv::norm(moved - px));
		}
	return worst;
}

std::optional<std::string> renderCamchain(const std::vector<CamchainCamera> &cameras,
					   std::vector<std::string> *warnings, std::string *why)
{
	std::ostringstream o;
	for (size_t c = 0; c < cameras.size(); ++c) {
		const CameraModel &m = cameras[c].model;
		const std::string key = "cam" + std::to_string(c);
		std::string cameraModel, distortionModel;
		if (!kalibrModelNames(m.kind, &cameraModel, &distortionModel)) {
			if (why)
				*why = key + ": Kalibr has no " + lensKindName(m.kind) + " model";
			return std::nullopt;
		}
		std::vector<double> d = m.distortion();
		o << key << ":\n";
		if (c > 0 && cameras[c].tCnCnm1)
			o << "  T_cn_cnm1:\n" << transformRows(*cameras[c].tCnCnm1, "  ");
		o << "  camera_model: " << cameraModel << "\n";
		// ds and eucm: their two coefficients lead the intrinsics
		// ([xi alpha fu fv pu pv], [alpha beta fu fv pu pv]); no distortion follows.
		const bool unified = distortionModel == "none";
		std::vector<double> intrinsics = unified ? d : std::vector<double>{};
		for (double v : { m.fx(), m.fy(), m.cx(), m.cy() })
			intrinsics.push_back(v);
		if (unified)
			d.clear();
		o << "  intrinsics: " << yamlNumberList(intrinsics) << "\n";
		if (m.kind == LensKind::OpenCv5) {
			if (d[4] != 0.0) {
				const std::string cost = numberText(droppedK3CostPx(m));
				o << "  # k3 = " << numberText(d[4], 17) << " dropped: Kalibr's radtan has k1 k2 p1 p2; without it pixels move by up to " << cost
				  << " px\n";
				if (warnings)
					warnings->push_back(key + ": k3 = " + numberText(d[4]) +
							    " dropped (Kalibr's radtan has no k3): pixels move by up to " + cost +
							    " px");
			}
			d.resize(4);
		}
		o << "  distortion_model: " << distortionModel << "\n";
		o << "  distortion_coeffs: " << yamlNumberList(d) << "\n";
		o << "  resolution: [" << m.imageSize.width << ", " << m.imageSize.height << "]\n";
		if (!cameras[c].rostopic.empty())
			o << "  rostopic: " << cameras[c].rostopic << "\n";
	}
	return o.str();
}

std::vector<CamchainCamera> camchainOfRig(const RigCalibration &rig, const std::vector<std::string> &names)
{
	std::vector<CamchainCamera> out;
	for (size_t c = 0; c < rig.cameras.size(); ++c) {
		CamchainCamera cam;
		cam.model = rig.cameras[c];
		cam.rostopic = "/" + (c < names.size() ? names[c] : "cam" + std::to_string(c)) + "/image_raw";
		if (c > 0 && c < rig.rtCamRef.size())
			cam.tCnCnm1 = composePoses(rig.rtCamRef[c], invertPose(rig.rtCamRef[c - 1]));
		out.push_back(std::move(cam));
	}
	return out;
}

std::optional<std::string> renderKalibrCamchain(const RigCalibration &rig, const std::vector<std::string> &names,
						 std::string *why, std::vector<std::string> *warnings)
{
	return renderCamchain(camchainOfRig(rig, names), warnings, why);
}

bool writeCamchain(const std::string &path, const std::vector<CamchainCamera> &cameras,
		   std::vector<std::string> *warnings, std::string *why)
{
	std::string reason;
	const auto text = renderCamchain(cameras, warnings, &reason);
	if (!text) {
		if (why)
			*why = "camchain '" + path + "' not written: " + reason;
		return false;
	}
	return writeFileAtomic(path, *text, why) >= 0;
}

namespace {

// What went wrong at a key of a camera.
struct ParseError {
	std::string key, what;
};

std::vector<double> numbers(const YAML::Node &n, const std::string &key)
{
	if (!n || !n.IsSequence())
		throw ParseError{ key, n ? "not a list" : "missing" };
	std::vector<double> v;
	for (const YAML::Node &e : n) {
		double x = 0.0;
		if (!e.IsScalar() || !YAML::convert<double>::decode(e, x) || !std::isfinite(x))
			throw ParseError{ key, "holds '" + (e.IsScalar() ? e.Scalar() : std::string("a list")) +
						       "', not a number" };
		v.push_back(x);
	}
	return v;
}

std::vector<double> numbers(const YAML::Node &n, const std::string &key, size_t count, const std::string &which)
{
	std::vector<double> v = numbers(n, key);
	if (v.size() != count)
		throw ParseError{ key, std::to_string(v.size()) + " values, " + which + " has " + std::to_string(count) };
	return v;
}

std::string scalar(const YAML::Node &n, const std::string &key)
{
	if (!n || !n.IsScalar())
		throw ParseError{ key, n ? "not a string" : "missing" };
	return n.Scalar();
}

// A 4x4 row-major rigid transform: rotation (orthonormal, det +1, within
// 1e-6), translation, last row 0 0 0 1.
RtCamBoard transform(const YAML::Node &n, const std::string &key)
{
	if (!n.IsSequence() || n.size() != 4)
		throw ParseError{ key, "not a 4x4 matrix (a list of 4 rows)" };
	cv::Matx44d T;
	for (int r = 0; r < 4; ++r) {
		const std::vector<double> row = numbers(n[r], key + "[" + std::to_string(r) + "]", 4, "a 4x4 row");
		for (int c = 0; c < 4; ++c)
			T(r, c) = row[c];
	}
	if (T(3, 0) != 0.0 || T(3, 1) != 0.0 || T(3, 2) != 0.0 || T(3, 3) != 1.0)
		throw ParseError{ key, "last row is not [0, 0, 0, 1]" };
	const cv::Matx33d R = T.get_minor<3, 3>(0, 0);
	const double off = cv::norm(R.t() * R - cv::Matx33d::eye(), cv::NORM_INF);
	if (!(off <= 1e-6) || !(cv::determinant(R) > 0.0))
		throw ParseError{ key, "not a rotation (R^T R differs from I by " + numberText(off) + ", det " +
					       numberText(cv::determinant(R)) + ")" };
	RtCamBoard p;
	cv::Rodrigues(R, p.rvec);
	p.tvec = cv::Vec3d(T(0, 3), T(1, 3), T(2, 3));
	return p;
}

// Kalibr's ds and eucm ([xi alpha fu fv pu pv], [alpha beta fu fv pu pv],
// distortion_model none): the lens kind, K's four numbers and the two coefficients.
LensKind unifiedCamera(const YAML::Node &cam, const std::string &name, const std::string &cameraModel,
		       std::vector<double> *k, std::vector<double> *d)
{
	const bool ds = cameraModel == "ds";
	const std::vector<double> v = numbers(cam["intrinsics"], name + ".intrinsics", 6,
					      ds ? "ds [xi alpha fu fv pu pv]" : "eucm [alpha beta fu fv pu pv]");
	const std::string distortionModel = scalar(cam["distortion_model"], name + ".distortion_model");
	if (distortionModel != "none")
		throw ParseError{ name + ".distortion_model", "'" + distortionModel + "' on top of " + cameraModel +
								      ": calibd's " + cameraModel + " takes none" };
	const double alpha = ds ? v[1] : v[0];
	if (!(alpha >= 0.0 && alpha <= 1.0))
		throw ParseError{ name + ".intrinsics", "alpha must lie in [0, 1]" };
	if (!ds && !(v[1] > 0.0))
		throw ParseError{ name + ".intrinsics", "beta must be > 0" };
	d->assign(v.begin(), v.begin() + 2);
	k->assign(v.begin() + 2, v.end());
	return ds ? LensKind::DoubleSphere : LensKind::Eucm;
}

// A pinhole camera's K and distortion (radtan, equidistant or none).
LensKind pinholeCamera(const YAML::Node &cam, const std::string &name, std::vector<double> *k,
		       std::vector<double> *d)
{
	*k = numbers(cam["intrinsics"], name + ".intrinsics", 4, "pinhole [fu fv pu pv]");
	const std::string distortionModel = scalar(cam["distortion_model"], name + ".distortion_model");
	LensKind kind = LensKind::OpenCv5;
	size_t coeffs = 0;
	if (distortionModel == "radtan")
		coeffs = 4;
	else if (distortionModel == "equidistant")
		kind = LensKind::Fisheye, coeffs = 4;
	else if (distortionModel == "fov")
		throw ParseError{ name + ".distortion_model", "'fov' is Kalibr's, but calibd has no such lens model" };
	else if (distortionModel != "none")
		throw ParseError{ name + ".distortion_model", "unknown distortion model '" + distortionModel +
								      "' (radtan, equidistant, fov, none)" };
	*d = cam["distortion_coeffs"] || coeffs > 0
		     ? numbers(cam["distortion_coeffs"], name + ".distortion_coeffs", coeffs, distortionModel)
		     : std::vector<double>{};
	return kind;
}

CamchainCamera camera(const YAML::Node &cam, const std::string &name, bool first)
{
	const std::string cameraModel = scalar(cam["camera_model"], name + ".camera_model");
	if (cameraModel == "omni")
		throw ParseError{ name + ".camera_model", "'omni' is Kalibr's, but calibd has no such lens model "
							  "(ds or eucm cover the same lenses)" };
	if (cameraModel != "pinhole" && cameraModel != "ds" && cameraModel != "eucm")
		throw ParseError{ name + ".camera_model", "unknown camera model '" + cameraModel +
								  "' (pinhole, omni, ds, eucm)" };
	std::vector<double> k, d;
	const LensKind kind = cameraModel == "pinhole" ? pinholeCamera(cam, name, &k, &d)
						       : unifiedCamera(cam, name, cameraModel, &k, &d);
	const std::vector<double> res = numbers(cam["resolution"], name + ".resolution", 2, "[width height]");
	if (!(res[0] >= 1.0 && res[1] >= 1.0 && res[0] <= 65536.0 && res[1] <= 65536.0) || res[0] != std::floor(res[0]) ||
	    res[1] != std::floor(res[1]))
		throw ParseError{ name + ".resolution", "width and height must be whole numbers of pixels, > 0" };
	if (!(k[0] > 0.0 && k[1] > 0.0))
		throw ParseError{ name + ".intrinsics", "focal lengths fu, fv must be > 0" };
	CamchainCamera out;
	const cv::Matx33d K(k[0], 0.0, k[2], 0.0, k[1], k[3], 0.0, 0.0, 1.0);
	out.model = CameraModel::fromOpenCv(kind, K, d, cv::Size(static_cast<int>(res[0]), static_cast<int>(res[1])));
	if (cam["rostopic"])
		out.rostopic = scalar(cam["rostopic"], name + ".rostopic");
	if (!first) {
		if (!cam["T_cn_cnm1"])
			throw ParseError{ name + ".T_cn_cnm1", "missing (camera " + name + "'s pose relative to the one before)" };
		out.tCnCnm1 = transform(cam["T_cn_cnm1"], name + ".T_cn_cnm1");
	}
	return out;
}

} // namespace

std::optional<std::vector<CamchainCamera>> parseCamchain(const std::string &text, const std::string &file,
							  std::string *error)
{
	auto fail = [&](const std::string &why) -> std::optional<std::vector<CamchainCamera>> {
		if (error)
			*error = "camchain '" + file + "': " + why;
		return std::nullopt;
	};
	YAML::Node root;
	try {
		root = YAML::Load(text);
	} catch (const YAML::Exception &e) {
		return fail(std::string("not YAML: ") + e.what());
	}
	if (!root.IsMap() || !root["cam0"])
		return fail("key 'cam0': missing (a camchain has cam0, cam1, ...)");
	std::vector<CamchainCamera> cameras;
	try {
		for (int c = 0; root["cam" + std::to_string(c)]; ++c) {
			const std::string name = "cam" + std::to_string(c);
			const YAML::Node cam = root[name];
			if (!cam.IsMap())
				throw ParseError{ name, "not a map of the camera's keys" };
			cameras.push_back(camera(cam, name, c == 0));
		}
	} catch (const ParseError &e) {
		return fail("key '" + e.key + "': " + e.what);
	} catch (const YAML::Exception &e) {
		return fail(std::string("malformed: ") + e.what());
	}
	return cameras;
}

std::optional<std::vector<CamchainCamera>> readCamchain(const std::string &path, std::string *error)
{
	std::ifstream in(path);
	if (!in) {
		if (error)
			*error = "camchain '" + path + "': cannot be read";
		return std::nullopt;
	}
	std::ostringstream text;
	text << in.rdbuf();
	return parseCamchain(text.str(), path, error);
}

} // namespace calibd
