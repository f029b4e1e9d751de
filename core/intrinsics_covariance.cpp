#include "intrinsics_covariance.h"

#include <cmath>
#include <limits>

#include <Eigen/Dense>
#include <ceres/cost_function.h>

namespace calibd {

namespace {

constexpr int kCount = CameraModel::kIntrinsicCount;
constexpr double kInfinity = std::numeric_limits<double>::infinity();

// The result for a covariance that cannot be had: NaN for the free parameters.
CovarianceResult failedCovariance(const std::vector<bool> &isFree, const std::string &why)
{
	CovarianceResult out;
	out.covariance.assign(kCount * kCount, 0.0);
	out.ok = false;
	out.message = why;
	for (int i = 0; i < kCount; ++i)
		out.stddev[i] = isFree[i] ? std::numeric_limits<double>::quiet_NaN() : 0.0;
	for (int i = 0; i < kCount; ++i)
		for (int j = 0; j < kCount; ++j)
			if (isFree[i] && isFree[j])
				out.covariance[i * kCount + j] = std::numeric_limits<double>::quiet_NaN();
	return out;
}

// The Schur complement of the poses, as the triangular factor R of the
// stacked pose-free Jacobian (S = R^T R): each view's intrinsics columns A_v
// with their component along its pose columns P_v taken out (the QR of P_v),
// folded into R one view at a time. Forming S = sum A^T A - A^T P (P^T P)^-1
// P^T A instead squares the condition number: the rational model's k1..k3
// and k4..k6 nearly trade off (normalized S conditioned 1e11-1e13), and the
// normal equations lost its smallest eigenvalue to rounding (negative on some
// rendered sets) where R keeps it. A cost's intrinsics block is its lens
// kind's (the leading parameters); the others' columns are zero.
// Returns an empty string, or why it cannot be formed.
std::string schurFactor(const std::vector<const ceres::CostFunction *> &costs,
			const std::array<double, kCount> &intrinsics, const std::vector<std::array<double, 6>> &poses,
			Eigen::MatrixXd *R, long *residuals)
{
	using Rows = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
	*residuals = 0;
	int n = 0;
	std::vector<double> r, ja, jp;
	for (size_t v = 0; v < costs.size(); ++v) {
		const int m = costs[v]->num_residuals();
		const int nv = costs[v]->parameter_block_sizes().at(0);
		if (nv > kCount || nv < 1 || (n && nv != n))
			return "unexpected intrinsics block";
		if (!n)
			*R = Eigen::MatrixXd::Zero(n = nv, nv);
		*residuals += m;
		r.resize(m);
		ja.resize(static_cast<size_t>(m) * n);
		jp.resize(static_cast<size_t>(m) * 6);
		double *jac[2] = { ja.data(), jp.data() };
		const double *params[2] = { intrinsics.data(), poses[v].data() };
		const Eigen::Map<const Rows> A(ja.data(), m, n);
		const Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, 6, Eigen::RowMajor>> P(jp.data(), m, 6);
		if (!costs[v]->Evaluate(params, r.data(), jac) || !A.allFinite() || !P.allFinite())
			return "Jacobian could not be evaluated";
		if (std::string why = foldPoseFreeRows(A, P, R); !why.empty())
			return why;
	}
	return {};
}

// The sum of squared residuals of one view at the intrinsics `intr`, its pose
// re-fitted from `pose` by Gauss-Newton (each step halved until it lowers the
// sum, until a step gains less than `settle`): the cost with the pose
// marginalized, as the covariance has it. Infinity where the residuals cannot
// be evaluated.
double refittedViewCost(const ceres::CostFunction &cost, const double *intr, std::array<double, 6> pose, double settle)
{
	using PoseRows = Eigen::Matrix<double, Eigen::Dynamic, 6, Eigen::RowMajor>;
	const int m = cost.num_residuals();
	Eigen::VectorXd r(m), rn(m);
	PoseRows J(m, 6);
	auto evaluate = [&](const std::array<double, 6> &p, Eigen::VectorXd *res, double *jPose) {
		const double *params[2] = { intr, p.data() };
		double *jac[2] = { nullptr, jPose };
		return cost.Evaluate(params, res->data(), jPose ? jac : nullptr) && res->allFinite() ? res->squaredNorm()
												     : kInfinity;
	};
	double sum = evaluate(pose, &r, J.data());
	for (int it = 0; it < 10 && std::isfinite(sum) && J.allFinite(); ++it) {
		const Eigen::Matrix<double, 6, 1> step = (J.transpose() * J).ldlt().solve(-J.transpose() * r);
		double next = kInfinity;
		std::array<double, 6> trial{};
		for (double scale = 1.0; scale > 1e-3 && !(next < sum); scale *= 0.5) {
			for (int k = 0; k < 6; ++k)
				trial[k] = pose[k] + scale * step(k);
			next = evaluate(trial, &rn, nullptr);
		}
		if (!(next < sum))
			break;
		pose = trial;
		if (sum - next <= settle)
			return next;
		sum = evaluate(pose, &r, J.data());
	}
	return sum;
}

// The cost of all views at the intrinsics moved by `delta` (free parameters'
// order), each pose re-fitted to within 1e-4 sigma2 in all.
double refittedCost(const std::vector<const ceres::CostFunction *> &costs, const std::array<double, kCount> &intrinsics,
		    const std::vector<std::array<double, 6>> &poses, const std::vector<int> &freeIdx, double sigma2,
		    const Eigen::VectorXd &delta)
{
	std::array<double, kCount> moved = intrinsics;
	for (size_t j = 0; j < freeIdx.size(); ++j)
		moved[freeIdx[j]] += delta(static_cast<Eigen::Index>(j));
	double sum = 0.0;
	for (size_t v = 0; v < costs.size() && std::isfinite(sum); ++v)
		sum += refittedViewCost(*costs[v], moved.data(), poses[v], 1e-4 * sigma2 / costs.size());
	return sum;
}

// How much faster than the quadratic the cost may rise at one standard
// deviation before the direction is limited (2x in the standard deviation).
constexpr double kNonQuadratic = 4.0;

// Limits the covariance along the directions where the cost is far from the
// quadratic it is the inverse of. Along each principal direction of the
// covariance (that of its correlations, so that units do not decide), a step
// of one standard deviation raises the sum of squared residuals by sigma2 on
// the quadratic. Where the cost (the poses re-fitted) rises by more than
// kNonQuadratic times that, the direction's standard deviation becomes the
// step that raises it by sigma2: the same definition of one sigma, on the
// cost itself. The rational model's numerator and denominator share a nearly
// free common root, a curved valley the quadratic takes for a straight one
// hundreds of standard deviations long: one such step moves the projection
// where the boards were by several times the corner noise, not by the
// hundredth of it the quadratic says. Returns how many directions were limited.
int limitToCost(const std::vector<const ceres::CostFunction *> &costs, const std::array<double, kCount> &intrinsics,
		const std::vector<std::array<double, 6>> &poses, const std::vector<int> &freeIdx, double sigma2,
		Eigen::MatrixXd *C)
{
	const Eigen::VectorXd d = C->diagonal().cwiseMax(0.0).cwiseSqrt();
	if (!(d.minCoeff() > 0.0) || !(sigma2 > 0.0))
		return 0;
	const Eigen::MatrixXd Cn = d.cwiseInverse().asDiagonal() * *C * d.cwiseInverse().asDiagonal();
	const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(0.5 * (Cn + Cn.transpose()));
	if (es.info() != Eigen::Success)
		return 0;
	const double base = refittedCost(costs, intrinsics, poses, freeIdx, sigma2, Eigen::VectorXd::Zero(d.size()));
	if (!std::isfinite(base))
		return 0;
	// The rise at t standard deviations along direction e, in units of sigma2
	// (t^2 on the quadratic), the mean of both senses.
	auto rise = [&](const Eigen::VectorXd &sd, double t) {
		const double up = refittedCost(costs, intrinsics, poses, freeIdx, sigma2, t * sd);
		const double down = refittedCost(costs, intrinsics, poses, freeIdx, sigma2, -t * sd);
		return 0.5 * (up + down - 2.0 * base) / sigma2;
	};
	Eigen::VectorXd lambda = es.eigenvalues().cwiseMax(0.0);
	int limited = 0;
	for (Eigen::Index e = 0; e < lambda.size(); ++e) {
		const Eigen::VectorXd sd = d.asDiagonal() * es.eigenvectors().col(e) * std::sqrt(lambda(e));
		if (!(lambda(e) > 0.0) || rise(sd, 1.0) <= kNonQuadratic)
			continue;
		double lo = 0.5, hi = 1.0; // rise(lo) <= 1 < rise(hi) once lo is found
		while (lo > 1e-6 && rise(sd, lo) > 1.0)
			hi = lo, lo *= 0.5;
		for (int it = 0; it < 12; ++it) {
			const double mid = std::sqrt(lo * hi);
			(rise(sd, mid) > 1.0 ? hi : lo) = mid;
		}
		lambda(e) *= lo * lo;
		++limited;
	}
	if (limited)
		*C = d.asDiagonal() * es.eigenvectors() * lambda.asDiagonal() * es.eigenvectors().transpose() * d.asDiagonal();
	return limited;
}

} // namespace

// Folds one pose's rows into R: A (its free parameters' columns) with its
// component along P (its pose's columns) taken out by the QR of P, the rest
// folded into R by a QR of [R; rest]. The first call takes R of A's width.
std::string foldPoseFreeRows(const Eigen::Ref<const Eigen::MatrixXd> &A, const Eigen::Ref<const Eigen::MatrixXd> &P,
			     Eigen::MatrixXd *R)
{
	const long m = A.rows(), n = A.cols();
	if (R->rows() != n || R->cols() != n)
		*R = Eigen::MatrixXd::Zero(n, n);
	const Eigen::HouseholderQR<Eigen::MatrixXd> qp(P);
	const Eigen::VectorXd rd = qp.matrixQR().diagonal().head(std::min<long>(m, 6)).cwiseAbs();
	if (m < 6 || !(rd.minCoeff() > 1e-6 * rd.maxCoeff()))
		return "a board pose is not determined by its corners";
	// Q^T A with its first six rows (the pose's span) zeroed is the
	// pose-free part of A in Q's basis: the same R^T R.
	const Eigen::MatrixXd QtA = qp.householderQ().transpose() * A;
	Eigen::MatrixXd stack(n + m - 6, n);
	stack.topRows(n) = *R;
	stack.bottomRows(m - 6) = QtA.bottomRows(m - 6);
	const Eigen::HouseholderQR<Eigen::MatrixXd> qs(stack);
	*R = qs.matrixQR().topRows(n).triangularView<Eigen::Upper>();
	return {};
}

// sigma2 * (R^T R)^-1 from the singular values of R with its columns scaled to
// unit norm, so units (pixels vs. unitless distortion) do not decide the rank.
// Returns an empty string, or why not.
std::string scaledInverse(const Eigen::MatrixXd &R, double sigma2, Eigen::MatrixXd *C)
{
	const Eigen::VectorXd d = R.colwise().norm().transpose();
	if (!(d.minCoeff() > 0.0))
		return "rank-deficient: a free intrinsic does not change the residuals";
	const Eigen::VectorXd dInv = d.cwiseInverse();
	const Eigen::MatrixXd Rn = R * dInv.asDiagonal();
	const Eigen::JacobiSVD<Eigen::MatrixXd> svd(Rn, Eigen::ComputeFullV);
	const Eigen::VectorXd sv = svd.singularValues();
	// 1e-9 of the largest: the singular values of R are accurate to rounding
	// of the largest (1e-16), and a truly undetermined intrinsic leaves one at
	// that level.
	if (!(sv(sv.size() - 1) > 1e-9 * sv(0)))
		return "rank-deficient: the views do not determine all free intrinsics";
	const Eigen::MatrixXd Cn = svd.matrixV() * sv.array().square().inverse().matrix().asDiagonal() *
				   svd.matrixV().transpose();
	*C = sigma2 * (dInv.asDiagonal() * Cn * dInv.asDiagonal());
	if (!C->allFinite())
		return "covariance is not finite";
	return {};
}

CovarianceResult intrinsicsCovariance(const std::vector<const ceres::CostFunction *> &costs,
				      const std::array<double, CameraModel::kIntrinsicCount> &intrinsics,
				      const std::vector<std::array<double, 6>> &poses,
				      const std::vector<bool> &isFree, double sumSquaredResiduals)
{
	std::vector<int> freeIdx;
	for (int i = 0; i < kCount; ++i)
		if (isFree[i])
			freeIdx.push_back(i);
	const int nf = static_cast<int>(freeIdx.size());
	if (nf == 0 || costs.size() != poses.size())
		return failedCovariance(isFree, "nothing to estimate");

	Eigen::MatrixXd Rall;
	long residuals = 0;
	if (std::string why = schurFactor(costs, intrinsics, poses, &Rall, &residuals); !why.empty())
		return failedCovariance(isFree, why);
	// The free parameters' columns: eliminating the poses does not mix the
	// intrinsics' columns, so the free block of S is R_free^T R_free.
	Eigen::MatrixXd S(Rall.rows(), nf);
	for (int j = 0; j < nf; ++j)
		S.col(j) = freeIdx[j] < Rall.cols() ? Eigen::VectorXd(Rall.col(freeIdx[j])) : Eigen::VectorXd::Zero(Rall.rows());

	const long dof = residuals - nf - 6 * static_cast<long>(costs.size());
	if (dof <= 0)
		return failedCovariance(isFree, "no redundancy (residuals <= parameters)");
	Eigen::MatrixXd C;
	const double sigma2 = sumSquaredResiduals / dof;
	if (std::string why = scaledInverse(S, sigma2, &C); !why.empty())
		return failedCovariance(isFree, why);
	const int limited = limitToCost(costs, intrinsics, poses, freeIdx, sigma2, &C);

	CovarianceResult out;
	out.noiseVariance = sigma2;
	out.limitedDirections = limited;
	out.covariance.assign(kCount * kCount, 0.0);
	out.ok = true;
	out.stddev.fill(0.0);
	for (int i = 0; i < nf; ++i) {
		out.stddev[freeIdx[i]] = std::sqrt(std::max(0.0, C(i, i)));
		for (int j = 0; j < nf; ++j)
			out.covariance[freeIdx[i] * kCount + freeIdx[j]] = C(i, j);
	}
	return out;
}

} // namespace calibd
