#include "camera_model.h"

#include <algorithm>

namespace calibd {

namespace {

// Distortion of normalized coordinates and its 2x2 Jacobian d(xd, yd)/d(x, y).
void distortWithJacobian(const double *intr, double x, double y, double *xd, double *yd, double J[4])
{
	const double k1 = intr[CameraModel::K1];
	const double k2 = intr[CameraModel::K2];
	const double k3 = intr[CameraModel::K3];
	const double p1 = intr[CameraModel::P1];
	const double p2 = intr[CameraModel::P2];

	const double r2 = x * x + y * y;
	const double radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3));
	// d(radial)/d(r2)
	const double dRadial = k1 + r2 * (2.0 * k2 + 3.0 * r2 * k3);

	*xd = x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x);
	*yd = y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y;

	// d(r2)/dx = 2x, d(r2)/dy = 2y
	J[0] = radial + x * dRadial * 2.0 * x + 2.0 * p1 * y + p2 * 6.0 * x;  // dxd/dx
	J[1] = x * dRadial * 2.0 * y + 2.0 * p1 * x + p2 * 2.0 * y;           // dxd/dy
	J[2] = y * dRadial * 2.0 * x + p1 * 2.0 * x + 2.0 * p2 * y;           // dyd/dx
	J[3] = radial + y * dRadial * 2.0 * y + p1 * 6.0 * y + 2.0 * p2 * x;  // dyd/dy
}

} // namespace

CameraModel CameraModel::fromOpenCv(const cv::Matx33d &K, const std::array<double, 5> &dist, cv::Size size)
{
	CameraModel m;
	m.params[Fx] = K(0, 0);
	m.params[Fy] = K(1, 1);
	m.params[Cx] = K(0, 2);
	m.params[Cy] = K(1, 2);
	m.params[Skew] = K(0, 1);
	m.params[K1] = dist[0];
	m.params[K2] = dist[1];
	m.params[P1] = dist[2];
	m.params[P2] = dist[3];
	m.params[K3] = dist[4];
	m.imageSize = size;
	return m;
}

cv::Matx33d CameraModel::cameraMatrix() const
{
	return { fx(), skew(), cx(),
		 0.0, fy(), cy(),
		 0.0, 0.0, 1.0 };
}

cv::Point2d CameraModel::project(const cv::Point3d &pCam) const
{
	const double p[3] = { pCam.x, pCam.y, pCam.z };
	cv::Point2d uv;
	projectCamera(params.data(), p, &uv.x, &uv.y);
	return uv;
}

cv::Point2d CameraModel::projectNormalized(const cv::Point2d &xy) const
{
	cv::Point2d uv;
	projectNormalized(params.data(), xy.x, xy.y, &uv.x, &uv.y);
	return uv;
}

bool CameraModel::undistort(const cv::Point2d &pixel, cv::Point2d *xy) const
{
	const double *intr = params.data();
	if (!std::isfinite(pixel.x) || !std::isfinite(pixel.y) || !(fx() != 0.0) || !(fy() != 0.0))
		return false;

	// Undo K: distorted normalized coordinates.
	const double ydT = (pixel.y - cy()) / fy();
	const double xdT = (pixel.x - cx() - skew() * ydT) / fx();
	if (!std::isfinite(xdT) || !std::isfinite(ydT))
		return false;

	// Solve distort(x, y) = (xdT, ydT) by Newton steps with a backtracking line
	// search on the residual norm. The model is only invertible where the
	// Jacobian stays non-singular with positive determinant (before the radial
	// curve folds back); a solution outside that region is refused.
	const double scale = std::max(1.0, std::hypot(xdT, ydT));
	const double tol = 1e-15 * scale;
	double x = xdT, y = ydT;
	double xd, yd, J[4];
	distortWithJacobian(intr, x, y, &xd, &yd, J);
	double ex = xdT - xd, ey = ydT - yd;
	double err = std::hypot(ex, ey);

	constexpr int kMaxIterations = 100;
	for (int it = 0; it < kMaxIterations && err > tol; ++it) {
		const double det = J[0] * J[3] - J[1] * J[2];
		if (!std::isfinite(det) || std::abs(det) < 1e-12)
			return false;
		const double dx = (J[3] * ex - J[1] * ey) / det;
		const double dy = (-J[2] * ex + J[0] * ey) / det;

		double step = 1.0;
		bool improved = false;
		for (int ls = 0; ls < 30; ++ls, step *= 0.5) {
			const double xn = x + step * dx;
			const double yn = y + step * dy;
			double xdn, ydn, Jn[4];
			distortWithJacobian(intr, xn, yn, &xdn, &ydn, Jn);
			const double exn = xdT - xdn, eyn = ydT - ydn;
			const double errn = std::hypot(exn, eyn);
			if (std::isfinite(errn) && errn < err) {
				x = xn;
				y = yn;
				ex = exn;
				ey = eyn;
				err = errn;
				std::copy(Jn, Jn + 4, J);
				improved = true;
				break;
			}
		}
		if (!improved)
			break;
	}

	if (!(err <= tol * 1e3) || !std::isfinite(x) || !std::isfinite(y))
		return false;
	// Beyond the fold of the radial curve Newton can land on another preimage
	// (e.g. on the far side of the centre). The physical one lies on the first
	// increasing branch of r -> r (1 + k1 r^2 + k2 r^4 + k3 r^6): its derivative
	// 1 + 3 k1 r^2 + 5 k2 r^4 + 7 k3 r^6 stays positive from 0 to the solution.
	if (J[0] * J[3] - J[1] * J[2] <= 0.0)
		return false;
	const double r2 = x * x + y * y;
	constexpr int kSamples = 16;
	for (int i = 1; i <= kSamples; ++i) {
		const double s = r2 * i / kSamples;
		const double slope = 1.0 + s * (3.0 * intr[K1] + s * (5.0 * intr[K2] + s * 7.0 * intr[K3]));
		if (!(slope > 0.0))
			return false;
	}

	*xy = { x, y };
	return true;
}

} // namespace calibd
