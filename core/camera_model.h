#pragma once

#include <array>
#include <cmath>
#include <vector>

#include <opencv2/core/types.hpp>

#include "lens_model.h"

namespace calibd {

// A calibrated camera: K with skew and one of the lens models of lens_model.h
// (opencv5, opencv8, fisheye, ds, eucm), chosen by `kind`.
//
//   opencv5 / opencv8: x = X/Z, y = Y/Z, (xd, yd) = Brown-Conrady distortion
//   fisheye:           (xd, yd) = Kannala-Brandt distortion of the ray (any Z)
//   ds / eucm:         (xd, yd) = (X, Y) / D, the double sphere's or eucm's D
//   u  = fx xd + s yd + cx,  v = fy yd + cy
//
// Parameter block layout shared with the Ceres cost functions (kIntrinsicCount
// doubles): [0] fx [1] fy [2] cx [3] cy [4] s, then from [5] (K1) the kind's
// distortion coefficients in its own order (lensDistortionCount(kind) values),
// the rest 0 and held constant by the solver:
//   opencv5  [5] k1 [6] k2 [7] p1 [8] p2 [9] k3
//   opencv8  [5] k1 [6] k2 [7] p1 [8] p2 [9] k3 [10] k4 [11] k5 [12] k6
//   fisheye  [5] k1 [6] k2 [7] k3 [8] k4   (the names of the enum are opencv's)
//   ds       [5] xi [6] alpha
//   eucm     [5] alpha [6] beta
struct CameraModel {
	static constexpr int kIntrinsicCount = 13;
	enum Index { Fx = 0, Fy, Cx, Cy, Skew, K1, K2, P1, P2, K3, K4, K5, K6 };
	static constexpr int kDistortion = K1;

	LensKind kind = LensKind::OpenCv5;
	std::array<double, kIntrinsicCount> params{};
	cv::Size imageSize;

	double fx() const { return params[Fx]; }
	double fy() const { return params[Fy]; }
	double cx() const { return params[Cx]; }
	double cy() const { return params[Cy]; }
	double skew() const { return params[Skew]; }
	// The kind's distortion coefficients in its order (k1 k2 p1 p2 k3 for opencv5).
	std::vector<double> distortion() const
	{
		return { params.begin() + kDistortion, params.begin() + kDistortion + lensDistortionCount(kind) };
	}
	// Number of parameters the kind uses: 5 (K with skew) + its coefficients.
	int parameterCount() const { return parameterCount(kind); }
	// The leading entries of params a kind uses: the size of its parameter block.
	static int parameterCount(LensKind kind) { return kDistortion + lensDistortionCount(kind); }
	// Whether parameter i belongs to the kind (skew included).
	bool usesParameter(int i) const { return i >= 0 && i < parameterCount(); }
	// "fx" "fy" "cx" "cy" "skew" then the kind's coefficient names, by index.
	std::vector<std::string> parameterNames() const;

	static CameraModel fromOpenCv(const cv::Matx33d &K, const std::array<double, 5> &dist, cv::Size size);
	// Any kind: dist holds lensDistortionCount(kind) values (missing ones are 0,
	// extra ones ignored).
	static CameraModel fromOpenCv(LensKind kind, const cv::Matx33d &K, const std::vector<double> &dist,
				      cv::Size size);
	// The same lens (skew 0), and back (skew dropped: LensModel has none).
	static CameraModel fromLens(const LensModel &lens);
	LensModel lens() const;
	cv::Matx33d cameraMatrix() const;

	// Camera-frame point -> pixel through the kind's projection of
	// lens_model.h (the same templates; T = double or ceres::Jet), then K with
	// skew. False where the kind cannot project (Z <= 0 for the OpenCV kinds,
	// the optical axis behind the camera for the fisheye).
	template<typename T>
	static bool projectCamera(LensKind kind, const T *intr, const T *pCam, T *u, T *v)
	{
		T xd, yd;
		if (!lens_detail::distortPoint(kind, intr + kDistortion, pCam, &xd, &yd))
			return false;
		*u = intr[Fx] * xd + intr[Skew] * yd + intr[Cx];
		*v = intr[Fy] * yd + intr[Cy];
		return true;
	}

	// Normalized coordinates (x, y) = (X/Z, Y/Z) of a point in front of the camera -> pixel.
	template<typename T>
	static void projectNormalized(LensKind kind, const T *intr, const T &x, const T &y, T *u, T *v)
	{
		const T p[3] = { x, y, T(1) };
		if (!projectCamera(kind, intr, p, u, v))
			*u = *v = T(std::nan(""));
	}

	// Point in the camera frame -> pixel; NaN where the kind cannot project.
	cv::Point2d project(const cv::Point3d &pCam) const;
	cv::Point2d projectNormalized(const cv::Point2d &xy) const;

	// Pixel -> normalized coordinates (x, y) of the ray, inverting distortion by
	// Gauss-Newton on the forward model. Returns false when it does not converge
	// (far outside the region where the model is invertible), and for the
	// fisheye also for a ray at or beyond 90 degrees off the axis (it has no
	// normalized coordinates; unprojectRay() gives it).
	// validRadius: LensModel::validRadius() of lens() when the caller has it
	// (it costs a few hundred evaluations of the model), negative to compute
	// it here; opencv5 does not use it.
	bool undistort(const cv::Point2d &pixel, cv::Point2d *xy, double validRadius = -1.0) const;
	// Pixel -> unit ray in the camera frame, inside the kind's valid region
	// (LensModel::unproject; opencv5 with skew through undistort()).
	bool unprojectRay(const cv::Point2d &pixel, cv::Vec3d *ray, double validRadius = -1.0) const;
	// LensModel::validRadius() of lens(); +infinity for opencv5 (its own inversion checks the fold).
	double validRadius() const;
};

} // namespace calibd
