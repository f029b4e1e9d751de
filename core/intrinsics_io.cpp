#include "intrinsics_io.h"

#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstring>
#include <ctime>
#include <fstream>
#include <set>
#include <sstream>

#include <yaml-cpp/yaml.h>

#include "atomic_file.h"
#include "calibd_version.h"

namespace calibd {

namespace {

// cv::FileStorage refuses strings longer than this (CV_FS_MAX_LEN).
constexpr size_t kMaxString = 4000;
constexpr size_t kMaxDocument = 16 * 1024 * 1024;
constexpr size_t kMaxViews = 1000000;

// Shortest text that reads back to exactly the same double; always has a '.' or
// an exponent so that every reader takes it as a real number.
std::string num(double v)
{
	if (std::isnan(v))
		return ".nan";
	if (std::isinf(v))
		return v > 0 ? ".inf" : "-.inf";
	char buf[64];
	const auto r = std::to_chars(buf, buf + sizeof(buf), v);
	std::string s(buf, r.ptr);
	if (s.find_first_of(".e") == std::string::npos)
		s += ".0";
	return s;
}

// A double-quoted YAML scalar that both yaml-cpp and cv::FileStorage read back
// unchanged (printable ASCII and UTF-8 pass through; quotes, backslashes and
// control characters are escaped).
std::string quote(const std::string &in)
{
	std::string s = in;
	if (s.size() > kMaxString) {
		size_t cut = kMaxString;
		while (cut > 0 && (static_cast<unsigned char>(s[cut]) & 0xc0) == 0x80)
			--cut; // do not split a UTF-8 sequence
		s.resize(cut);
	}
	std::string out = "\"";
	for (unsigned char c : s) {
		switch (c) {
		case '"':
			out += "\\\"";
			break;
		case '\\':
			out += "\\\\";
			break;
		case '\n':
			out += "\\n";
			break;
		case '\r':
			out += "\\r";
			break;
		case '\t':
			out += "\\t";
			break;
		default:
			if (c < 0x20 || c == 0x7f) {
				char buf[8];
				snprintf(buf, sizeof(buf), "\\x%02x", c);
				out += buf;
			} else {
				out += static_cast<char>(c);
			}
		}
	}
	return out + "\"";
}

// A map key both readers accept: [A-Za-z0-9_.-], not starting with '-' or '.'.
std::string safeKey(const std::string &k)
{
	std::string out;
	for (unsigned char c : k.substr(0, 200))
		out += (std::isalnum(c) || c == '_' || c == '.' || c == '-') ? static_cast<char>(c) : '_';
	if (out.empty() || out[0] == '-' || out[0] == '.')
		out = "_" + out;
	return out;
}

std::string utcNow()
{
	const time_t t = time(nullptr);
	tm tmv{};
	gmtime_r(&t, &tmv);
	char buf[32];
	strftime(buf, sizeof(buf), "%Y-%m-%dT%H:%M:%SZ", &tmv);
	return buf;
}

// "name: !!opencv-matrix" (OpenCv) or "name:" (Ros) with rows, cols, [dt,] data.
void matrix(std::ostringstream &o, const char *name, int rows, int cols, const std::vector<double> &data,
	    bool opencv)
{
	o << name << ":" << (opencv ? " !!opencv-matrix" : "") << "\n";
	const char *ind = opencv ? "   " : "  ";
	o << ind << "rows: " << rows << "\n" << ind << "cols: " << cols << "\n";
	if (opencv)
		o << ind << "dt: d\n";
	o << ind << "data: [ ";
	for (size_t i = 0; i < data.size(); ++i) {
		if (i)
			o << (i % 4 == 0 ? std::string(",\n") + ind + "     " : std::string(", "));
		o << num(data[i]);
	}
	o << " ]\n";
}

// The names of `names` from index `from` on, space-separated.
std::string joined(const std::vector<std::string> &names, size_t from = 0)
{
	std::string out;
	for (size_t i = from; i < names.size(); ++i)
		out += (out.empty() ? "" : " ") + names[i];
	return out;
}

// The standard deviations written: fx fy cx cy and the kind's coefficients
// (skew has its own key), by index into CameraModel::params.
std::vector<int> stddevIndices(const CameraModel &m)
{
	std::vector<int> idx = { CameraModel::Fx, CameraModel::Fy, CameraModel::Cx, CameraModel::Cy };
	for (int i = CameraModel::kDistortion; i < m.parameterCount(); ++i)
		idx.push_back(i);
	return idx;
}

// Standard deviations, skew and the covariance of the kind's parameters
// (params[0, parameterCount()): for opencv5 the 10 x 10 of fx fy cx cy s k1 k2 p1 p2 k3).
void uncertainties(std::ostringstream &o, const Calibration &c, bool opencv)
{
	const auto &p = c.model.params;
	std::vector<std::string> names = c.model.parameterNames();
	std::vector<double> sd;
	for (int i : stddevIndices(c.model))
		sd.push_back(c.stddev[i]);
	o << "# standard deviations, in the order fx fy cx cy " << joined(names, CameraModel::kDistortion)
	  << " (0 = fixed)\n";
	matrix(o, "std_deviations", static_cast<int>(sd.size()), 1, sd, opencv);
	if (p[CameraModel::Skew] != 0.0 || c.stddev[CameraModel::Skew] != 0.0) {
		o << "skew: " << num(p[CameraModel::Skew]) << "\n";
		o << "skew_std_deviation: " << num(c.stddev[CameraModel::Skew]) << "\n";
	}
	constexpr size_t n = CameraModel::kIntrinsicCount;
	const int m = c.model.parameterCount();
	if (c.covariance.size() == n * n) {
		std::vector<double> block;
		for (int i = 0; i < m; ++i)
			for (int j = 0; j < m; ++j)
				block.push_back(c.covariance[i * n + j]);
		names[CameraModel::Skew] = "s";
		o << "# covariance of " << joined(names) << "\n";
		matrix(o, "intrinsics_covariance", m, m, block, opencv);
	}
}

// How model: auto chose the lens model (the rule, the candidates and their
// held-out RMS), or why no rule could.
void modelSelection(std::ostringstream &o, const ModelSelection &s)
{
	if (!s.ran && s.reason.empty())
		return; // the model was given
	o << "model_selection:\n";
	o << "   ran: " << (s.ran ? 1 : 0) << "\n";
	o << "   rule: " << quote(s.rule) << "\n";
	o << "   chosen: " << quote(lensKindName(s.chosen)) << "\n";
	o << "   reason: " << quote(s.reason) << "\n";
	o << "   views: " << s.views << "\n";
	o << "   candidates:" << (s.candidates.empty() ? " []" : "") << "\n";
	for (const ModelCandidate &c : s.candidates)
		o << "      - { model: " << quote(lensKindName(c.kind)) << ", parameters: " << c.parameters
		  << ", ok: " << (c.ok ? 1 : 0) << ", held_out_rms_px: " << num(c.ok ? c.heldOutRms : 0.0)
		  << ", views: " << c.views << ", error: " << quote(c.error) << " }\n";
}

// Everything besides the layout's own keys; both layouts carry it (ROS ignores it).
void extras(std::ostringstream &o, const Calibration &c, bool opencv)
{
	o << "avg_reprojection_error: " << num(c.rms) << "\n";
	uncertainties(o, c, opencv);
	modelSelection(o, c.modelSelection);
	if (!c.perViewRms.empty())
		matrix(o, "per_view_reprojection_errors", static_cast<int>(c.perViewRms.size()), 1, c.perViewRms, opencv);
	if (!c.poses.empty()) {
		std::vector<double> e;
		for (const auto &pose : c.poses)
			e.insert(e.end(), { pose.rvec[0], pose.rvec[1], pose.rvec[2], pose.tvec[0], pose.tvec[1],
					    pose.tvec[2] });
		o << "# per view: rvec (angle-axis), tvec (m) of T_cam_board\n";
		matrix(o, "extrinsic_parameters", static_cast<int>(c.poses.size()), 6, e, opencv);
	}
	if (c.viewNames.empty()) {
		o << "views: []\n";
	} else {
		o << "views:\n";
		for (const auto &v : c.viewNames)
			o << "   - " << quote(v) << "\n";
	}
	o << "nframes: " << c.viewNames.size() << "\n";
	if (c.pattern.cols > 0 && c.pattern.rows > 0) {
		o << "pattern: " << quote(c.pattern.toString()) << "\n";
		o << "board_width: " << c.pattern.cols << "\n";
		o << "board_height: " << c.pattern.rows << "\n";
		o << "square_size: " << num(c.pattern.squareSize) << "\n";
	}
	o << "corners_used: " << c.cornersUsed << "\n";
	o << "outliers_dropped: " << c.outliersDropped << "\n";
	o << "outlier_threshold_px: " << num(c.outlierThresholdPx) << "\n"; // 0: no corner was judged
	if (!c.droppedViews.empty()) {
		o << "dropped_views:\n";
		for (const auto &v : c.droppedViews)
			o << "   - " << quote(v) << "\n";
	}
	if (!c.unposedViews.empty()) {
		o << "unposed_views:\n";
		for (const auto &v : c.unposedViews)
			o << "   - " << quote(v) << "\n";
	}
	const auto &s = c.summary;
	o << "solver_run: " << (s.run ? 1 : 0) << "\n";
	o << "solver_converged: " << (s.converged ? 1 : 0) << "\n";
	o << "solver_usable: " << (s.usable ? 1 : 0) << "\n";
	o << "solver_iterations: " << s.iterations << "\n";
	o << "solver_initial_cost: " << num(s.initialCost) << "\n";
	o << "solver_final_cost: " << num(s.finalCost) << "\n";
	o << "solver_time_ms: " << num(s.timeMs) << "\n";
	o << "solver_termination: " << quote(s.termination) << "\n";
	o << "solver_warm_start: " << (s.warmStarted ? 1 : 0) << "\n";
	o << "software_version: " << quote(CALIBD_VERSION) << "\n";
	if (!c.provenance.empty()) {
		o << "provenance:\n";
		std::set<std::string> used;
		for (const auto &[k, v] : c.provenance) {
			std::string key = safeKey(k);
			for (int i = 2; used.count(key); ++i)
				key = safeKey(k) + "_" + std::to_string(i);
			used.insert(key);
			o << "   " << key << ": " << quote(v) << "\n";
		}
	}
}

// ---- parsing ----

struct ParseError {
	std::string message;
};

[[noreturn]] void fail(const std::string &m)
{
	throw ParseError{ m };
}

double finite(const YAML::Node &n, const char *what)
{
	const double v = n.as<double>();
	if (!std::isfinite(v))
		fail(std::string(what) + " is not a finite number");
	return v;
}

// A matrix node: {rows, cols, [dt], data: [...]} (OpenCV's !!opencv-matrix or ROS's).
std::vector<double> readMatrix(const YAML::Node &n, const char *what, int *rows, int *cols)
{
	if (!n.IsMap())
		fail(std::string(what) + " is not a matrix (rows, cols, data)");
	const int r = n["rows"].as<int>(), c = n["cols"].as<int>();
	const YAML::Node data = n["data"];
	if (r < 0 || c < 0 || r > 1000000 || c > 1000 || !data.IsSequence())
		fail(std::string(what) + ": bad rows/cols or no data sequence");
	if (data.size() != static_cast<size_t>(r) * static_cast<size_t>(c))
		fail(std::string(what) + ": has " + std::to_string(data.size()) + " values for " + std::to_string(r) +
		     "x" + std::to_string(c));
	std::vector<double> v;
	v.reserve(data.size());
	for (const auto &e : data)
		v.push_back(finite(e, what));
	*rows = r;
	*cols = c;
	return v;
}

std::string readString(const YAML::Node &n)
{
	return n.as<std::string>();
}

bool unifiedKind(LensKind kind)
{
	return kind == LensKind::DoubleSphere || kind == LensKind::Eucm;
}

// What the OpenCV YAML's comment on the coefficients adds: which library's model they are.
const char *modelNote(LensKind kind)
{
	switch (kind) {
	case LensKind::Fisheye:
		return " (cv::fisheye)";
	case LensKind::DoubleSphere:
		return " (double sphere, Usenko et al. 2018, as Basalt and Kalibr: not an OpenCV model)";
	case LensKind::Eucm:
		return " (extended unified model, Khomutenko et al. 2016, as Kalibr: not an OpenCV model)";
	case LensKind::OpenCv5:
	case LensKind::OpenCv8:
		break;
	}
	return "";
}

// The lens kind: distortion_model when there is one (plumb_bob,
// rational_polynomial, equidistant, or our opencv5/opencv8/fisheye), else
// the OpenCV models by their number of coefficients (8 with any of k4 k5 k6
// set is rational).
LensKind parseKind(const YAML::Node &root, const std::vector<double> &D)
{
	if (const auto n = root["distortion_model"]) {
		std::string why;
		const auto kind = parseLensKind(readString(n), &why);
		if (!kind)
			fail("distortion_model: " + why);
		if (*kind == LensKind::Fisheye && D.size() != 4)
			fail("distortion_model equidistant needs 4 distortion_coefficients (k1 k2 k3 k4), got " +
			     std::to_string(D.size()));
		if (*kind == LensKind::OpenCv8 && D.size() < 8)
			fail("distortion_model rational_polynomial needs 8 distortion_coefficients, got " +
			     std::to_string(D.size()));
		if (unifiedKind(*kind)) {
			const bool ds = *kind == LensKind::DoubleSphere;
			if (D.size() != 2)
				fail(std::string("distortion_model ") + lensKindName(*kind) + " needs 2 distortion_coefficients (" +
				     (ds ? "xi alpha" : "alpha beta") + "), got " + std::to_string(D.size()));
			if (!(D[ds ? 1 : 0] >= 0.0 && D[ds ? 1 : 0] <= 1.0))
				fail(std::string(lensKindName(*kind)) + ": alpha must lie in [0, 1]");
			if (!ds && !(D[1] > 0.0))
				fail("eucm: beta must be positive");
		}
		return *kind;
	}
	for (size_t i = 5; i < D.size() && i < 8; ++i)
		if (D[i] != 0.0)
			return LensKind::OpenCv8;
	return LensKind::OpenCv5;
}

// Image size, camera matrix and distortion.
void parseModel(const YAML::Node &root, Calibration *c)
{
	const int w = root["image_width"].as<int>(), h = root["image_height"].as<int>();
	if (w <= 0 || h <= 0 || w > 100000 || h > 100000)
		fail("image size " + std::to_string(w) + "x" + std::to_string(h) + " is out of range");
	c->model.imageSize = { w, h };

	int r = 0, k = 0;
	const auto K = readMatrix(root["camera_matrix"], "camera_matrix", &r, &k);
	if (r != 3 || k != 3)
		fail("camera_matrix must be 3x3");
	if (!(K[0] > 0.0) || !(K[4] > 0.0) || K[3] != 0.0 || K[6] != 0.0 || K[7] != 0.0 || K[8] != 1.0)
		fail("camera_matrix is not [fx s cx; 0 fy cy; 0 0 1] with fx, fy > 0");
	auto &p = c->model.params;
	p[CameraModel::Fx] = K[0];
	p[CameraModel::Skew] = K[1];
	p[CameraModel::Cx] = K[2];
	p[CameraModel::Fy] = K[4];
	p[CameraModel::Cy] = K[5];

	const auto D = readMatrix(root["distortion_coefficients"], "distortion_coefficients", &r, &k);
	if (std::min(r, k) != 1 || D.size() < 2 || D.size() > 14)
		fail("distortion_coefficients must be a vector of 4 to 14 values (k1 k2 p1 p2 [k3 ...]), or 2 for ds and "
		     "eucm");
	c->model.kind = parseKind(root, D);
	if (!unifiedKind(c->model.kind) && D.size() < 4)
		fail("distortion_coefficients must be a vector of 4 to 14 values (k1 k2 p1 p2 [k3 ...])");
	const size_t count = lensDistortionCount(c->model.kind);
	for (size_t i = count; i < D.size(); ++i)
		if (D[i] != 0.0)
			fail(std::string("distortion_coefficients beyond the ") + std::to_string(count) + " of " +
			     rosDistortionModel(c->model.kind) + " (thin-prism/tilted model) are not supported");
	for (size_t i = 0; i < count && i < D.size(); ++i)
		p[CameraModel::kDistortion + i] = D[i];

	if (const auto n = root["skew"]) {
		const double s = finite(n, "skew");
		if (s != p[CameraModel::Skew])
			fail("skew disagrees with camera_matrix");
	}
}

// RMS, standard deviations, covariance, per-view figures, poses and views.
void parseStatistics(const YAML::Node &root, Calibration *c)
{
	int r = 0, k = 0;
	if (const auto n = root["avg_reprojection_error"])
		c->rms = finite(n, "avg_reprojection_error");
	if (const auto n = root["std_deviations"]) {
		const auto s = readMatrix(n, "std_deviations", &r, &k);
		const std::vector<int> idx = stddevIndices(c->model);
		if (s.size() != idx.size())
			fail("std_deviations must have " + std::to_string(idx.size()) + " values (fx fy cx cy " +
			     joined(c->model.parameterNames(), CameraModel::kDistortion) + ")");
		for (size_t i = 0; i < idx.size(); ++i)
			c->stddev[idx[i]] = s[i];
	}
	if (const auto n = root["skew_std_deviation"])
		c->stddev[CameraModel::Skew] = finite(n, "skew_std_deviation");
	if (const auto n = root["intrinsics_covariance"]) {
		const auto block = readMatrix(n, "intrinsics_covariance", &r, &k);
		const int m = c->model.parameterCount();
		if (r != m || k != m)
			fail("intrinsics_covariance must be " + std::to_string(m) + "x" + std::to_string(m) + " for " +
			     lensKindName(c->model.kind));
		constexpr int all = CameraModel::kIntrinsicCount;
		c->covariance.assign(all * all, 0.0);
		for (int i = 0; i < m; ++i)
			for (int j = 0; j < m; ++j)
				c->covariance[i * all + j] = block[i * m + j];
	}
	if (const auto n = root["per_view_reprojection_errors"]) {
		c->perViewRms = readMatrix(n, "per_view_reprojection_errors", &r, &k);
		if (std::min(r, k) > 1)
			fail("per_view_reprojection_errors must be a vector");
	}
	if (const auto n = root["extrinsic_parameters"]) {
		const auto e = readMatrix(n, "extrinsic_parameters", &r, &k);
		if (k != 6)
			fail("extrinsic_parameters must be Nx6 (rvec, tvec)");
		for (int v = 0; v < r; ++v)
			c->poses.push_back({ cv::Vec3d(e[v * 6], e[v * 6 + 1], e[v * 6 + 2]),
					    cv::Vec3d(e[v * 6 + 3], e[v * 6 + 4], e[v * 6 + 5]) });
	}
	if (const auto n = root["views"]) {
		if (!n.IsSequence() || n.size() > kMaxViews)
			fail("views must be a sequence of frame names");
		for (const auto &v : n)
			c->viewNames.push_back(readString(v));
	}

	if (const auto n = root["corners_used"])
		c->cornersUsed = n.as<int>();
	if (const auto n = root["outliers_dropped"])
		c->outliersDropped = n.as<int>();
	if (const auto n = root["outlier_threshold_px"])
		c->outlierThresholdPx = finite(n, "outlier_threshold_px");
	if (const auto n = root["dropped_views"]; n && n.IsSequence())
		for (const auto &v : n)
			c->droppedViews.push_back(readString(v));
	if (const auto n = root["unposed_views"]; n && n.IsSequence())
		for (const auto &v : n)
			c->unposedViews.push_back(readString(v));
}

// The board: our pattern spec, or OpenCV's board_width/board_height.
void parsePattern(const YAML::Node &root, Calibration *c)
{
	if (const auto n = root["pattern"]) {
		std::string err;
		const auto spec = PatternSpec::parse(readString(n), &err);
		if (!spec)
			fail(err);
		c->pattern = *spec;
		// The spec string rounds the square size; the number has it in full.
		if (root["square_size"]) {
			c->pattern.squareSize = finite(root["square_size"], "square_size");
			if (!(c->pattern.squareSize > 0.0))
				fail("square_size must be > 0");
		}
	} else if (root["board_width"] && root["board_height"]) {
		c->pattern.cols = root["board_width"].as<int>();
		c->pattern.rows = root["board_height"].as<int>();
		c->pattern.squareSize = root["square_size"] ? finite(root["square_size"], "square_size") : 1.0;
		if (c->pattern.cols < 2 || c->pattern.rows < 2 || c->pattern.cols > 100 || c->pattern.rows > 100 ||
		    !(c->pattern.squareSize > 0.0))
			fail("board_width/board_height/square_size out of range");
	}

}

// The solver summary and the provenance.
void parseSolver(const YAML::Node &root, Calibration *c)
{
	auto flag = [&](const char *key, bool *out) {
		if (const auto n = root[key])
			*out = n.as<int>() != 0;
	};
	auto &s = c->summary;
	flag("solver_run", &s.run);
	flag("solver_converged", &s.converged);
	flag("solver_usable", &s.usable);
	flag("solver_warm_start", &s.warmStarted);
	if (const auto n = root["solver_iterations"])
		s.iterations = n.as<int>();
	if (const auto n = root["solver_initial_cost"])
		s.initialCost = finite(n, "solver_initial_cost");
	if (const auto n = root["solver_final_cost"])
		s.finalCost = finite(n, "solver_final_cost");
	if (const auto n = root["solver_time_ms"])
		s.timeMs = finite(n, "solver_time_ms");
	if (const auto n = root["solver_termination"])
		s.termination = readString(n);

	if (const auto n = root["provenance"]) {
		if (!n.IsMap())
			fail("provenance must be a map");
		for (const auto &kv : n)
			c->provenance[kv.first.as<std::string>()] = kv.second.as<std::string>();
	}
}

Calibration parseNode(const YAML::Node &root)
{
	if (!root.IsMap())
		fail("not a YAML map");
	for (const char *key : { "image_width", "image_height", "camera_matrix", "distortion_coefficients" })
		if (!root[key])
			fail(std::string("missing ") + key);
	Calibration c;
	parseModel(root, &c);
	parseStatistics(root, &c);
	parsePattern(root, &c);
	parseSolver(root, &c);
	return c;
}

} // namespace

std::optional<OutputFormat> parseOutputFormat(const std::string &s)
{
	if (s == "opencv" || s == "OpenCV" || s == "opencv-yaml")
		return OutputFormat::OpenCv;
	if (s == "ros" || s == "ROS" || s == "camera_info")
		return OutputFormat::Ros;
	return std::nullopt;
}

std::string renderIntrinsics(const Calibration &calib, OutputFormat format, const std::string &cameraName)
{
	const auto &p = calib.model.params;
	const auto K = std::vector<double>{ p[CameraModel::Fx], p[CameraModel::Skew], p[CameraModel::Cx], 0.0,
					    p[CameraModel::Fy], p[CameraModel::Cy], 0.0, 0.0, 1.0 };
	const std::vector<double> D = calib.model.distortion();
	const int nD = static_cast<int>(D.size());
	const std::vector<std::string> names = calib.model.parameterNames();
	const char *model = rosDistortionModel(calib.model.kind);
	std::ostringstream o;

	if (format == OutputFormat::OpenCv) {
		o << "%YAML:1.0\n---\n";
		o << "calibration_time: " << quote(utcNow()) << "\n";
		o << "image_width: " << calib.model.imageSize.width << "\n";
		o << "image_height: " << calib.model.imageSize.height << "\n";
		o << "camera_name: " << quote(cameraName) << "\n";
		matrix(o, "camera_matrix", 3, 3, K, true);
		o << "# " << joined(names, CameraModel::kDistortion) << modelNote(calib.model.kind) << "\n";
		o << "distortion_model: " << model << "\n";
		matrix(o, "distortion_coefficients", 1, nD, D, true);
		extras(o, calib, true);
		return o.str();
	}

	// ROS camera_info (camera_calibration_parsers), then our extras, which it ignores.
	o << "image_width: " << calib.model.imageSize.width << "\n";
	o << "image_height: " << calib.model.imageSize.height << "\n";
	o << "camera_name: " << quote(cameraName) << "\n";
	matrix(o, "camera_matrix", 3, 3, K, false);
	if (unifiedKind(calib.model.kind))
		o << "# " << model << " is no ROS distortion_model: image_geometry cannot undistort with this file\n";
	o << "distortion_model: " << model << "\n";
	matrix(o, "distortion_coefficients", 1, nD, D, false);
	matrix(o, "rectification_matrix", 3, 3, { 1, 0, 0, 0, 1, 0, 0, 0, 1 }, false);
	matrix(o, "projection_matrix", 3, 4,
	       { K[0], K[1], K[2], 0.0, 0.0, K[4], K[5], 0.0, 0.0, 0.0, 1.0, 0.0 }, false);
	o << "# calibd: quality, provenance and solver details (not part of camera_info)\n";
	o << "calibration_time: " << quote(utcNow()) << "\n";
	extras(o, calib, false);
	return o.str();
}

int writeIntrinsics(const std::string &path, const Calibration &calib, OutputFormat format,
		    const std::string &cameraName, std::string *error)
{
	return writeFileAtomic(path, renderIntrinsics(calib, format, cameraName), error);
}

std::optional<Calibration> parseIntrinsics(const std::string &text, std::string *error)
{
	auto failed = [&](const std::string &why) -> std::optional<Calibration> {
		if (error)
			*error = "intrinsics: " + why;
		return std::nullopt;
	};
	if (text.size() > kMaxDocument)
		return failed("document larger than 16 MiB");
	if (text.find('\0') != std::string::npos)
		return failed("document contains a NUL byte");

	// OpenCV's "%YAML:1.0" is not a directive yaml-cpp accepts; drop it (the
	// "---" after it starts the document either way).
	std::string body = text;
	const size_t start = body.find_first_not_of(" \t\r\n");
	if (start != std::string::npos && body.compare(start, 6, "%YAML:") == 0) {
		const size_t eol = body.find('\n', start);
		body.erase(0, eol == std::string::npos ? body.size() : eol + 1);
	}
	try {
		const YAML::Node root = YAML::Load(body);
		return parseNode(root);
	} catch (const ParseError &e) {
		return failed(e.message);
	} catch (const YAML::Exception &e) {
		return failed(std::string("not readable YAML or wrong type: ") + e.what());
	} catch (const std::exception &e) {
		return failed(e.what());
	}
}

std::optional<Calibration> readIntrinsics(const std::string &path, std::string *error)
{
	std::ifstream in(path, std::ios::binary);
	if (!in) {
		if (error)
			*error = "intrinsics: cannot open '" + path + "': " + std::strerror(errno);
		return std::nullopt;
	}
	std::string text;
	char buf[65536];
	while (in.read(buf, sizeof(buf)) || in.gcount() > 0) {
		text.append(buf, static_cast<size_t>(in.gcount()));
		if (text.size() > kMaxDocument) {
			if (error)
				*error = "intrinsics: '" + path + "' is larger than 16 MiB";
			return std::nullopt;
		}
	}
	std::string err;
	auto c = parseIntrinsics(text, &err);
	if (!c && error)
		*error = err + " (in '" + path + "')";
	return c;
}

} // namespace calibd
