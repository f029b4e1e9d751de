#pragma once

#include <cmath>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include <opencv2/core/matx.hpp>
#include <opencv2/core/types.hpp>

namespace calibd {

// The lens models a camera can be calibrated with. Each maps a point in the
// camera frame (x right, y down, z forward) to a pixel:
//
//   opencv5  OpenCV's Brown-Conrady model, k1 k2 p1 p2 k3 (CameraModel without skew):
//              x = X/Z, y = Y/Z, r2 = x^2 + y^2, radial = 1 + k1 r2 + k2 r2^2 + k3 r2^3
//   opencv8  OpenCV's rational model, k1 k2 p1 p2 k3 k4 k5 k6:
//              radial = (1 + k1 r2 + k2 r2^2 + k3 r2^3) / (1 + k4 r2 + k5 r2^2 + k6 r2^3)
//            both: xd = x radial + 2 p1 x y + p2 (r2 + 2 x^2)
//                  yd = y radial + p1 (r2 + 2 y^2) + 2 p2 x y
//   fisheye  Kannala-Brandt as cv::fisheye (skew alpha = 0), k1 k2 k3 k4 on the
//            angle off the optical axis, theta = atan2(sqrt(X^2 + Y^2), Z):
//              theta_d = theta (1 + k1 theta^2 + k2 theta^4 + k3 theta^6 + k4 theta^8)
//              xd = theta_d X / sqrt(X^2 + Y^2), yd = theta_d Y / sqrt(X^2 + Y^2)
//            It sees beyond 90 degrees: points with Z <= 0 project too.
//   ds       the double sphere (Usenko, Demmel, Cremers 2018; Basalt's and
//            Kalibr's ds), xi alpha: d1 = |P|, d2 = |(X, Y, xi d1 + Z)|,
//              (xd, yd) = (X, Y) / (alpha d2 + (1 - alpha) (xi d1 + Z))
//            valid where Z > -w2 d1, w1 = alpha / (1 - alpha) if alpha <= 0.5
//            else (1 - alpha) / alpha, w2 = (w1 + xi) / sqrt(2 w1 xi + xi^2 + 1)
//   eucm     the extended unified model (Khomutenko et al. 2016; Kalibr's eucm),
//            alpha beta: d = sqrt(beta (X^2 + Y^2) + Z^2),
//              (xd, yd) = (X, Y) / (alpha d + (1 - alpha) Z)
//            valid where Z > -w d, w as w1 above
//            Both see beyond 90 degrees, as the fisheye; alpha must lie in
//            [0, 1] (beta > 0), and both unproject in closed form.
//   then     u = fx xd + cx, v = fy yd + cy
//
// A model is valid out to the radius where its radial map stops increasing
// (the distortion folds back) or, for opencv8, its denominator vanishes; the
// "radius" is the normalized r = |(X/Z, Y/Z)| for the OpenCV models and the
// angle theta for the fisheye (never beyond pi). With tangential terms the
// OpenCV models end earlier, where the radial map no longer rises faster than
// p1 p2 can bend it (6 (|p1| + |p2|) r): there the map could fold sideways.
enum class LensKind { OpenCv5, OpenCv8, Fisheye, DoubleSphere, Eucm };

// "opencv5", "opencv8", "fisheye", "ds", "eucm".
const char *lensKindName(LensKind kind);
// The distortion_model string of OpenCV/ROS YAML: "plumb_bob", "rational_polynomial", "equidistant";
// ROS has none for ds and eucm, whose own names are written.
const char *rosDistortionModel(LensKind kind);
// Number of distortion coefficients: 5, 8, 4, 2, 2.
int lensDistortionCount(LensKind kind);
// Whether the kind sees rays at and beyond 90 degrees off the axis (fisheye,
// ds, eucm): it has no normalized coordinates for them, its valid radius is
// the angle theta, and a board may reach behind the image plane.
inline bool lensSeesBehind(LensKind kind)
{
	return kind == LensKind::Fisheye || kind == LensKind::DoubleSphere || kind == LensKind::Eucm;
}
// Parses a model name, a long name ("double_sphere") or a ROS distortion_model string. On failure returns
// nullopt and says why (with the accepted names) in *error.
std::optional<LensKind> parseLensKind(std::string_view text, std::string *error);

struct LensModel {
	static constexpr int kMaxParameters = 12;
	// Parameter block layout (the solver's and projectPoint's): fx fy cx cy,
	// then the kind's distortion coefficients in its own order.
	enum Index { Fx = 0, Fy, Cx, Cy, Distortion };

	LensKind kind = LensKind::OpenCv5;
	std::vector<double> params; // 4 + lensDistortionCount(kind) values
	cv::Size imageSize;

	// A model from K (skew must be 0) and the distortion coefficients in the
	// kind's order. Refuses a wrong count, non-finite values, fx or fy <= 0,
	// skew or an empty image size, saying why in *error.
	static std::optional<LensModel> create(LensKind kind, const cv::Matx33d &K, const std::vector<double> &distortion,
					       cv::Size imageSize, std::string *error);
	// The starting point of a fit from a pinhole estimate K (e.g. Zhang's closed
	// form on the corners near the image centre): the same fx fy cx cy and no
	// distortion. For the fisheye this is the equidistant lens r = f theta,
	// which agrees with the pinhole r = f tan(theta) to first order at the centre,
	// so a 180-degree lens starts from a model that covers its whole image;
	// ds (xi 0) and eucm (beta 1) start from the same lens' nearest of their
	// own, alpha kEquidistantAlpha (within 0.023 f of r = f theta out to 100 degrees).
	static LensModel fromPinhole(LensKind kind, const cv::Matx33d &K, cv::Size imageSize);
	static constexpr double kEquidistantAlpha = 0.63;

	int parameterCount() const { return 4 + lensDistortionCount(kind); }
	// "fx" "fy" "cx" "cy" then "k1" "k2" "p1" ... in the layout of params.
	std::vector<std::string> parameterNames() const;
	double fx() const { return params[Fx]; }
	double fy() const { return params[Fy]; }
	double cx() const { return params[Cx]; }
	double cy() const { return params[Cy]; }
	std::vector<double> distortion() const { return { params.begin() + Distortion, params.end() }; }
	cv::Matx33d cameraMatrix() const;

	// Camera-frame point -> pixel, for the Ceres functors (T = double or
	// ceres::Jet). intr is a parameter block in the layout above. Returns
	// false for a point the model cannot project: Z <= 0 for the OpenCV models,
	// a point on the optical axis behind the camera (or at the origin) for the fisheye,
	// one outside the valid region (or alpha outside [0, 1], beta <= 0) for ds and eucm.
	template<typename T>
	static bool projectPoint(LensKind kind, const T *intr, const T *pCam, T *uv);

	// The same on this model's parameters.
	bool project(const cv::Point3d &pCam, cv::Point2d *uv) const;
	// Normalized coordinates (X/Z, Y/Z) of a point in front of the camera -> pixel.
	bool projectNormalized(const cv::Point2d &xy, cv::Point2d *uv) const;
	// project() and its Jacobians in closed form (tested against autodiff of
	// projectPoint and central differences), row-major: dPixelDPoint is 2 x 3
	// (u then v, by X Y Z), dPixelDParams 2 x parameterCount(); either may be null.
	bool projectWithJacobian(const cv::Point3d &pCam, cv::Point2d *uv, double *dPixelDPoint,
				 double *dPixelDParams) const;

	// The radius (see above) where the valid region ends; +infinity for an
	// OpenCV model that never folds. Costs a few hundred evaluations of the
	// radial map: callers that unproject many pixels compute it once.
	double validRadius() const;
	// Pixel -> unit ray in the camera frame. Returns false when the pixel has
	// no preimage inside the valid region (beyond the fold) or cannot be
	// inverted (non-finite input, a degenerate model).
	bool unproject(const cv::Point2d &pixel, cv::Vec3d *ray) const;
	// The same with validRadius() computed by the caller.
	bool unproject(const cv::Point2d &pixel, cv::Vec3d *ray, double validRadius) const;
};

namespace lens_detail {

// Brown-Conrady distortion of normalized (x, y); rational adds the k4 k5 k6 denominator.
template<typename T>
void distortBrown(bool rational, const T *k, const T &x, const T &y, T *xd, T *yd)
{
	// k: k1 k2 p1 p2 k3 [k4 k5 k6], OpenCV's order.
	const T r2 = x * x + y * y;
	T radial = T(1) + r2 * (k[0] + r2 * (k[1] + r2 * k[4]));
	if (rational)
		radial = radial / (T(1) + r2 * (k[5] + r2 * (k[6] + r2 * k[7])));
	*xd = x * radial + T(2) * k[2] * x * y + k[3] * (r2 + T(2) * x * x);
	*yd = y * radial + k[2] * (r2 + T(2) * y * y) + T(2) * k[3] * x * y;
}

// Kannala-Brandt distortion of a camera-frame point: (xd, yd) = theta_d (X, Y) / rho.
template<typename T>
bool distortFisheye(const T *k, const T *p, T *xd, T *yd)
{
	using std::atan2;
	using std::sqrt;
	const T rho2 = p[0] * p[0] + p[1] * p[1];
	T thetaOverRho, theta2;
	if (p[2] > T(0) && rho2 < T(1e-10) * p[2] * p[2]) {
		// Near the axis, theta / rho and theta^2 from their series in
		// t = rho^2 / Z^2 (sqrt has no derivative at 0); the dropped terms are
		// O(t^3) < 1e-30.
		const T t = rho2 / (p[2] * p[2]);
		thetaOverRho = (T(1) - t * (T(1) / T(3) - t / T(5))) / p[2];
		theta2 = t * (T(1) - t * (T(2) / T(3) - t * T(23) / T(45)));
	} else {
		if (!(rho2 > T(0)))
			return false; // the optical axis behind the camera, or the origin
		const T rho = sqrt(rho2);
		const T theta = atan2(rho, p[2]);
		thetaOverRho = theta / rho;
		theta2 = theta * theta;
	}
	const T scale =
		thetaOverRho * (T(1) + theta2 * (k[0] + theta2 * (k[1] + theta2 * (k[2] + theta2 * k[3]))));
	*xd = scale * p[0];
	*yd = scale * p[1];
	return true;
}

// w1 of the double sphere, w of eucm: where the valid region of alpha ends.
template<typename T>
T unifiedW(const T &alpha)
{
	return alpha <= T(0.5) ? alpha / (T(1) - alpha) : (T(1) - alpha) / alpha;
}

// The double sphere of a camera-frame point, k: xi alpha.
template<typename T>
bool distortDoubleSphere(const T *k, const T *p, T *xd, T *yd)
{
	using std::sqrt;
	const T &xi = k[0], &alpha = k[1];
	const T rho2 = p[0] * p[0] + p[1] * p[1];
	const T n2 = rho2 + p[2] * p[2];
	if (!(alpha >= T(0) && alpha <= T(1)) || !(n2 > T(0)))
		return false;
	const T d1 = sqrt(n2);
	const T zs = xi * d1 + p[2];
	const T s2 = rho2 + zs * zs;
	if (!(s2 > T(0)))
		return false;
	const T w1 = unifiedW(alpha);
	const T w2 = (w1 + xi) / sqrt(T(2) * w1 * xi + xi * xi + T(1));
	const T denom = alpha * sqrt(s2) + (T(1) - alpha) * zs;
	if (!(p[2] > -w2 * d1) || !(denom > T(0)))
		return false;
	*xd = p[0] / denom;
	*yd = p[1] / denom;
	return true;
}

// The extended unified model of a camera-frame point, k: alpha beta.
template<typename T>
bool distortEucm(const T *k, const T *p, T *xd, T *yd)
{
	using std::sqrt;
	const T &alpha = k[0], &beta = k[1];
	const T n2 = beta * (p[0] * p[0] + p[1] * p[1]) + p[2] * p[2];
	if (!(alpha >= T(0) && alpha <= T(1)) || !(beta > T(0)) || !(n2 > T(0)))
		return false;
	const T d = sqrt(n2);
	const T denom = alpha * d + (T(1) - alpha) * p[2];
	if (!(p[2] > -unifiedW(alpha) * d) || !(denom > T(0)))
		return false;
	*xd = p[0] / denom;
	*yd = p[1] / denom;
	return true;
}

// The distorted normalized coordinates of a camera-frame point under `kind`
// (k: its coefficients). False where the model cannot project the point.
template<typename T>
bool distortPoint(LensKind kind, const T *k, const T *pCam, T *xd, T *yd)
{
	if (kind == LensKind::Fisheye)
		return distortFisheye(k, pCam, xd, yd);
	if (kind == LensKind::DoubleSphere)
		return distortDoubleSphere(k, pCam, xd, yd);
	if (kind == LensKind::Eucm)
		return distortEucm(k, pCam, xd, yd);
	if (!(pCam[2] > T(0)))
		return false;
	const T x = pCam[0] / pCam[2];
	const T y = pCam[1] / pCam[2];
	distortBrown(kind == LensKind::OpenCv8, k, x, y, xd, yd);
	return true;
}

} // namespace lens_detail

template<typename T>
bool LensModel::projectPoint(LensKind kind, const T *intr, const T *pCam, T *uv)
{
	T xd, yd;
	if (!lens_detail::distortPoint(kind, intr + Distortion, pCam, &xd, &yd))
		return false;
	uv[0] = intr[Fx] * xd + intr[Cx];
	uv[1] = intr[Fy] * yd + intr[Cy];
	return true;
}

} // namespace calibd
