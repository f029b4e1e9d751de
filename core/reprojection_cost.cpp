#include "reprojection_cost.h"

#include <cmath>
#include <limits>

namespace calibd {

ReprojectionCost::ReprojectionCost(std::vector<Corner> corners)
	: corners_(std::move(corners))
{
	set_num_residuals(2 * static_cast<int>(corners_.size()));
	mutable_parameter_block_sizes()->push_back(CameraModel::kIntrinsicCount);
	mutable_parameter_block_sizes()->push_back(6);
}

bool ReprojectionCost::Evaluate(double const *const *parameters, double *residuals, double **jacobians) const
{
	using M = CameraModel;
	constexpr int kI = CameraModel::kIntrinsicCount;
	const double *intr = parameters[0];
	const double *pose = parameters[1];
	double *jIntr = jacobians ? jacobians[0] : nullptr;
	double *jPose = jacobians ? jacobians[1] : nullptr;

	// Column-major R, as ReprojectionFunctor computes it.
	double R[9];
	ceres::AngleAxisToRotationMatrix(pose, R);

	// Derivative of the rotated point q = R p with respect to the angle-axis w:
	// d(q)/dw = -[q]x J(w), J the left Jacobian of SO(3),
	//   J = sin(t)/t I + (1 - cos(t))/t^2 [w]x + (t - sin(t))/t^3 w w^T,  t = |w|,
	// so d(q)/dw_k = c_k x q with c_k = J e_k. Near t = 0 the three factors
	// come from their series, which avoids the cancellation in 1 - cos(t).
	// Below Ceres' own small-angle threshold R is I + [w]x, whose derivative is
	// d(q)/dw_k = e_k x p (p the board point): J = I, applied to p.
	double C[3][3] = {}; // C[k] = c_k = column k of J
	const double *w = pose;
	const double theta2 = w[0] * w[0] + w[1] * w[1] + w[2] * w[2];
	const bool smallAngle = !(theta2 > std::numeric_limits<double>::epsilon());
	if (jPose) {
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

	const double fx = intr[M::Fx], fy = intr[M::Fy], s = intr[M::Skew];
	const double k1 = intr[M::K1], k2 = intr[M::K2], k3 = intr[M::K3];
	const double p1 = intr[M::P1], p2 = intr[M::P2];

	for (size_t i = 0; i < corners_.size(); ++i) {
		const Corner &c = corners_[i];
		// Values: the arithmetic of ReprojectionFunctor and CameraModel::projectNormalized.
		// q = R p; (R0 X + R3 Y) + t rounds as the functor's sum does.
		const double q[3] = {
			R[0] * c.X + R[3] * c.Y,
			R[1] * c.X + R[4] * c.Y,
			R[2] * c.X + R[5] * c.Y,
		};
		const double pCam[3] = { q[0] + pose[3], q[1] + pose[4], q[2] + pose[5] };
		if (!(pCam[2] > 1e-9))
			return false;
		const double x = pCam[0] / pCam[2];
		const double y = pCam[1] / pCam[2];
		const double r2 = x * x + y * y;
		const double radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3));
		const double xd = x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x);
		const double yd = y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y;
		const double u = fx * xd + s * yd + intr[M::Cx];
		const double v = fy * yd + intr[M::Cy];
		residuals[2 * i] = c.u - u;
		residuals[2 * i + 1] = c.v - v;

		if (!jIntr && !jPose)
			continue;

		// Residuals are measured - predicted: every derivative below is negated.
		const double r4 = r2 * r2, r6 = r4 * r2;
		const double xy2 = 2.0 * x * y;
		const double rx = r2 + 2.0 * x * x; // d(xd)/d(p2)
		const double ry = r2 + 2.0 * y * y; // d(yd)/d(p1)
		if (jIntr) {
			double *ju = jIntr + 2 * i * kI;
			double *jv = ju + kI;
			// u = fx xd + s yd + cx, v = fy yd + cy; d(xd, yd)/d(k1, k2, k3) =
			// (x, y) r2^n, d/d(p1) = (2xy, r2 + 2y^2), d/d(p2) = (r2 + 2x^2, 2xy).
			ju[M::Fx] = -xd;
			ju[M::Fy] = 0.0;
			ju[M::Cx] = -1.0;
			ju[M::Cy] = 0.0;
			ju[M::Skew] = -yd;
			const double ku = fx * x + s * y; // d(u)/d(radial)
			ju[M::K1] = -ku * r2;
			ju[M::K2] = -ku * r4;
			ju[M::K3] = -ku * r6;
			ju[M::P1] = -(fx * xy2 + s * ry);
			ju[M::P2] = -(fx * rx + s * xy2);

			jv[M::Fx] = 0.0;
			jv[M::Fy] = -yd;
			jv[M::Cx] = 0.0;
			jv[M::Cy] = -1.0;
			jv[M::Skew] = 0.0;
			const double kv = fy * y;
			jv[M::K1] = -kv * r2;
			jv[M::K2] = -kv * r4;
			jv[M::K3] = -kv * r6;
			jv[M::P1] = -fy * ry;
			jv[M::P2] = -fy * xy2;
		}
		if (jPose) {
			// d(xd, yd)/d(x, y)
			const double dRadial = k1 + r2 * (2.0 * k2 + 3.0 * r2 * k3);
			const double dxx = radial + 2.0 * x * x * dRadial + 2.0 * p1 * y + 6.0 * p2 * x;
			const double dxy = 2.0 * x * y * dRadial + 2.0 * p1 * x + 2.0 * p2 * y;
			const double dyx = dxy;
			const double dyy = radial + 2.0 * y * y * dRadial + 6.0 * p1 * y + 2.0 * p2 * x;
			// d(u, v)/d(x, y) = [fx s; 0 fy] d(xd, yd)/d(x, y)
			const double m00 = fx * dxx + s * dyx, m01 = fx * dxy + s * dyy;
			const double m10 = fy * dyx, m11 = fy * dyy;
			// d(u, v)/d(pCam) with x = X/Z, y = Y/Z; negated for the residual.
			const double iz = 1.0 / pCam[2];
			const double g[2][3] = {
				{ -m00 * iz, -m01 * iz, (m00 * x + m01 * y) * iz },
				{ -m10 * iz, -m11 * iz, (m10 * x + m11 * y) * iz },
			};
			// Point whose rotation derivative is taken (see C above).
			const double p[3] = { smallAngle ? c.X : q[0], smallAngle ? c.Y : q[1], smallAngle ? 0.0 : q[2] };
			for (int r = 0; r < 2; ++r) {
				double *row = jPose + (2 * i + r) * 6;
				// g . (c_k x p) = c_k . (p x g)
				const double h0 = p[1] * g[r][2] - p[2] * g[r][1];
				const double h1 = p[2] * g[r][0] - p[0] * g[r][2];
				const double h2 = p[0] * g[r][1] - p[1] * g[r][0];
				for (int k = 0; k < 3; ++k)
					row[k] = C[k][0] * h0 + C[k][1] * h1 + C[k][2] * h2;
				row[3] = g[r][0];
				row[4] = g[r][1];
				row[5] = g[r][2];
			}
		}
	}
	return true;
}

} // namespace calibd
