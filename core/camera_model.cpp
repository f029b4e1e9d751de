#include "camera_model.h"

#include <algorithm>
#include <limits>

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

// opencv5 (with skew): the Newton inversion of Brown-Conrady.
bool undistortBrown5(const CameraModel &m, const cv::Point2d &pixel, cv::Point2d *xy)
{
	const double *intr = m.params.data();
	if (!std::isfinite(pixel.x) || !std::isfinite(pixel.y) || !(m.fx() != 0.0) || !(m.fy() != 0.0))
		return false;

	// Undo K: distorted normalized coordinates.
	const double ydT = (pixel.y - m.cy()) / m.fy();
	const double xdT = (pixel.x - m.cx() - m.skew() * ydT) / m.fx();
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
		const double slope = 1.0 + s * (3.0 * intr[CameraModel::K1] + s * (5.0 * intr[CameraModel::K2] + s * 7.0 * intr[CameraModel::K3]));
		if (!(slope > 0.0))
			return false;
	}

	*xy = { x, y };
	return true;
}

} // namespace

CameraModel CameraModel::fromOpenCv(const cv::Matx33d &K, const std::array<double, 5> &dist, cv::Size size)
{
	return fromOpenCv(LensKind::OpenCv5, K, { dist.begin(), dist.end() }, size);
}

CameraModel CameraModel::fromOpenCv(LensKind kind, const cv::Matx33d &K, const std::vector<double> &dist,
				    cv::Size size)
{
	CameraModel m;
	m.kind = kind;
	m.params[Fx] = K(0, 0);
	m.params[Fy] = K(1, 1);
	m.params[Cx] = K(0, 2);
	m.params[Cy] = K(1, 2);
	m.params[Skew] = K(0, 1);
	const size_t n = std::min(dist.size(), static_cast<size_t>(lensDistortionCount(kind)));
	for (size_t i = 0; i < n; ++i)
		m.params[kDistortion + i] = dist[i];
	m.imageSize = size;
	return m;
}

CameraModel CameraModel::fromLens(const LensModel &lens)
{
	CameraModel m;
	m.kind = lens.kind;
	m.imageSize = lens.imageSize;
	const int n = std::min<int>(static_cast<int>(lens.params.size()), lens.parameterCount());
	for (int i = 0; i < n; ++i)
		m.params[i < LensModel::Distortion ? i : kDistortion + i - LensModel::Distortion] = lens.params[i];
	return m;
}

LensModel CameraModel::lens() const
{
	LensModel l;
	l.kind = kind;
	l.imageSize = imageSize;
	l.params = { fx(), fy(), cx(), cy() };
	const std::vector<double> d = distortion();
	l.params.insert(l.params.end(), d.begin(), d.end());
	return l;
}

std::vector<std::string> CameraModel::parameterNames() const
{
	std::vector<std::string> names = lens().parameterNames();
	names.insert(names.begin() + Skew, "skew");
	return names;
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
	if (!projectCamera(kind, params.data(), p, &uv.x, &uv.y))
		return { std::nan(""), std::nan("") };
	return uv;
}

cv::Point2d CameraModel::projectNormalized(const cv::Point2d &xy) const
{
	cv::Point2d uv;
	projectNormalized(kind, params.data(), xy.x, xy.y, &uv.x, &uv.y);
	return uv;
}

double CameraModel::validRadius() const
{
	return kind == LensKind::OpenCv5 ? std::numeric_limits<double>::infinity() : lens().validRadius();
}

bool CameraModel::unprojectRay(const cv::Point2d &pixel, cv::Vec3d *ray, double rValid) const
{
	if (kind == LensKind::OpenCv5) {
		cv::Point2d xy;
		if (!undistort(pixel, &xy))
			return false;
		const cv::Vec3d v(xy.x, xy.y, 1.0);
		*ray = v / cv::norm(v);
		return true;
	}
	if (!std::isfinite(pixel.x) || !std::isfinite(pixel.y) || !(fy() != 0.0))
		return false;
	// The skew moves u by s yd, yd = (v - cy) / fy: take it out, then the lens has none.
	const cv::Point2d noSkew(pixel.x - skew() * (pixel.y - cy()) / fy(), pixel.y);
	const LensModel l = lens();
	return l.unproject(noSkew, ray, rValid < 0.0 ? l.validRadius() : rValid);
}

bool CameraModel::undistort(const cv::Point2d &pixel, cv::Point2d *xy, double rValid) const
{
	if (kind != LensKind::OpenCv5) {
		cv::Vec3d ray;
		if (!unprojectRay(pixel, &ray, rValid) || !(ray[2] > 1e-9))
			return false;
		*xy = { ray[0] / ray[2], ray[1] / ray[2] };
		return true;
	}
	return undistortBrown5(*this, pixel, xy);
}

} // namespace calibd
