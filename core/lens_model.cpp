#include "lens_model.h"

#include <algorithm>
#include <array>
#include <limits>
#include <utility>

#include <ceres/jet.h>

namespace calibd {

namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kInf = std::numeric_limits<double>::infinity();

struct KindInfo {
	LensKind kind;
	const char *name;
	const char *ros;
	std::array<const char *, 8> distortionNames;
	int distortionCount;
};

constexpr KindInfo kKinds[] = {
	{ LensKind::OpenCv5, "opencv5", "plumb_bob", { "k1", "k2", "p1", "p2", "k3" }, 5 },
	{ LensKind::OpenCv8, "opencv8", "rational_polynomial", { "k1", "k2", "p1", "p2", "k3", "k4", "k5", "k6" }, 8 },
	{ LensKind::Fisheye, "fisheye", "equidistant", { "k1", "k2", "k3", "k4" }, 4 },
	{ LensKind::DoubleSphere, "ds", "ds", { "xi", "alpha" }, 2 },
	{ LensKind::Eucm, "eucm", "eucm", { "alpha", "beta" }, 2 },
};

// Long names parseLensKind accepts besides the names above.
constexpr std::pair<const char *, LensKind> kAliases[] = {
	{ "double_sphere", LensKind::DoubleSphere },
	{ "extended_unified", LensKind::Eucm },
};

const KindInfo &info(LensKind kind)
{
	for (const KindInfo &k : kKinds)
		if (k.kind == kind)
			return k;
	return kKinds[0];
}

bool wellFormed(const LensModel &m)
{
	return static_cast<int>(m.params.size()) == m.parameterCount();
}

// The radial map of a model, r -> distorted radius (normalized r for the
// OpenCV models, theta -> theta_d for the fisheye), and whether r is still
// inside the region where the model is invertible.
struct RadialMap {
	LensKind kind;
	const double *k; // the distortion coefficients

	double value(double r) const
	{
		const double s = r * r;
		if (kind == LensKind::Fisheye)
			return r * (1.0 + s * (k[0] + s * (k[1] + s * (k[2] + s * k[3]))));
		double radial = 1.0 + s * (k[0] + s * (k[1] + s * k[4]));
		if (kind == LensKind::OpenCv8)
			radial /= 1.0 + s * (k[5] + s * (k[6] + s * k[7]));
		return r * radial;
	}

	// d(value)/dr; NaN where the map is undefined.
	double slope(double r) const
	{
		const double s = r * r;
		if (kind == LensKind::Fisheye)
			return 1.0 + s * (3.0 * k[0] + s * (5.0 * k[1] + s * (7.0 * k[2] + s * 9.0 * k[3])));
		const double a = 1.0 + s * (k[0] + s * (k[1] + s * k[4]));
		const double da = k[0] + s * (2.0 * k[1] + s * 3.0 * k[4]);
		double b = 1.0, db = 0.0;
		if (kind == LensKind::OpenCv8) {
			b = 1.0 + s * (k[5] + s * (k[6] + s * k[7]));
			db = k[5] + s * (2.0 * k[6] + s * 3.0 * k[7]);
		}
		if (!(b > 0.0))
			return std::numeric_limits<double>::quiet_NaN();
		// d/dr [r a(s) / b(s)] with ds/dr = 2r
		return a / b + 2.0 * s * (da * b - a * db) / (b * b);
	}

	// Inside the valid region: the radial map rises faster than the tangential
	// terms can bend it. In the (radial, tangential) basis the radial part's
	// Jacobian is diag(slope, value / r); the tangential terms' Jacobian has
	// norm <= 6 (|p1| + |p2|) r, so where both exceed that the full Jacobian
	// cannot become singular (Weyl). Without p1 p2: where the map is increasing.
	bool increasing(double r) const
	{
		const double bend = kind == LensKind::Fisheye ? 0.0 : 6.0 * (std::abs(k[2]) + std::abs(k[3])) * r;
		return slope(r) > bend && (r == 0.0 || value(r) / r > bend);
	}
};

// The first radius where the model stops being invertible: sampled in equal steps of
// the angle off the axis, then bisected. +inf when it never does.
double foldRadius(const RadialMap &map)
{
	constexpr int kSamples = 512;
	const bool fisheye = map.kind == LensKind::Fisheye;
	std::vector<double> radii;
	for (int i = 1; i <= kSamples; ++i) {
		const double angle = (fisheye ? kPi : 0.5 * kPi) * i / kSamples;
		if (fisheye || i < kSamples)
			radii.push_back(fisheye ? angle : std::tan(angle));
	}
	if (!fisheye)
		for (double r : { 1e3, 1e4, 1e5, 1e6 })
			radii.push_back(r);

	double lo = 0.0;
	for (double r : radii) {
		if (map.increasing(r)) {
			lo = r;
			continue;
		}
		double hi = r;
		for (int it = 0; it < 100 && hi - lo > 1e-15 * hi; ++it) {
			const double mid = 0.5 * (lo + hi);
			(map.increasing(mid) ? lo : hi) = mid;
		}
		return lo;
	}
	return fisheye ? kPi : kInf;
}

// Solves map.value(r) = target for r in [0, rMax), where the map increases:
// Newton steps kept inside a shrinking bracket (bisection when they leave it).
bool solveRadius(const RadialMap &map, double target, double rMax, double *r)
{
	if (!(target > 0.0)) {
		*r = 0.0;
		return target == 0.0;
	}
	double lo = 0.0, hi;
	if (std::isfinite(rMax)) {
		hi = rMax;
		if (!(map.value(hi) > target))
			return false; // beyond the fold: no preimage in the valid region
	} else {
		hi = std::max(1.0, target);
		for (int i = 0; i < 64 && !(map.value(hi) > target); ++i)
			hi *= 2.0;
		if (!(map.value(hi) > target))
			return false;
	}
	double x = std::min(target, 0.5 * (lo + hi));
	for (int it = 0; it < 200; ++it) {
		const double f = map.value(x) - target;
		if (f == 0.0)
			break;
		(f < 0.0 ? lo : hi) = x;
		double next = x - f / map.slope(x);
		if (!(next > lo && next < hi))
			next = 0.5 * (lo + hi);
		if (std::abs(next - x) <= 1e-16 * x) {
			x = next;
			break;
		}
		x = next;
	}
	*r = x;
	return std::isfinite(x);
}

// Newton on the full Brown-Conrady model from (x0, y0): distort(x, y) =
// (xdT, ydT), each step halved until the residual falls and the point stays
// inside the valid radius. Returns false when it does not converge or lands
// where the map is folded (non-positive Jacobian determinant).
bool solveBrown(const LensModel &m, double xdT, double ydT, double x0, double y0, double rValid, cv::Point2d *xy)
{
	using J2 = ceres::Jet<double, 2>;
	const bool rational = m.kind == LensKind::OpenCv8;
	std::array<J2, 8> k;
	for (int i = 0; i < lensDistortionCount(m.kind); ++i)
		k[i] = J2(m.params[LensModel::Distortion + i]);
	auto evaluate = [&](double x, double y, J2 *xd, J2 *yd) {
		lens_detail::distortBrown(rational, k.data(), J2(x, 0), J2(y, 1), xd, yd);
		return std::hypot(xdT - xd->a, ydT - yd->a);
	};
	const double scale = std::max(1.0, std::hypot(xdT, ydT));
	double x = x0, y = y0;
	J2 xd, yd;
	double err = evaluate(x, y, &xd, &yd);
	for (int it = 0; it < 100; ++it) {
		const double det = xd.v[0] * yd.v[1] - xd.v[1] * yd.v[0];
		if (!std::isfinite(det) || !(det > 0.0))
			return false;
		if (err <= 1e-15 * scale)
			break;
		const double ex = xdT - xd.a, ey = ydT - yd.a;
		const double dx = (yd.v[1] * ex - xd.v[1] * ey) / det;
		const double dy = (-yd.v[0] * ex + xd.v[0] * ey) / det;
		// Converged to rounding: where the map is steep (near a pole) the
		// residual cannot get below its slope times the last bit of x.
		if (std::hypot(dx, dy) <= 1e-15 * std::hypot(x, y))
			break;
		bool improved = false;
		for (double step = 1.0; step > 1e-9 && !improved; step *= 0.5) {
			const double xn = x + step * dx, yn = y + step * dy;
			if (!(std::hypot(xn, yn) < rValid))
				continue;
			J2 xdn, ydn;
			const double errn = evaluate(xn, yn, &xdn, &ydn);
			if (errn < err) {
				x = xn;
				y = yn;
				xd = xdn;
				yd = ydn;
				err = errn;
				improved = true;
			}
		}
		if (!improved)
			break;
	}
	if (!(err <= 1e-10 * scale) || !(xd.v[0] * yd.v[1] - xd.v[1] * yd.v[0] > 0.0))
		return false;
	*xy = { x, y };
	return true;
}

// Brown-Conrady (opencv5, opencv8) projection and its Jacobians in closed
// form: the perspective division, the radial factor R = A(s) / B(s) with
// s = x^2 + y^2 (B = 1 for opencv5), the tangential terms and K.
bool projectBrownJacobian(const LensModel &m, const cv::Point3d &p, cv::Point2d *uv, double *dPoint, double *dParams)
{
	if (!(p.z > 0.0))
		return false;
	const bool rational = m.kind == LensKind::OpenCv8;
	const double *k = m.params.data() + LensModel::Distortion;
	const double fx = m.fx(), fy = m.fy();
	const double iz = 1.0 / p.z;
	const double x = p.x * iz, y = p.y * iz;
	const double s = x * x + y * y;
	const double a = 1.0 + s * (k[0] + s * (k[1] + s * k[4]));
	const double da = k[0] + s * (2.0 * k[1] + s * 3.0 * k[4]);
	double b = 1.0, db = 0.0;
	if (rational) {
		b = 1.0 + s * (k[5] + s * (k[6] + s * k[7]));
		db = k[5] + s * (2.0 * k[6] + s * 3.0 * k[7]);
	}
	const double R = a / b;
	const double dR = (da - R * db) / b; // dR/ds
	const double xy2 = 2.0 * x * y;
	const double xd = x * R + k[2] * xy2 + k[3] * (s + 2.0 * x * x);
	const double yd = y * R + k[2] * (s + 2.0 * y * y) + k[3] * xy2;
	*uv = { fx * xd + m.cx(), fy * yd + m.cy() };

	if (dPoint) {
		// d(xd, yd)/d(x, y), then d(x, y)/d(X, Y, Z) = [1 0 -x; 0 1 -y] / Z.
		const double dxx = R + 2.0 * x * x * dR + 2.0 * k[2] * y + 6.0 * k[3] * x;
		const double dxy = 2.0 * x * y * dR + 2.0 * k[2] * x + 2.0 * k[3] * y;
		const double dyy = R + 2.0 * y * y * dR + 6.0 * k[2] * y + 2.0 * k[3] * x;
		const double g[2][2] = { { fx * dxx, fx * dxy }, { fy * dxy, fy * dyy } };
		for (int r = 0; r < 2; ++r) {
			dPoint[3 * r] = g[r][0] * iz;
			dPoint[3 * r + 1] = g[r][1] * iz;
			dPoint[3 * r + 2] = -(g[r][0] * x + g[r][1] * y) * iz;
		}
	}
	if (dParams) {
		const int n = m.parameterCount();
		double *du = dParams, *dv = dParams + n;
		std::fill(dParams, dParams + 2 * n, 0.0);
		du[LensModel::Fx] = xd;
		du[LensModel::Cx] = 1.0;
		dv[LensModel::Fy] = yd;
		dv[LensModel::Cy] = 1.0;
		// d(R)/d(k1 k2 k3) = s^n / B; d(R)/d(k4 k5 k6) = -R s^n / B.
		const double sn[3] = { s / b, s * s / b, s * s * s / b };
		const int numerator[3] = { 0, 1, 4 };
		for (int i = 0; i < 3; ++i) {
			du[LensModel::Distortion + numerator[i]] = fx * x * sn[i];
			dv[LensModel::Distortion + numerator[i]] = fy * y * sn[i];
			if (rational) {
				du[LensModel::Distortion + 5 + i] = -fx * x * R * sn[i];
				dv[LensModel::Distortion + 5 + i] = -fy * y * R * sn[i];
			}
		}
		du[LensModel::Distortion + 2] = fx * xy2;
		dv[LensModel::Distortion + 2] = fy * (s + 2.0 * y * y);
		du[LensModel::Distortion + 3] = fx * (s + 2.0 * x * x);
		dv[LensModel::Distortion + 3] = fy * xy2;
	}
	return true;
}

// Kannala-Brandt projection and its Jacobians in closed form. With
// rho = |(X, Y)|, theta = atan2(rho, Z) and g = theta_d / rho, (xd, yd) = g (X, Y):
//   dg/dX = X h, dg/dY = Y h, h = (theta_d' Z / n^2 - g) / rho^2, n^2 = rho^2 + Z^2,
//   dg/dZ = -theta_d' / n^2,
// theta_d' = d(theta_d)/d(theta). On the axis h takes its limit 2 (k1 - 1/3) / Z^3
// (it only ever multiplies X^2, XY or Y^2 there).
bool projectFisheyeJacobian(const LensModel &m, const cv::Point3d &p, cv::Point2d *uv, double *dPoint,
			    double *dParams)
{
	const double *k = m.params.data() + LensModel::Distortion;
	const double rho2 = p.x * p.x + p.y * p.y;
	const bool nearAxis = p.z > 0.0 && rho2 < 1e-10 * p.z * p.z;
	if (!nearAxis && !(rho2 > 0.0))
		return false;
	double thetaOverRho, theta2;
	if (nearAxis) {
		const double t = rho2 / (p.z * p.z);
		thetaOverRho = (1.0 - t * (1.0 / 3.0 - t / 5.0)) / p.z;
		theta2 = t * (1.0 - t * (2.0 / 3.0 - t * 23.0 / 45.0));
	} else {
		const double rho = std::sqrt(rho2);
		const double theta = std::atan2(rho, p.z);
		thetaOverRho = theta / rho;
		theta2 = theta * theta;
	}
	const double poly = 1.0 + theta2 * (k[0] + theta2 * (k[1] + theta2 * (k[2] + theta2 * k[3])));
	const double g = thetaOverRho * poly;
	const double xd = g * p.x, yd = g * p.y;
	const double fx = m.fx(), fy = m.fy();
	*uv = { fx * xd + m.cx(), fy * yd + m.cy() };

	if (dPoint) {
		const double slope =
			1.0 + theta2 * (3.0 * k[0] + theta2 * (5.0 * k[1] + theta2 * (7.0 * k[2] + theta2 * 9.0 * k[3])));
		const double n2 = rho2 + p.z * p.z;
		const double h = nearAxis ? 2.0 * (k[0] - 1.0 / 3.0) / (p.z * p.z * p.z) : (slope * p.z / n2 - g) / rho2;
		const double gz = -slope / n2;
		dPoint[0] = fx * (g + p.x * p.x * h);
		dPoint[1] = fx * p.x * p.y * h;
		dPoint[2] = fx * p.x * gz;
		dPoint[3] = fy * p.x * p.y * h;
		dPoint[4] = fy * (g + p.y * p.y * h);
		dPoint[5] = fy * p.y * gz;
	}
	if (dParams) {
		double *du = dParams, *dv = dParams + 8;
		std::fill(dParams, dParams + 16, 0.0);
		du[LensModel::Fx] = xd;
		du[LensModel::Cx] = 1.0;
		dv[LensModel::Fy] = yd;
		dv[LensModel::Cy] = 1.0;
		// d(xd)/d(k_j) = (theta / rho) theta^(2j) X
		double power = thetaOverRho;
		for (int j = 0; j < 4; ++j) {
			power *= theta2;
			du[LensModel::Distortion + j] = fx * power * p.x;
			dv[LensModel::Distortion + j] = fy * power * p.y;
		}
	}
	return true;
}

// ds and eucm: (xd, yd) = (X, Y) / D. The pixel and its Jacobians from D and
// its gradients by the point (dDdP) and by the two coefficients (dDdK).
void unifiedJacobian(const LensModel &m, const cv::Point3d &p, double D, const double dDdP[3], const double dDdK[2],
		     cv::Point2d *uv, double *dPoint, double *dParams)
{
	const double fx = m.fx(), fy = m.fy();
	const double mx = p.x / D, my = p.y / D;
	*uv = { fx * mx + m.cx(), fy * my + m.cy() };
	if (dPoint) {
		// d(X / D)/dP = e_x / D - (X / D) dD/dP / D
		const double gx = fx / D, gy = fy / D;
		for (int j = 0; j < 3; ++j) {
			dPoint[j] = -gx * mx * dDdP[j];
			dPoint[3 + j] = -gy * my * dDdP[j];
		}
		dPoint[0] += gx;
		dPoint[4] += gy;
	}
	if (dParams) {
		constexpr int n = LensModel::Distortion + 2;
		double *du = dParams, *dv = dParams + n;
		std::fill(dParams, dParams + 2 * n, 0.0);
		du[LensModel::Fx] = mx;
		du[LensModel::Cx] = 1.0;
		dv[LensModel::Fy] = my;
		dv[LensModel::Cy] = 1.0;
		for (int j = 0; j < 2; ++j) {
			du[LensModel::Distortion + j] = -fx * mx * dDdK[j] / D;
			dv[LensModel::Distortion + j] = -fy * my * dDdK[j] / D;
		}
	}
}

// The double sphere in closed form: d1 = |P|, zs = xi d1 + Z, d2 = |(X, Y, zs)|,
// D = alpha d2 + (1 - alpha) zs;
//   dd1/dP = P / d1, dzs/dP = xi P / d1 + e_z, dd2/dP = ((X, Y, 0) + zs dzs/dP) / d2,
//   dD/dxi = alpha zs d1 / d2 + (1 - alpha) d1, dD/dalpha = d2 - zs.
bool projectDoubleSphereJacobian(const LensModel &m, const cv::Point3d &p, cv::Point2d *uv, double *dPoint,
				 double *dParams)
{
	const double *k = m.params.data() + LensModel::Distortion;
	const double pc[3] = { p.x, p.y, p.z };
	double xd, yd;
	if (!lens_detail::distortDoubleSphere(k, pc, &xd, &yd))
		return false;
	const double xi = k[0], alpha = k[1];
	const double d1 = std::sqrt(p.x * p.x + p.y * p.y + p.z * p.z);
	const double zs = xi * d1 + p.z;
	const double d2 = std::sqrt(p.x * p.x + p.y * p.y + zs * zs);
	const double D = alpha * d2 + (1.0 - alpha) * zs;
	double dDdP[3];
	for (int j = 0; j < 3; ++j) {
		const double dzs = xi * pc[j] / d1 + (j == 2 ? 1.0 : 0.0);
		const double dd2 = ((j < 2 ? pc[j] : 0.0) + zs * dzs) / d2;
		dDdP[j] = alpha * dd2 + (1.0 - alpha) * dzs;
	}
	const double dDdK[2] = { alpha * zs * d1 / d2 + (1.0 - alpha) * d1, d2 - zs };
	unifiedJacobian(m, p, D, dDdP, dDdK, uv, dPoint, dParams);
	return true;
}

// eucm in closed form: d = sqrt(beta rho^2 + Z^2), D = alpha d + (1 - alpha) Z;
//   dd/dP = (beta X, beta Y, Z) / d, dD/dalpha = d - Z, dD/dbeta = alpha rho^2 / (2 d).
bool projectEucmJacobian(const LensModel &m, const cv::Point3d &p, cv::Point2d *uv, double *dPoint, double *dParams)
{
	const double *k = m.params.data() + LensModel::Distortion;
	const double pc[3] = { p.x, p.y, p.z };
	double xd, yd;
	if (!lens_detail::distortEucm(k, pc, &xd, &yd))
		return false;
	const double alpha = k[0], beta = k[1];
	const double rho2 = p.x * p.x + p.y * p.y;
	const double d = std::sqrt(beta * rho2 + p.z * p.z);
	const double D = alpha * d + (1.0 - alpha) * p.z;
	const double dDdP[3] = { alpha * beta * p.x / d, alpha * beta * p.y / d, alpha * p.z / d + 1.0 - alpha };
	const double dDdK[2] = { d - p.z, alpha * rho2 / (2.0 * d) };
	unifiedJacobian(m, p, D, dDdP, dDdK, uv, dPoint, dParams);
	return true;
}

// The edge of the valid region of ds and eucm as an angle off the axis: where
// Z = -w2 d1 (ds), Z = -w d (eucm) on the unit sphere.
double unifiedValidAngle(LensKind kind, const double *k)
{
	if (kind == LensKind::DoubleSphere) {
		const double w1 = lens_detail::unifiedW(k[1]);
		const double w2 = (w1 + k[0]) / std::sqrt(2.0 * w1 * k[0] + k[0] * k[0] + 1.0);
		return std::isfinite(w2) ? std::acos(std::clamp(-w2, -1.0, 1.0)) : 0.0;
	}
	// cos(theta) = -w sqrt(beta sin^2(theta) + cos^2(theta)), theta beyond 90 degrees
	const double w = std::clamp(lens_detail::unifiedW(k[0]), 0.0, 1.0);
	const double angle = std::atan2(std::sqrt(1.0 - w * w), -w * std::sqrt(k[1]));
	return std::isfinite(angle) ? angle : 0.0;
}

// The closed-form unprojections of ds (Usenko et al., eq. 47-50) and eucm
// (Khomutenko et al.) of distorted normalized (mx, my), to a unit ray. False
// for a point outside the image of the valid region (alpha > 0.5: r^2 beyond
// 1 / ((2 alpha - 1) beta), beta 1 for ds) or a degenerate model.
bool unprojectUnified(LensKind kind, const double *k, double mx, double my, cv::Vec3d *ray)
{
	const bool ds = kind == LensKind::DoubleSphere;
	const double alpha = ds ? k[1] : k[0], beta = ds ? 1.0 : k[1];
	if (!(alpha >= 0.0 && alpha <= 1.0) || !(beta > 0.0))
		return false;
	const double r2 = mx * mx + my * my;
	const double under = 1.0 - (2.0 * alpha - 1.0) * beta * r2;
	if (!(under >= 0.0))
		return false;
	const double mz = (1.0 - alpha * alpha * beta * r2) / (alpha * std::sqrt(under) + 1.0 - alpha);
	cv::Vec3d v(mx, my, mz);
	if (ds) {
		const double xi = k[0];
		const double root = mz * mz + (1.0 - xi * xi) * r2;
		if (!(root >= 0.0))
			return false;
		const double s = (mz * xi + std::sqrt(root)) / (mz * mz + r2);
		v = s * v - cv::Vec3d(0.0, 0.0, xi);
	}
	const double n = cv::norm(v);
	if (!(n > 0.0) || !std::isfinite(n))
		return false;
	*ray = v / n;
	return true;
}

} // namespace

const char *lensKindName(LensKind kind)
{
	return info(kind).name;
}

const char *rosDistortionModel(LensKind kind)
{
	return info(kind).ros;
}

int lensDistortionCount(LensKind kind)
{
	return info(kind).distortionCount;
}

std::optional<LensKind> parseLensKind(std::string_view text, std::string *error)
{
	for (const KindInfo &k : kKinds)
		if (text == k.name || text == k.ros)
			return k.kind;
	for (const auto &[name, kind] : kAliases)
		if (text == name)
			return kind;
	if (error)
		*error = "unknown lens model '" + std::string(text) +
			 "' (expected opencv5, opencv8, fisheye, ds (double_sphere) or eucm (extended_unified); or "
			 "the distortion_model plumb_bob, rational_polynomial or equidistant)";
	return std::nullopt;
}

std::optional<LensModel> LensModel::create(LensKind kind, const cv::Matx33d &K, const std::vector<double> &distortion,
					   cv::Size imageSize, std::string *error)
{
	auto fail = [&](const std::string &why) -> std::optional<LensModel> {
		if (error)
			*error = std::string(lensKindName(kind)) + ": " + why;
		return std::nullopt;
	};
	const int count = lensDistortionCount(kind);
	if (static_cast<int>(distortion.size()) != count)
		return fail("expected " + std::to_string(count) + " distortion coefficients, got " +
			    std::to_string(distortion.size()));
	for (double d : distortion)
		if (!std::isfinite(d))
			return fail("a distortion coefficient is not finite");
	for (int i = 0; i < 9; ++i)
		if (!std::isfinite(K.val[i]))
			return fail("the camera matrix is not finite");
	if (!(K(0, 0) > 0.0) || !(K(1, 1) > 0.0))
		return fail("fx and fy must be positive");
	if (K(0, 1) != 0.0)
		return fail("skew is not supported (K(0,1) must be 0)");
	if (K(1, 0) != 0.0 || K(2, 0) != 0.0 || K(2, 1) != 0.0 || K(2, 2) != 1.0)
		return fail("the camera matrix must be [fx 0 cx; 0 fy cy; 0 0 1]");
	if (imageSize.width <= 0 || imageSize.height <= 0)
		return fail("the image size must be positive");
	const bool ds = kind == LensKind::DoubleSphere;
	if ((ds || kind == LensKind::Eucm) && !(distortion[ds ? 1 : 0] >= 0.0 && distortion[ds ? 1 : 0] <= 1.0))
		return fail("alpha must lie in [0, 1]");
	if (kind == LensKind::Eucm && !(distortion[1] > 0.0))
		return fail("beta must be positive");
	LensModel m;
	m.kind = kind;
	m.params = { K(0, 0), K(1, 1), K(0, 2), K(1, 2) };
	m.params.insert(m.params.end(), distortion.begin(), distortion.end());
	m.imageSize = imageSize;
	return m;
}

LensModel LensModel::fromPinhole(LensKind kind, const cv::Matx33d &K, cv::Size imageSize)
{
	LensModel m;
	m.kind = kind;
	m.params.assign(m.parameterCount(), 0.0);
	m.params[Fx] = K(0, 0);
	m.params[Fy] = K(1, 1);
	m.params[Cx] = K(0, 2);
	m.params[Cy] = K(1, 2);
	if (kind == LensKind::DoubleSphere)
		m.params[Distortion + 1] = kEquidistantAlpha; // xi 0
	if (kind == LensKind::Eucm) {
		m.params[Distortion] = kEquidistantAlpha;
		m.params[Distortion + 1] = 1.0;
	}
	m.imageSize = imageSize;
	return m;
}

std::vector<std::string> LensModel::parameterNames() const
{
	std::vector<std::string> names = { "fx", "fy", "cx", "cy" };
	const KindInfo &k = info(kind);
	for (int i = 0; i < k.distortionCount; ++i)
		names.emplace_back(k.distortionNames[i]);
	return names;
}

cv::Matx33d LensModel::cameraMatrix() const
{
	return { fx(), 0.0, cx(), 0.0, fy(), cy(), 0.0, 0.0, 1.0 };
}

bool LensModel::project(const cv::Point3d &pCam, cv::Point2d *uv) const
{
	if (!wellFormed(*this))
		return false;
	const double p[3] = { pCam.x, pCam.y, pCam.z };
	double out[2];
	if (!projectPoint(kind, params.data(), p, out))
		return false;
	*uv = { out[0], out[1] };
	return true;
}

bool LensModel::projectNormalized(const cv::Point2d &xy, cv::Point2d *uv) const
{
	return project({ xy.x, xy.y, 1.0 }, uv);
}

bool LensModel::projectWithJacobian(const cv::Point3d &pCam, cv::Point2d *uv, double *dPixelDPoint,
				    double *dPixelDParams) const
{
	if (!wellFormed(*this))
		return false;
	if (kind == LensKind::Fisheye)
		return projectFisheyeJacobian(*this, pCam, uv, dPixelDPoint, dPixelDParams);
	if (kind == LensKind::DoubleSphere)
		return projectDoubleSphereJacobian(*this, pCam, uv, dPixelDPoint, dPixelDParams);
	if (kind == LensKind::Eucm)
		return projectEucmJacobian(*this, pCam, uv, dPixelDPoint, dPixelDParams);
	return projectBrownJacobian(*this, pCam, uv, dPixelDPoint, dPixelDParams);
}

double LensModel::validRadius() const
{
	if (!wellFormed(*this))
		return 0.0;
	if (kind == LensKind::DoubleSphere || kind == LensKind::Eucm)
		return unifiedValidAngle(kind, params.data() + Distortion);
	return foldRadius({ kind, params.data() + Distortion });
}

bool LensModel::unproject(const cv::Point2d &pixel, cv::Vec3d *ray) const
{
	return unproject(pixel, ray, validRadius());
}

bool LensModel::unproject(const cv::Point2d &pixel, cv::Vec3d *ray, double rValid) const
{
	if (!wellFormed(*this) || !(fx() > 0.0) || !(fy() > 0.0) || !std::isfinite(pixel.x) || !std::isfinite(pixel.y))
		return false;
	const double xd = (pixel.x - cx()) / fx();
	const double yd = (pixel.y - cy()) / fy();
	const double rd = std::hypot(xd, yd);
	if (!std::isfinite(rd))
		return false;
	if (kind == LensKind::DoubleSphere || kind == LensKind::Eucm) {
		// A pixel on the valid region's edge may round to just past it.
		return unprojectUnified(kind, params.data() + Distortion, xd, yd, ray) &&
		       std::atan2(std::hypot((*ray)[0], (*ray)[1]), (*ray)[2]) <= rValid * (1.0 + 1e-12);
	}
	const RadialMap map{ kind, params.data() + Distortion };
	double r;
	const bool radialSolved = solveRadius(map, rd, rValid, &r);

	if (kind == LensKind::Fisheye) {
		if (!radialSolved)
			return false;
		if (rd == 0.0) {
			*ray = { 0.0, 0.0, 1.0 };
			return true;
		}
		const double s = std::sin(r) / rd;
		*ray = { xd * s, yd * s, std::cos(r) };
		return true;
	}

	// The radial solution, then the tangential terms by Newton on the full
	// model. Tangential distortion can carry a pixel near the fold past the
	// radial curve's peak: start just inside the fold then.
	if (!radialSolved) {
		if (!std::isfinite(rValid))
			return false;
		r = 0.999 * rValid;
	}
	const double scale = rd > 0.0 ? r / rd : 1.0;
	cv::Point2d xy;
	if (!solveBrown(*this, xd, yd, xd * scale, yd * scale, rValid, &xy))
		return false;
	const cv::Vec3d v(xy.x, xy.y, 1.0);
	*ray = v / cv::norm(v);
	return true;
}

} // namespace calibd
