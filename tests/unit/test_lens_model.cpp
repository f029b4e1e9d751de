#include <cmath>
#include <random>

#include <ceres/jet.h>
#include <gtest/gtest.h>
#include <opencv2/calib3d.hpp>

#include "homography.h"
#include "lens_model.h"
#include "zhang.h"

using namespace calibd;

namespace {

constexpr double kPi = 3.14159265358979323846;

LensModel makeModel(LensKind kind, const cv::Matx33d &K, const std::vector<double> &d, cv::Size size)
{
	std::string error;
	const std::optional<LensModel> m = LensModel::create(kind, K, d, size, &error);
	EXPECT_TRUE(m) << error;
	return m ? *m : LensModel{};
}

// A wide-angle lens with moderate barrel distortion.
LensModel opencv5()
{
	return makeModel(LensKind::OpenCv5, { 900.0, 0.0, 641.5, 0.0, 905.0, 362.25, 0.0, 0.0, 1.0 },
			 { -0.28, 0.09, 0.0007, -0.0004, -0.012 }, { 1280, 720 });
}

// Coefficients of the size a rational fit of a wide lens gives.
LensModel opencv8()
{
	return makeModel(LensKind::OpenCv8, { 610.0, 0.0, 643.0, 0.0, 612.0, 358.0, 0.0, 0.0, 1.0 },
			 { 2.1, 0.55, 0.0006, -0.0003, 0.012, 2.45, 1.1, 0.09 }, { 1280, 720 });
}

// 800x600 with about 200 degrees across the diagonal.
LensModel fisheye()
{
	return makeModel(LensKind::Fisheye, { 280.0, 0.0, 399.5, 0.0, 280.5, 299.5, 0.0, 0.0, 1.0 },
			 { 0.012, -0.002, 0.0002, -0.00001 }, { 800, 600 });
}

// The double sphere on 800x600, about 200 degrees across the diagonal (its
// valid region ends 122 degrees off the axis).
LensModel doubleSphere()
{
	return makeModel(LensKind::DoubleSphere, { 245.0, 0.0, 401.0, 0.0, 245.5, 298.0, 0.0, 0.0, 1.0 }, { -0.2, 0.6 },
			 { 800, 600 });
}

// EUCM on 800x600, about 200 degrees across the diagonal (valid to 133 degrees).
LensModel eucm()
{
	return makeModel(LensKind::Eucm, { 285.0, 0.0, 398.0, 0.0, 285.5, 301.0, 0.0, 0.0, 1.0 }, { 0.6, 1.1 },
			 { 800, 600 });
}

std::vector<LensModel> allModels()
{
	return { opencv5(), opencv8(), fisheye(), doubleSphere(), eucm() };
}

bool unified(LensKind kind)
{
	return kind == LensKind::DoubleSphere || kind == LensKind::Eucm;
}

// A camera-frame point at angle theta off the axis, azimuth phi, distance d.
cv::Point3d pointAt(double theta, double phi, double d)
{
	return { d * std::sin(theta) * std::cos(phi), d * std::sin(theta) * std::sin(phi), d * std::cos(theta) };
}

// Random points whose rays lie within maxTheta of the axis (and inside the valid region).
std::vector<cv::Point3d> randomPoints(const LensModel &m, double maxTheta, int count, uint32_t seed)
{
	std::mt19937 rng(seed);
	auto u = [&](double lo, double hi) { return std::uniform_real_distribution<double>(lo, hi)(rng); };
	const double rValid = m.validRadius();
	const double limit = lensSeesBehind(m.kind) ? std::min(maxTheta, 0.98 * rValid)
							  : std::min(maxTheta, std::atan(0.98 * rValid));
	std::vector<cv::Point3d> pts;
	for (int i = 0; i < count; ++i)
		pts.push_back(pointAt(u(0.0, limit), u(-kPi, kPi), u(0.3, 8.0)));
	return pts;
}

cv::Vec3d unit(const cv::Point3d &p)
{
	const cv::Vec3d v(p.x, p.y, p.z);
	return v / cv::norm(v);
}

// Half the diagonal field of view of a model's image size, as a bound for sampling.
double fieldAngle(const LensModel &m)
{
	return lensSeesBehind(m.kind) ? 85.0 * kPi / 180.0 : 60.0 * kPi / 180.0;
}

} // namespace

TEST(LensModel, NamesAndParsing)
{
	const LensKind kinds[] = { LensKind::OpenCv5, LensKind::OpenCv8, LensKind::Fisheye, LensKind::DoubleSphere,
				   LensKind::Eucm };
	const char *names[] = { "opencv5", "opencv8", "fisheye", "ds", "eucm" };
	const char *ros[] = { "plumb_bob", "rational_polynomial", "equidistant", "ds", "eucm" };
	const int counts[] = { 5, 8, 4, 2, 2 };
	for (int i = 0; i < 5; ++i) {
		EXPECT_STREQ(lensKindName(kinds[i]), names[i]);
		EXPECT_STREQ(rosDistortionModel(kinds[i]), ros[i]);
		EXPECT_EQ(lensDistortionCount(kinds[i]), counts[i]);
		std::string error;
		EXPECT_EQ(parseLensKind(names[i], &error), kinds[i]);
		EXPECT_EQ(parseLensKind(ros[i], &error), kinds[i]);
	}
	EXPECT_EQ(opencv8().parameterNames(),
		  (std::vector<std::string>{ "fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2", "k3", "k4", "k5", "k6" }));
	EXPECT_EQ(fisheye().parameterNames(), (std::vector<std::string>{ "fx", "fy", "cx", "cy", "k1", "k2", "k3", "k4" }));
	EXPECT_EQ(opencv5().parameterNames().size(), 9u);
	EXPECT_EQ(doubleSphere().parameterNames(), (std::vector<std::string>{ "fx", "fy", "cx", "cy", "xi", "alpha" }));
	EXPECT_EQ(eucm().parameterNames(), (std::vector<std::string>{ "fx", "fy", "cx", "cy", "alpha", "beta" }));
	EXPECT_EQ(parseLensKind("double_sphere", nullptr), LensKind::DoubleSphere);
	EXPECT_EQ(parseLensKind("extended_unified", nullptr), LensKind::Eucm);
	EXPECT_TRUE(lensSeesBehind(LensKind::DoubleSphere) && lensSeesBehind(LensKind::Eucm) &&
		    lensSeesBehind(LensKind::Fisheye));
	EXPECT_FALSE(lensSeesBehind(LensKind::OpenCv5) || lensSeesBehind(LensKind::OpenCv8));
}

TEST(LensModel, BadNamesAndParametersRefused)
{
	for (const char *bad : { "", "Fisheye", "opencv", "opencv 5", "plumb bob", "kannala_brandt", "fisheye " }) {
		std::string error;
		EXPECT_FALSE(parseLensKind(bad, &error)) << bad;
		EXPECT_NE(error.find("'" + std::string(bad) + "'"), std::string::npos) << error;
		EXPECT_NE(error.find("opencv5, opencv8, fisheye, ds (double_sphere) or eucm"), std::string::npos) << error;
	}
	const cv::Matx33d K(500, 0, 320, 0, 500, 240, 0, 0, 1);
	std::string error;
	EXPECT_FALSE(LensModel::create(LensKind::Fisheye, K, { 0, 0, 0, 0, 0 }, { 640, 480 }, &error));
	EXPECT_NE(error.find("expected 4 distortion coefficients, got 5"), std::string::npos) << error;
	EXPECT_FALSE(LensModel::create(LensKind::OpenCv8, K, { 0, 0, 0, 0, 0 }, { 640, 480 }, &error));
	EXPECT_FALSE(LensModel::create(LensKind::DoubleSphere, K, { 0.1, 1.2 }, { 640, 480 }, &error));
	EXPECT_NE(error.find("alpha must lie in [0, 1]"), std::string::npos) << error;
	EXPECT_FALSE(LensModel::create(LensKind::Eucm, K, { -0.1, 1.0 }, { 640, 480 }, &error));
	EXPECT_FALSE(LensModel::create(LensKind::Eucm, K, { 0.5, 0.0 }, { 640, 480 }, &error));
	EXPECT_NE(error.find("beta must be positive"), std::string::npos) << error;
	EXPECT_FALSE(LensModel::create(LensKind::OpenCv5, K, { NAN, 0, 0, 0, 0 }, { 640, 480 }, &error));
	EXPECT_FALSE(LensModel::create(LensKind::OpenCv5, { -5, 0, 320, 0, 500, 240, 0, 0, 1 }, { 0, 0, 0, 0, 0 },
				       { 640, 480 }, &error));
	EXPECT_FALSE(LensModel::create(LensKind::OpenCv5, { 500, 1, 320, 0, 500, 240, 0, 0, 1 }, { 0, 0, 0, 0, 0 },
				       { 640, 480 }, &error));
	EXPECT_NE(error.find("skew"), std::string::npos) << error;
	EXPECT_FALSE(LensModel::create(LensKind::OpenCv5, K, { 0, 0, 0, 0, 0 }, { 0, 480 }, &error));

	// A hand-built model with the wrong number of parameters projects nothing.
	LensModel broken = opencv5();
	broken.params.pop_back();
	cv::Point2d uv;
	cv::Vec3d ray;
	EXPECT_FALSE(broken.project({ 0.1, 0.1, 1.0 }, &uv));
	EXPECT_FALSE(broken.projectWithJacobian({ 0.1, 0.1, 1.0 }, &uv, nullptr, nullptr));
	EXPECT_FALSE(broken.unproject({ 100, 100 }, &ray));
}

TEST(LensModel, ProjectionEqualsOpenCv)
{
	for (const LensModel &m : allModels()) {
		SCOPED_TRACE(lensKindName(m.kind));
		const std::vector<cv::Point3d> pts = randomPoints(m, fieldAngle(m), 2000, 7);
		if (unified(m.kind))
			continue; // OpenCV has no ds or eucm (UnifiedModelsFollowTheirGeometry)
		const cv::Mat K(m.cameraMatrix());
		const cv::Mat D(m.distortion(), true);
		std::vector<cv::Point2d> ref;
		if (m.kind == LensKind::Fisheye)
			cv::fisheye::projectPoints(pts, ref, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), K, D);
		else
			cv::projectPoints(pts, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), K, D, ref);
		ASSERT_EQ(ref.size(), pts.size());
		for (size_t i = 0; i < pts.size(); ++i) {
			cv::Point2d uv, uvN;
			ASSERT_TRUE(m.project(pts[i], &uv));
			EXPECT_LE(cv::norm(uv - ref[i]), 1e-9 * cv::norm(ref[i])) << pts[i];
			ASSERT_TRUE(m.projectNormalized({ pts[i].x / pts[i].z, pts[i].y / pts[i].z }, &uvN));
			EXPECT_LE(cv::norm(uvN - ref[i]), 1e-9 * cv::norm(ref[i])) << pts[i];
		}
	}
}

// The papers' constructions: the double sphere puts the point on the unit
// sphere, shifts it by xi along the axis onto a second unit sphere and
// projects that from alpha / (1 - alpha) behind its centre; eucm puts it on
// the ellipsoid beta (x^2 + y^2) + z^2 = 1 and projects from the same place.
cv::Point2d unifiedByConstruction(const LensModel &m, const cv::Point3d &p)
{
	const double *k = m.params.data() + LensModel::Distortion;
	const bool ds = m.kind == LensKind::DoubleSphere;
	const double alpha = ds ? k[1] : k[0];
	cv::Vec3d s(p.x, p.y, p.z);
	if (ds) {
		s = s / cv::norm(s) + cv::Vec3d(0, 0, k[0]);
		s /= cv::norm(s);
	} else {
		s /= std::sqrt(k[1] * (p.x * p.x + p.y * p.y) + p.z * p.z);
	}
	const double z = s[2] + alpha / (1.0 - alpha);
	return { m.cx() + m.fx() * s[0] / ((1.0 - alpha) * z), m.cy() + m.fy() * s[1] / ((1.0 - alpha) * z) };
}

TEST(LensModel, UnifiedModelsFollowTheirGeometry)
{
	for (const LensModel &m : { doubleSphere(), eucm() }) {
		SCOPED_TRACE(lensKindName(m.kind));
		const double rValid = m.validRadius();
		EXPECT_GT(rValid, 120.0 * kPi / 180.0);
		for (const cv::Point3d &p : randomPoints(m, kPi, 2000, 23)) {
			cv::Point2d uv;
			ASSERT_TRUE(m.project(p, &uv)) << p;
			EXPECT_LE(cv::norm(uv - unifiedByConstruction(m, p)), 1e-10 * cv::norm(uv)) << p;
		}
		// The valid region ends at rValid in every direction; the radial map
		// rises all the way there, and at the edge (alpha > 0.5) it folds: its
		// slope in theta vanishes (the double sphere's edge of w2 is the fold
		// for xi = 0, a degree inside it otherwise).
		auto radius = [](const LensModel &l, double theta, double phi) {
			cv::Point2d uv;
			EXPECT_TRUE(l.project(pointAt(theta, phi, 1.0), &uv)) << theta;
			return std::hypot((uv.x - l.cx()) / l.fx(), (uv.y - l.cy()) / l.fy());
		};
		LensModel onFold = m;
		if (m.kind == LensKind::DoubleSphere)
			onFold.params[LensModel::Distortion] = 0.0;
		const double edge = onFold.validRadius();
		for (double phi = -kPi; phi < kPi; phi += 0.7) {
			cv::Point2d uv;
			EXPECT_TRUE(m.project(pointAt(rValid * (1.0 - 1e-9), phi, 2.0), &uv));
			EXPECT_FALSE(m.project(pointAt(rValid * (1.0 + 1e-9), phi, 2.0), &uv));
			for (double t = 0.01; t < rValid; t += 0.01)
				ASSERT_GT(radius(m, t, phi), radius(m, t - 0.01, phi)) << t;
			const double h = 1e-5, t = edge - 2.0 * h;
			const double slopeEdge = (radius(onFold, t + h, phi) - radius(onFold, t - h, phi)) / (2.0 * h);
			const double slopeCentre = radius(onFold, h, phi) / h;
			EXPECT_LT(std::abs(slopeEdge), 1e-3 * slopeCentre) << phi;
		}
		// Beyond the fold's image no pixel unprojects; inside it every pixel
		// does, the image corners looking backwards.
		const double peak = radius(m, rValid * (1.0 - 1e-12), 0.0);
		cv::Vec3d ray;
		EXPECT_FALSE(m.unproject({ m.cx() + 1.001 * peak * m.fx(), m.cy() }, &ray));
		ASSERT_TRUE(m.unproject({ m.cx() + 0.999 * peak * m.fx(), m.cy() }, &ray));
		EXPECT_LT(ray[2], 0.0);
		const double W = m.imageSize.width, H = m.imageSize.height;
		for (const cv::Point2d corner : { cv::Point2d(-0.5, -0.5), cv::Point2d(W - 0.5, H - 0.5) }) {
			ASSERT_TRUE(m.unproject(corner, &ray, rValid)) << corner;
			EXPECT_LT(ray[2], -0.1) << corner;
		}
	}
}

TEST(LensModel, OpenCv5EqualsCameraModelConvention)
{
	// The centre of the image maps to (cx, cy); opencv8 with k4..k6 = 0 is opencv5.
	const LensModel a = opencv5();
	LensModel b = a;
	b.kind = LensKind::OpenCv8;
	b.params.insert(b.params.end(), { 0.0, 0.0, 0.0 });
	for (const cv::Point3d &p : randomPoints(a, 0.9, 200, 3)) {
		cv::Point2d ua, ub;
		ASSERT_TRUE(a.project(p, &ua));
		ASSERT_TRUE(b.project(p, &ub));
		EXPECT_LE(cv::norm(ua - ub), 1e-12 * cv::norm(ua));
	}
	cv::Point2d c;
	ASSERT_TRUE(a.project({ 0, 0, 2 }, &c));
	EXPECT_EQ(c, cv::Point2d(a.cx(), a.cy()));
}

TEST(LensModel, UnprojectionInvertsProjection)
{
	for (const LensModel &m : allModels()) {
		SCOPED_TRACE(lensKindName(m.kind));
		const double rValid = m.validRadius();
		// Up to 110 degrees off the axis for the fisheye, the whole valid region otherwise.
		const double maxTheta = lensSeesBehind(m.kind) ? 110.0 * kPi / 180.0 : 0.5 * kPi;
		std::vector<cv::Point3d> pts = randomPoints(m, maxTheta, 3000, 11);
		if (lensSeesBehind(m.kind)) {
			for (double phi = -kPi; phi < kPi; phi += 0.1)
				pts.push_back(pointAt(100.0 * kPi / 180.0, phi, 2.0));
		}
		pts.push_back({ 0.0, 0.0, 3.0 });
		int behind = 0;
		for (const cv::Point3d &p : pts) {
			cv::Point2d uv;
			cv::Vec3d ray;
			ASSERT_TRUE(m.project(p, &uv)) << p;
			ASSERT_TRUE(m.unproject(uv, &ray, rValid)) << p << " -> " << uv;
			EXPECT_LE(cv::norm(ray - unit(p)), 1e-9) << p;
			behind += ray[2] < 0.0;
			// And back: the ray projects onto the pixel it came from.
			cv::Point2d back;
			ASSERT_TRUE(m.project({ ray[0], ray[1], ray[2] }, &back));
			EXPECT_LE(cv::norm(back - uv), 1e-9 * cv::norm(uv));
		}
		if (lensSeesBehind(m.kind)) {
			EXPECT_GT(behind, 100); // rays at 100 degrees have z < 0
		}
	}
}

TEST(LensModel, FisheyeSeesTheWholeImage)
{
	// Every pixel of the 197-degree lens has a ray; the image corners look backwards.
	const LensModel m = fisheye();
	const double rValid = m.validRadius();
	EXPECT_EQ(rValid, kPi); // this lens never folds
	const double W = m.imageSize.width, H = m.imageSize.height;
	for (const cv::Point2d corner : { cv::Point2d(-0.5, -0.5), cv::Point2d(W - 0.5, -0.5), cv::Point2d(-0.5, H - 0.5),
					  cv::Point2d(W - 0.5, H - 0.5) }) {
		cv::Vec3d ray;
		ASSERT_TRUE(m.unproject(corner, &ray, rValid));
		EXPECT_LT(ray[2], -0.1) << corner;
		EXPECT_NEAR(cv::norm(ray), 1.0, 1e-12);
	}
}

TEST(LensModel, UnprojectionEqualsOpenCv)
{
	for (const LensModel &m : allModels()) {
		SCOPED_TRACE(lensKindName(m.kind));
		if (unified(m.kind))
			continue; // OpenCV has no ds or eucm (UnifiedUnprojectionIsTheClosedForm)
		// Where OpenCV's iterations are defined and converge: in front of
		// the camera, moderate angles.
		const double maxTheta = m.kind == LensKind::Fisheye ? 80.0 * kPi / 180.0 : 45.0 * kPi / 180.0;
		std::vector<cv::Point2d> pixels;
		for (const cv::Point3d &p : randomPoints(m, maxTheta, 500, 5)) {
			cv::Point2d uv;
			ASSERT_TRUE(m.project(p, &uv));
			pixels.push_back(uv);
		}
		const cv::Mat K(m.cameraMatrix());
		const cv::Mat D(m.distortion(), true);
		std::vector<cv::Point2d> ref;
		const cv::TermCriteria criteria(cv::TermCriteria::COUNT, 1000, 0.0);
		if (m.kind == LensKind::Fisheye)
			cv::fisheye::undistortPoints(pixels, ref, K, D, cv::noArray(), cv::noArray(),
						     cv::TermCriteria(cv::TermCriteria::COUNT, 100, 0.0));
		else
			cv::undistortPoints(pixels, ref, K, D, cv::noArray(), cv::noArray(), criteria);
		ASSERT_EQ(ref.size(), pixels.size());
		for (size_t i = 0; i < pixels.size(); ++i) {
			cv::Vec3d ray;
			ASSERT_TRUE(m.unproject(pixels[i], &ray));
			const cv::Point2d xy(ray[0] / ray[2], ray[1] / ray[2]);
			EXPECT_LE(cv::norm(xy - ref[i]), 1e-9 * std::max(1.0, cv::norm(ref[i]))) << pixels[i];
		}
	}
}

TEST(LensModel, JacobiansMatchCentralDifferences)
{
	for (const LensModel &m : allModels()) {
		SCOPED_TRACE(lensKindName(m.kind));
		const int n = m.parameterCount();
		const double maxTheta = lensSeesBehind(m.kind) ? 110.0 * kPi / 180.0 : 50.0 * kPi / 180.0;
		std::vector<cv::Point3d> pts = randomPoints(m, maxTheta, 200, 13);
		pts.push_back({ 0.0, 0.0, 2.0 });   // on the axis
		pts.push_back({ 3e-6, -2e-6, 1.5 }); // near it (the fisheye's series)
		for (const cv::Point3d &p : pts) {
			cv::Point2d uv;
			std::vector<double> dP(6), dI(2 * n);
			ASSERT_TRUE(m.projectWithJacobian(p, &uv, dP.data(), dI.data())) << p;
			cv::Point2d ref;
			ASSERT_TRUE(m.project(p, &ref));
			EXPECT_LE(cv::norm(uv - ref), 1e-12 * cv::norm(ref));
			for (int c = 0; c < 3; ++c) {
				const double h = 1e-6 * std::max(1e-3, cv::norm(cv::Vec3d(p.x, p.y, p.z)));
				cv::Point3d a = p, b = p;
				(&a.x)[c] += h;
				(&b.x)[c] -= h;
				cv::Point2d ua, ub;
				ASSERT_TRUE(m.project(a, &ua) && m.project(b, &ub));
				const cv::Point2d num = (ua - ub) / (2.0 * h);
				const double tol = 1e-6 * std::max({ 1.0, std::abs(num.x), std::abs(num.y) });
				EXPECT_NEAR(dP[c], num.x, tol) << p << " d/dP" << c;
				EXPECT_NEAR(dP[3 + c], num.y, tol) << p << " d/dP" << c;
			}
			for (int c = 0; c < n; ++c) {
				const double h = 1e-5 * std::max(1.0, std::abs(m.params[c]));
				LensModel a = m, b = m;
				a.params[c] += h;
				b.params[c] -= h;
				cv::Point2d ua, ub;
				ASSERT_TRUE(a.project(p, &ua) && b.project(p, &ub));
				const cv::Point2d num = (ua - ub) / (2.0 * h);
				const double tol = 1e-6 * std::max({ 1.0, std::abs(num.x), std::abs(num.y) });
				EXPECT_NEAR(dI[c], num.x, tol) << p << " d/d" << m.parameterNames()[c];
				EXPECT_NEAR(dI[n + c], num.y, tol) << p << " d/d" << m.parameterNames()[c];
			}
		}
	}
}

// d(u, v)/d(point, params) by automatic differentiation of projectPoint.
bool autodiffJacobian(const LensModel &m, const cv::Point3d &p, double dP[6], double *dI)
{
	using J = ceres::Jet<double, 3 + LensModel::kMaxParameters>;
	const int n = m.parameterCount();
	std::vector<J> intr;
	for (int i = 0; i < n; ++i)
		intr.emplace_back(m.params[i], 3 + i);
	const J pt[3] = { J(p.x, 0), J(p.y, 1), J(p.z, 2) };
	J uv[2];
	if (!LensModel::projectPoint(m.kind, intr.data(), pt, uv))
		return false;
	for (int r = 0; r < 2; ++r) {
		for (int c = 0; c < 3; ++c)
			dP[3 * r + c] = uv[r].v[c];
		for (int c = 0; c < n; ++c)
			dI[n * r + c] = uv[r].v[3 + c];
	}
	return true;
}

TEST(LensModel, JacobiansMatchAutodiff)
{
	for (const LensModel &m : allModels()) {
		SCOPED_TRACE(lensKindName(m.kind));
		const int n = m.parameterCount();
		const double maxTheta = lensSeesBehind(m.kind) ? 150.0 * kPi / 180.0 : 60.0 * kPi / 180.0;
		std::vector<cv::Point3d> pts = randomPoints(m, maxTheta, 500, 17);
		pts.push_back({ 0.0, 0.0, 2.0 });
		pts.push_back({ 3e-6, -2e-6, 1.5 });
		pts.push_back({ 2e-5, 1e-5, 0.9 }); // just off the fisheye's series
		for (const cv::Point3d &p : pts) {
			cv::Point2d uv;
			std::vector<double> dP(6), dI(2 * n), aP(6), aI(2 * n);
			ASSERT_TRUE(m.projectWithJacobian(p, &uv, dP.data(), dI.data())) << p;
			ASSERT_TRUE(autodiffJacobian(m, p, aP.data(), aI.data())) << p;
			double scaleP = 1.0, scaleI = 1.0;
			for (double v : aP)
				scaleP = std::max(scaleP, std::abs(v));
			for (double v : aI)
				scaleI = std::max(scaleI, std::abs(v));
			for (int i = 0; i < 6; ++i)
				EXPECT_NEAR(dP[i], aP[i], 1e-12 * scaleP) << p << " point " << i;
			for (int i = 0; i < 2 * n; ++i)
				EXPECT_NEAR(dI[i], aI[i], 1e-12 * scaleI) << p << " " << m.parameterNames()[i % n];
		}
	}
}

TEST(LensModel, FoldedRegionsReported)
{
	const cv::Matx33d K(500, 0, 320, 0, 500, 240, 0, 0, 1);
	// opencv5 with k1 = -0.5: r (1 - r^2 / 2) peaks at r = sqrt(2/3).
	const LensModel barrel = makeModel(LensKind::OpenCv5, K, { -0.5, 0, 0, 0, 0 }, { 640, 480 });
	EXPECT_NEAR(barrel.validRadius(), std::sqrt(2.0 / 3.0), 1e-12);
	// opencv8 with k4 = 1: r / (1 + r^2) peaks at r = 1.
	const LensModel rational = makeModel(LensKind::OpenCv8, K, { 0, 0, 0, 0, 0, 1, 0, 0 }, { 640, 480 });
	EXPECT_NEAR(rational.validRadius(), 1.0, 1e-12);
	// opencv8 with k4 = -1: the denominator 1 - r^2 vanishes at r = 1.
	const LensModel pole = makeModel(LensKind::OpenCv8, K, { 0, 0, 0, 0, 0, -1, 0, 0 }, { 640, 480 });
	EXPECT_NEAR(pole.validRadius(), 1.0, 1e-12);
	// fisheye with k1 = -0.1: theta (1 - 0.1 theta^2) peaks at theta = sqrt(1 / 0.3).
	const LensModel fold = makeModel(LensKind::Fisheye, K, { -0.1, 0, 0, 0 }, { 640, 480 });
	EXPECT_NEAR(fold.validRadius(), std::sqrt(1.0 / 0.3), 1e-12);
	// No distortion: the pinhole never folds.
	EXPECT_EQ(makeModel(LensKind::OpenCv5, K, { 0, 0, 0, 0, 0 }, { 640, 480 }).validRadius(),
		  std::numeric_limits<double>::infinity());

	struct Case {
		const LensModel *m;
		double peakRadius; // the largest distorted radius of the valid region
	};
	const double rb = std::sqrt(2.0 / 3.0), tf = std::sqrt(1.0 / 0.3);
	for (const Case &c : { Case{ &barrel, rb * (1.0 - 0.5 * rb * rb) }, Case{ &rational, 0.5 },
			       Case{ &fold, tf * (1.0 - 0.1 * tf * tf) } }) {
		SCOPED_TRACE(lensKindName(c.m->kind));
		cv::Vec3d ray;
		// Beyond the peak no point projects: refused, in every direction.
		for (double phi = 0.0; phi < 2.0 * kPi; phi += 0.5) {
			const cv::Point2d beyond(320 + 500 * 1.01 * c.peakRadius * std::cos(phi),
						 240 + 500 * 1.01 * c.peakRadius * std::sin(phi));
			EXPECT_FALSE(c.m->unproject(beyond, &ray)) << beyond;
		}
		// Inside it the preimage on the valid branch is returned, not the folded one.
		const cv::Point2d inside(320 + 500 * 0.9 * c.peakRadius, 240);
		ASSERT_TRUE(c.m->unproject(inside, &ray));
		const double radius = c.m->kind == LensKind::Fisheye ? std::acos(ray[2]) : std::hypot(ray[0], ray[1]) / ray[2];
		EXPECT_LT(radius, c.m->validRadius());
		cv::Point2d back;
		ASSERT_TRUE(c.m->project({ ray[0], ray[1], ray[2] }, &back));
		EXPECT_LE(cv::norm(back - inside), 1e-9 * cv::norm(inside));
	}
	// The pole: r / (1 - r^2) rises to infinity below r = 1, so every pixel
	// has its ray there, never on the far side of the pole.
	for (double rd : { 0.5, 3.0, 300.0 }) {
		cv::Vec3d ray;
		ASSERT_TRUE(pole.unproject({ 320 + 500 * rd, 240 }, &ray)) << rd;
		const double r = std::hypot(ray[0], ray[1]) / ray[2];
		EXPECT_LT(r, 1.0);
		EXPECT_NEAR(r / (1.0 - r * r), rd, 1e-9 * rd);
	}
}

TEST(LensModel, UnprojectRefusesBadInput)
{
	const LensModel m = fisheye();
	cv::Vec3d ray;
	EXPECT_FALSE(m.unproject({ NAN, 10 }, &ray));
	EXPECT_FALSE(m.unproject({ 10, INFINITY }, &ray));
	LensModel zero = m;
	zero.params[LensModel::Fx] = 0.0;
	EXPECT_FALSE(zero.unproject({ 10, 10 }, &ray));
	// Points the models cannot project.
	cv::Point2d uv;
	EXPECT_FALSE(opencv5().project({ 0.1, 0.2, -1.0 }, &uv));
	EXPECT_FALSE(opencv8().project({ 0.1, 0.2, 0.0 }, &uv));
	EXPECT_FALSE(m.project({ 0.0, 0.0, -1.0 }, &uv)); // straight behind
	EXPECT_FALSE(m.project({ 0.0, 0.0, 0.0 }, &uv));
	EXPECT_TRUE(m.project({ 0.1, 0.0, -1.0 }, &uv)); // 174 degrees off the axis
}

TEST(LensModel, FisheyeStartsFromACentralPinholeEstimate)
{
	// Zhang's closed form on boards near the centre of the fisheye (within
	// ~20 degrees, where r = f theta and f tan theta differ by < 4 %) gives
	// the pinhole K that the fisheye fit starts from.
	const LensModel truth = fisheye();
	std::vector<cv::Matx33d> homographies;
	const double a = 0.02; // 7x5 corners, 2 cm squares
	std::vector<cv::Point2d> board;
	for (int q = 0; q < 5; ++q)
		for (int p = 0; p < 7; ++p)
			board.emplace_back((p - 3) * a, (q - 2) * a);
	const cv::Vec3d tilts[] = { { 0.35, 0, 0 }, { 0, 0.35, 0 }, { -0.3, 0.2, 0.1 }, { 0.2, -0.3, -0.1 } };
	for (const cv::Vec3d &rvec : tilts) {
		cv::Matx33d R;
		cv::Rodrigues(rvec, R);
		std::vector<cv::Point2d> pixels;
		for (const cv::Point2d &b : board) {
			const cv::Vec3d pc = R * cv::Vec3d(b.x, b.y, 0.0) + cv::Vec3d(0.0, 0.0, 0.5);
			cv::Point2d uv;
			ASSERT_TRUE(truth.project({ pc[0], pc[1], pc[2] }, &uv));
			pixels.push_back(uv);
		}
		const std::optional<cv::Matx33d> H = estimateHomography(board, pixels);
		ASSERT_TRUE(H);
		homographies.push_back(*H);
	}
	std::string error;
	const std::optional<cv::Matx33d> K = zhangIntrinsics(homographies, true, &error);
	ASSERT_TRUE(K) << error;
	const LensModel start = LensModel::fromPinhole(LensKind::Fisheye, *K, truth.imageSize);
	ASSERT_EQ(start.params.size(), 8u);
	for (int i = LensModel::Distortion; i < 8; ++i)
		EXPECT_EQ(start.params[i], 0.0);
	EXPECT_NEAR(start.fx() / truth.fx(), 1.0, 0.05);
	EXPECT_NEAR(start.fy() / truth.fy(), 1.0, 0.05);
	EXPECT_NEAR(start.cx(), truth.cx(), 10.0);
	EXPECT_NEAR(start.cy(), truth.cy(), 10.0);
	// The start covers the whole image, corners beyond 90 degrees included,
	// which a pinhole start cannot.
	cv::Vec3d ray;
	ASSERT_TRUE(start.unproject({ -0.5, -0.5 }, &ray));
	EXPECT_LT(ray[2], 0.0);
	const LensModel pinhole = LensModel::fromPinhole(LensKind::OpenCv5, *K, truth.imageSize);
	ASSERT_TRUE(pinhole.unproject({ -0.5, -0.5 }, &ray));
	EXPECT_GT(ray[2], 0.0);
}
