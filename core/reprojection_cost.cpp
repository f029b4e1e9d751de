#include "reprojection_cost.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace calibd {

ReprojectionCost::ReprojectionCost(std::vector<Corner> corners, LensKind kind)
	: corners_(std::move(corners)), kind_(kind), blockSize_(CameraModel::parameterCount(kind))
{
	set_num_residuals(2 * static_cast<int>(corners_.size()));
	mutable_parameter_block_sizes()->push_back(blockSize_);
	mutable_parameter_block_sizes()->push_back(6);
	weighted_ = std::any_of(corners_.begin(), corners_.end(), [](const Corner &c) { return c.weighted(); });
}

void ReprojectionCost::whiten(double *residuals, double *jIntr, double *jPose) const
{
	auto rows = [](const Corner &c, double *u, double *v, int n) {
		for (int j = 0; j < n; ++j) {
			u[j] = c.wuu * u[j] + c.wuv * v[j];
			v[j] *= c.wvv;
		}
	};
	for (size_t i = 0; i < corners_.size(); ++i) {
		const Corner &c = corners_[i];
		if (!c.weighted())
			continue;
		rows(c, residuals + 2 * i, residuals + 2 * i + 1, 1);
		if (jIntr)
			rows(c, jIntr + 2 * i * blockSize_, jIntr + (2 * i + 1) * blockSize_, blockSize_);
		if (jPose)
			rows(c, jPose + 2 * i * 6, jPose + (2 * i + 1) * 6, 6);
	}
}

namespace {

using M = CameraModel;

// The intrinsics, unpacked once per view.
struct Lens {
	explicit Lens(const double *intr)
		: fx(intr[M::Fx]), fy(intr[M::Fy]), cx(intr[M::Cx]), cy(intr[M::Cy]), s(intr[M::Skew]),
		  k1(intr[M::K1]), k2(intr[M::K2]), k3(intr[M::K3]), p1(intr[M::P1]), p2(intr[M::P2])
	{
	}
	double fx, fy, cx, cy, s, k1, k2, k3, p1, p2;
};

// Derivative of the rotated point q = R p with respect to the angle-axis w:
// d(q)/dw = -[q]x J(w), J the left Jacobian of SO(3),
//   J = sin(t)/t I + (1 - cos(t))/t^2 [w]x + (t - sin(t))/t^3 w w^T,  t = |w|,
// so d(q)/dw_k = c_k x q with c_k = J e_k. Near t = 0 the three factors come
// from their series, which avoids the cancellation in 1 - cos(t). Below Ceres'
// own small-angle threshold R is I + [w]x, whose derivative is
// d(q)/dw_k = e_k x p (p the board point): J = I, applied to p.
// Fills C[k] = c_k (column k of J).
void leftJacobianColumns(const double *w, double theta2, bool smallAngle, double C[3][3])
{
	double a = 1.0, b = 0.0, g = 0.0; // J = a I + b [w]x + g w w^T
	if (!smallAngle) {
		if (theta2 < 1e-4) {
			a = 1.0 - theta2 / 6.0 * (1.0 - theta2 / 20.0);
			b = 0.5 - theta2 / 24.0 * (1.0 - theta2 / 30.0);
			g = 1.0 / 6.0 - theta2 / 120.0 * (1.0 - theta2 / 42.0);
		} else {
			const double theta = std::sqrt(theta2);
			const double sn = std::sin(theta), cs = std::cos(theta);
			a = sn / theta;
			b = (1.0 - cs) / theta2;
			g = (theta - sn) / (theta2 * theta);
		}
	}
	for (int k = 0; k < 3; ++k)
		for (int j = 0; j < 3; ++j)
			C[k][j] = (j == k ? a : 0.0) + g * w[j] * w[k];
	// [w]x (row j, column k) goes to C[k][j].
	C[1][0] -= b * w[2];
	C[2][0] += b * w[1];
	C[0][1] += b * w[2];
	C[2][1] -= b * w[0];
	C[0][2] -= b * w[1];
	C[1][2] += b * w[0];
}

// One corner through the model, with what its derivatives share.
struct CornerProjection {
	double q[3];    // R p
	double pCam[3]; // R p + t
	double x, y, r2, radial, xd, yd;
	double u, v;
};

// Values: the arithmetic of ReprojectionFunctor and
// CameraModel::projectNormalized. False when the corner is not in front of the
// camera.
inline bool projectCorner(const double *R, const double *pose, const Lens &l, const ReprojectionCorner &c,
			  CornerProjection *p)
{
	// q = R p; (R0 X + R3 Y) + t rounds as the functor's sum does.
	p->q[0] = R[0] * c.X + R[3] * c.Y;
	p->q[1] = R[1] * c.X + R[4] * c.Y;
	p->q[2] = R[2] * c.X + R[5] * c.Y;
	p->pCam[0] = p->q[0] + pose[3];
	p->pCam[1] = p->q[1] + pose[4];
	p->pCam[2] = p->q[2] + pose[5];
	if (!(p->pCam[2] > 1e-9))
		return false;
	const double x = p->pCam[0] / p->pCam[2];
	const double y = p->pCam[1] / p->pCam[2];
	const double r2 = x * x + y * y;
	p->x = x;
	p->y = y;
	p->r2 = r2;
	p->radial = 1.0 + r2 * (l.k1 + r2 * (l.k2 + r2 * l.k3));
	p->xd = x * p->radial + 2.0 * l.p1 * x * y + l.p2 * (r2 + 2.0 * x * x);
	p->yd = y * p->radial + l.p1 * (r2 + 2.0 * y * y) + 2.0 * l.p2 * x * y;
	p->u = l.fx * p->xd + l.s * p->yd + l.cx;
	p->v = l.fy * p->yd + l.cy;
	return true;
}

// The corner's two rows of d(residual)/d(intrinsics). Residuals are measured -
// predicted: every derivative is negated.
inline void intrinsicsRows(const Lens &l, const CornerProjection &p, double *ju, double *jv)
{
	const double x = p.x, y = p.y, r2 = p.r2, r4 = r2 * r2, r6 = r4 * r2;
	const double xy2 = 2.0 * x * y;
	const double rx = r2 + 2.0 * x * x; // d(xd)/d(p2)
	const double ry = r2 + 2.0 * y * y; // d(yd)/d(p1)
	// u = fx xd + s yd + cx, v = fy yd + cy; d(xd, yd)/d(k1, k2, k3) =
	// (x, y) r2^n, d/d(p1) = (2xy, r2 + 2y^2), d/d(p2) = (r2 + 2x^2, 2xy).
	ju[M::Fx] = -p.xd;
	ju[M::Fy] = 0.0;
	ju[M::Cx] = -1.0;
	ju[M::Cy] = 0.0;
	ju[M::Skew] = -p.yd;
	const double ku = l.fx * x + l.s * y; // d(u)/d(radial)
	ju[M::K1] = -ku * r2;
	ju[M::K2] = -ku * r4;
	ju[M::K3] = -ku * r6;
	ju[M::P1] = -(l.fx * xy2 + l.s * ry);
	ju[M::P2] = -(l.fx * rx + l.s * xy2);

	jv[M::Fx] = 0.0;
	jv[M::Fy] = -p.yd;
	jv[M::Cx] = 0.0;
	jv[M::Cy] = -1.0;
	jv[M::Skew] = 0.0;
	const double kv = l.fy * y;
	jv[M::K1] = -kv * r2;
	jv[M::K2] = -kv * r4;
	jv[M::K3] = -kv * r6;
	jv[M::P1] = -l.fy * ry;
	jv[M::P2] = -l.fy * xy2;
}

// The rows of d(residual)/d(pose) from g = d(residual)/d(pCam) (2 x 3) and q,
// the point whose rotation derivative is taken (see leftJacobianColumns()).
inline void chainPose(const double g[2][3], const double q[3], const double C[3][3], double *rows)
{
	for (int r = 0; r < 2; ++r) {
		double *row = rows + r * 6;
		// g . (c_k x q) = c_k . (q x g)
		const double h0 = q[1] * g[r][2] - q[2] * g[r][1];
		const double h1 = q[2] * g[r][0] - q[0] * g[r][2];
		const double h2 = q[0] * g[r][1] - q[1] * g[r][0];
		for (int k = 0; k < 3; ++k)
			row[k] = C[k][0] * h0 + C[k][1] * h1 + C[k][2] * h2;
		row[3] = g[r][0];
		row[4] = g[r][1];
		row[5] = g[r][2];
	}
}

// The corner's two rows of d(residual)/d(pose), C from leftJacobianColumns().
inline void poseRows(const Lens &l, const CornerProjection &p, const ReprojectionCorner &c, bool smallAngle,
		     const double C[3][3], double *rows)
{
	const double x = p.x, y = p.y, r2 = p.r2;
	// d(xd, yd)/d(x, y)
	const double dRadial = l.k1 + r2 * (2.0 * l.k2 + 3.0 * r2 * l.k3);
	const double dxx = p.radial + 2.0 * x * x * dRadial + 2.0 * l.p1 * y + 6.0 * l.p2 * x;
	const double dxy = 2.0 * x * y * dRadial + 2.0 * l.p1 * x + 2.0 * l.p2 * y;
	const double dyx = dxy;
	const double dyy = p.radial + 2.0 * y * y * dRadial + 6.0 * l.p1 * y + 2.0 * l.p2 * x;
	// d(u, v)/d(x, y) = [fx s; 0 fy] d(xd, yd)/d(x, y)
	const double m00 = l.fx * dxx + l.s * dyx, m01 = l.fx * dxy + l.s * dyy;
	const double m10 = l.fy * dyx, m11 = l.fy * dyy;
	// d(u, v)/d(pCam) with x = X/Z, y = Y/Z; negated for the residual.
	const double iz = 1.0 / p.pCam[2];
	const double g[2][3] = {
		{ -m00 * iz, -m01 * iz, (m00 * x + m01 * y) * iz },
		{ -m10 * iz, -m11 * iz, (m10 * x + m11 * y) * iz },
	};
	// Point whose rotation derivative is taken (see leftJacobianColumns()).
	const double q[3] = { smallAngle ? c.X : p.q[0], smallAngle ? c.Y : p.q[1], smallAngle ? 0.0 : p.q[2] };
	chainPose(g, q, C, rows);
}

// The lens of the intrinsics block, without skew (LensModel has none).
LensModel lensOf(LensKind kind, const double *intr)
{
	LensModel lens;
	lens.kind = kind;
	lens.params.assign(intr, intr + 4);
	lens.params.insert(lens.params.end(), intr + M::kDistortion, intr + M::kDistortion + lensDistortionCount(kind));
	return lens;
}

// One corner's intrinsics rows from the lens' parameter Jacobian (u row then
// v row, n columns), plus the skew: u = u_lens + s yd, yd = (v - cy) / fy,
// which depends on the distortion coefficients only. Negated (residuals).
// Rows of `block` entries.
inline void lensIntrinsicsRows(const double *dParams, int n, double s, double fy, double yd, int block, double *ju,
			       double *jv)
{
	std::fill(ju, ju + block, 0.0);
	std::fill(jv, jv + block, 0.0);
	for (int i = 0; i < n; ++i) {
		const int to = i < LensModel::Distortion ? i : M::kDistortion + i - LensModel::Distortion;
		const double dv = dParams[n + i];
		const bool lensOnly = i >= LensModel::Distortion;
		ju[to] = -(dParams[i] + (lensOnly ? s * dv / fy : 0.0));
		jv[to] = -dv;
	}
	ju[M::Skew] = -yd;
}

} // namespace

bool ReprojectionCost::evaluateLens(const double *intr, const double *pose, const double *R, bool smallAngle,
				    const double C[3][3], double *residuals, double *jIntr, double *jPose) const
{
	const LensModel lens = lensOf(kind_, intr);
	const int n = lens.parameterCount();
	const double s = intr[M::Skew], fy = intr[M::Fy], cy = intr[M::Cy];
	std::vector<double> dParams(2 * n);
	double dPoint[6];
	for (size_t i = 0; i < corners_.size(); ++i) {
		const Corner &c = corners_[i];
		const double q[3] = { R[0] * c.X + R[3] * c.Y, R[1] * c.X + R[4] * c.Y, R[2] * c.X + R[5] * c.Y };
		const cv::Point3d pCam(q[0] + pose[3], q[1] + pose[4], q[2] + pose[5]);
		if (!lensSeesBehind(kind_) && !(pCam.z > 1e-9))
			return false;
		cv::Point2d uv;
		if (!lens.projectWithJacobian(pCam, &uv, jPose ? dPoint : nullptr, jIntr ? dParams.data() : nullptr))
			return false;
		const double yd = (uv.y - cy) / fy;
		residuals[2 * i] = c.u - (uv.x + s * yd);
		residuals[2 * i + 1] = c.v - uv.y;
		if (jIntr)
			lensIntrinsicsRows(dParams.data(), n, s, fy, yd, blockSize_, jIntr + 2 * i * blockSize_,
					   jIntr + (2 * i + 1) * blockSize_);
		if (jPose) {
			const double g[2][3] = {
				{ -(dPoint[0] + s * dPoint[3] / fy), -(dPoint[1] + s * dPoint[4] / fy),
				  -(dPoint[2] + s * dPoint[5] / fy) },
				{ -dPoint[3], -dPoint[4], -dPoint[5] },
			};
			const double qr[3] = { smallAngle ? c.X : q[0], smallAngle ? c.Y : q[1], smallAngle ? 0.0 : q[2] };
			chainPose(g, qr, C, jPose + 2 * i * 6);
		}
	}
	return true;
}

bool ReprojectionCost::Evaluate(double const *const *parameters, double *residuals, double **jacobians) const
{
	const double *pose = parameters[1];
	double *jIntr = jacobians ? jacobians[0] : nullptr;
	double *jPose = jacobians ? jacobians[1] : nullptr;

	// Column-major R, as ReprojectionFunctor computes it.
	double R[9];
	ceres::AngleAxisToRotationMatrix(pose, R);
	double C[3][3] = {};
	const double theta2 = pose[0] * pose[0] + pose[1] * pose[1] + pose[2] * pose[2];
	const bool smallAngle = !(theta2 > std::numeric_limits<double>::epsilon());
	if (jPose)
		leftJacobianColumns(pose, theta2, smallAngle, C);

	if (kind_ != LensKind::OpenCv5) {
		if (!evaluateLens(parameters[0], pose, R, smallAngle, C, residuals, jIntr, jPose))
			return false;
		if (weighted_)
			whiten(residuals, jIntr, jPose);
		return true;
	}
	const Lens lens(parameters[0]);
	CornerProjection p;
	for (size_t i = 0; i < corners_.size(); ++i) {
		const Corner &c = corners_[i];
		if (!projectCorner(R, pose, lens, c, &p))
			return false;
		residuals[2 * i] = c.u - p.u;
		residuals[2 * i + 1] = c.v - p.v;
		if (jIntr)
			intrinsicsRows(lens, p, jIntr + 2 * i * blockSize_, jIntr + (2 * i + 1) * blockSize_);
		if (jPose)
			poseRows(lens, p, c, smallAngle, C, jPose + 2 * i * 6);
	}
	if (weighted_)
		whiten(residuals, jIntr, jPose);
	return true;
}

} // namespace calibd
