#include "intrinsics_covariance.h"

#include <cmath>
#include <limits>

#include <Eigen/Dense>
#include <ceres/cost_function.h>

namespace calibd {

namespace {

constexpr int kCount = CameraModel::kIntrinsicCount;
using MatI = Eigen::Matrix<double, kCount, kCount>;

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

// The Schur complement over all intrinsics; the free ones' block of it is
// the complement of the free columns alone (eliminating the pose does not
// mix columns of A). A cost's intrinsics block is its lens kind's (the
// leading parameters); the rest of Sfull stays zero. One pass per view,
// buffers reused, no heap allocation in the products.
// Returns an empty string, or why it cannot be formed.
std::string schurComplement(const std::vector<const ceres::CostFunction *> &costs,
			    const std::array<double, kCount> &intrinsics, const std::vector<std::array<double, 6>> &poses,
			    MatI *Sfull, long *residuals)
{
	using Block = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, kCount, kCount>;
	using PoseBlock = Eigen::Matrix<double, 6, Eigen::Dynamic, 0, 6, kCount>;
	using Rows = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
	Sfull->setZero();
	*residuals = 0;
	std::vector<double> r, ja, jp;
	for (size_t v = 0; v < costs.size(); ++v) {
		const int m = costs[v]->num_residuals();
		const int n = costs[v]->parameter_block_sizes().at(0);
		if (n > kCount || n < 1)
			return "unexpected intrinsics block";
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

		Eigen::Matrix<double, 6, 6> PtP;
		PtP.noalias() = P.transpose() * P;
		PoseBlock PtA(6, n);
		PtA.noalias() = P.transpose() * A;
		Eigen::LDLT<Eigen::Matrix<double, 6, 6>> ldlt(PtP);
		if (ldlt.info() != Eigen::Success || !(ldlt.vectorD().minCoeff() > 1e-12 * ldlt.vectorD().maxCoeff()))
			return "a board pose is not determined by its corners";
		Block S(n, n);
		S.noalias() = A.transpose() * A;
		S.noalias() -= PtA.transpose() * ldlt.solve(PtA);
		Sfull->topLeftCorner(n, n) += S;
	}
	return {};
}

// sigma2 * S^-1, with the rank test on the scaled matrix so units (pixels vs.
// unitless distortion) do not decide it. Returns an empty string, or why not.
std::string scaledInverse(const Eigen::MatrixXd &S, double sigma2, Eigen::MatrixXd *C)
{
	const long nf = S.rows();
	const Eigen::VectorXd d = S.diagonal();
	if (!(d.minCoeff() > 0.0))
		return "rank-deficient: a free intrinsic does not change the residuals";
	const Eigen::VectorXd dInv = d.cwiseSqrt().cwiseInverse();
	const Eigen::MatrixXd Sn = dInv.asDiagonal() * S * dInv.asDiagonal();
	Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(Sn);
	if (es.info() != Eigen::Success || !(es.eigenvalues()(0) > 1e-12 * es.eigenvalues()(nf - 1)))
		return "rank-deficient: the views do not determine all free intrinsics";

	const Eigen::MatrixXd Cn = es.eigenvectors() * es.eigenvalues().cwiseInverse().asDiagonal() *
				   es.eigenvectors().transpose();
	*C = sigma2 * (dInv.asDiagonal() * Cn * dInv.asDiagonal());
	if (!C->allFinite())
		return "covariance is not finite";
	return {};
}

} // namespace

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

	MatI Sfull;
	long residuals = 0;
	if (std::string why = schurComplement(costs, intrinsics, poses, &Sfull, &residuals); !why.empty())
		return failedCovariance(isFree, why);
	Eigen::MatrixXd S(nf, nf);
	for (int i = 0; i < nf; ++i)
		for (int j = 0; j < nf; ++j)
			S(i, j) = Sfull(freeIdx[i], freeIdx[j]);

	const long dof = residuals - nf - 6 * static_cast<long>(costs.size());
	if (dof <= 0)
		return failedCovariance(isFree, "no redundancy (residuals <= parameters)");
	Eigen::MatrixXd C;
	const double sigma2 = sumSquaredResiduals / dof;
	if (std::string why = scaledInverse(S, sigma2, &C); !why.empty())
		return failedCovariance(isFree, why);

	CovarianceResult out;
	out.noiseVariance = sigma2;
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
