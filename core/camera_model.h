#pragma once

#include <array>
#include <cmath>

#include <opencv2/core/types.hpp>

namespace calibd {

// Pinhole camera with skew and OpenCV's 5-coefficient Brown-Conrady distortion.
//
//   x = X/Z, y = Y/Z, r2 = x^2 + y^2
//   radial = 1 + k1 r2 + k2 r2^2 + k3 r2^3
//   xd = x radial + 2 p1 x y + p2 (r2 + 2 x^2)
//   yd = y radial + p1 (r2 + 2 y^2) + 2 p2 x y
//   u  = fx xd + s yd + cx,  v = fy yd + cy
//
// Parameter block layout shared with the Ceres cost functions (kIntrinsicCount doubles):
//   [0] fx [1] fy [2] cx [3] cy [4] s [5] k1 [6] k2 [7] p1 [8] p2 [9] k3
struct CameraModel {
	static constexpr int kIntrinsicCount = 10;
	enum Index { Fx = 0, Fy, Cx, Cy, Skew, K1, K2, P1, P2, K3 };

	std::array<double, kIntrinsicCount> params{};
	cv::Size imageSize;

	double fx() const { return params[Fx]; }
	double fy() const { return params[Fy]; }
	double cx() const { return params[Cx]; }
	double cy() const { return params[Cy]; }
	double skew() const { return params[Skew]; }
	// k1 k2 p1 p2 k3, OpenCV's order.
	std::array<double, 5> distortion() const
	{
		return { params[K1], params[K2], params[P1], params[P2], params[K3] };
	}

	static CameraModel fromOpenCv(const cv::Matx33d &K, const std::array<double, 5> &dist, cv::Size size);
	cv::Matx33d cameraMatrix() const;

	// Distorts normalized coordinates (x, y) and applies K. Templated so the
	// Ceres autodiff functors run exactly this code (ReprojectionCost repeats
	// its arithmetic next to the closed-form Jacobian and is tested against it).
	template<typename T>
	static void projectNormalized(const T *intr, const T &x, const T &y, T *u, T *v)
	{
		const T r2 = x * x + y * y;
		const T radial = T(1) + r2 * (intr[K1] + r2 * (intr[K2] + r2 * intr[K3]));
		const T xd = x * radial + T(2) * intr[P1] * x * y + intr[P2] * (r2 + T(2) * x * x);
		const T yd = y * radial + intr[P1] * (r2 + T(2) * y * y) + T(2) * intr[P2] * x * y;
		*u = intr[Fx] * xd + intr[Skew] * yd + intr[Cx];
		*v = intr[Fy] * yd + intr[Cy];
	}

	// Point in the camera frame -> pixel. Z must be > 0.
	template<typename T>
	static void projectCamera(const T *intr, const T *pCam, T *u, T *v)
	{
		const T x = pCam[0] / pCam[2];
		const T y = pCam[1] / pCam[2];
		projectNormalized(intr, x, y, u, v);
	}

	cv::Point2d project(const cv::Point3d &pCam) const;
	cv::Point2d projectNormalized(const cv::Point2d &xy) const;

	// Pixel -> normalized coordinates (x, y) of the ray, inverting distortion by
	// Gauss-Newton on the forward model. Returns false when it does not converge
	// (far outside the region where the model is invertible).
	bool undistort(const cv::Point2d &pixel, cv::Point2d *xy) const;
};

} // namespace calibd
