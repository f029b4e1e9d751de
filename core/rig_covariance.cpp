#include "rig_covariance.h"

#include <cmath>

#include <Eigen/Dense>
#include <ceres/cost_function.h>

#include "intrinsics_covariance.h"

namespace calibd {

namespace {

using Rows = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

// Where each camera's free parameters sit among the columns: its free
// intrinsics, then (but for the reference) its rt_cam_ref.
struct Columns {
	std::vector<int> intrinsics, camRef; // per camera: the first column (camRef: -1 for the reference)
	int count = 0;
};

Columns columnsOf(const RigCovarianceInput &in)
{
	Columns c;
	for (size_t cam = 0; cam < in.camRef.size(); ++cam) {
		c.intrinsics.push_back(c.count);
		c.count += static_cast<int>(in.freeIntrinsics[cam].size());
		c.camRef.push_back(cam == 0 ? -1 : c.count);
		c.count += cam == 0 ? 0 : 6;
	}
	return c;
}

// The width of camera c's free columns (contiguous: its intrinsics, then its pose).
int cameraWidth(const RigCovarianceInput &in, int c)
{
	return static_cast<int>(in.freeIntrinsics[c].size()) + (c == 0 ? 0 : 6);
}

// One view's rows as [its board pose's 6 columns | its camera's free columns],
// compressed to their triangular factor by a QR when taller than wide: the
// orthogonal row operations leave the normal equations, and so the Schur
// complement, as they are, and the instant's fold gets a few rows per view
// instead of two per corner. Empty when the cost cannot be evaluated.
Eigen::MatrixXd viewBlock(const RigCovarianceInput &in, const RigCostBlock &b)
{
	const int m = b.cost->num_residuals();
	const int ni = b.cost->parameter_block_sizes().at(0);
	std::vector<double> r(m), ji(static_cast<size_t>(m) * ni), jc(m * 6), jb(m * 6);
	double *jac[3] = { ji.data(), jc.data(), jb.data() };
	const double *params[3] = { in.intrinsics[b.camera].data(), in.camRef[b.camera].data(),
				    in.refBoard[b.instant].data() };
	if (!b.cost->Evaluate(params, r.data(), jac))
		return {};
	const Eigen::Map<const Rows> Ji(ji.data(), m, ni), Jc(jc.data(), m, 6), Jb(jb.data(), m, 6);
	const std::vector<int> &free = in.freeIntrinsics[b.camera];
	const int width = 6 + cameraWidth(in, b.camera);
	Eigen::MatrixXd L(m, width);
	L.leftCols(6) = Jb;
	for (size_t j = 0; j < free.size(); ++j)
		L.col(6 + j) = Ji.col(free[j]);
	if (b.camera > 0)
		L.rightCols(6) = Jc;
	if (!L.allFinite())
		return {};
	if (m <= width)
		return L;
	const Eigen::HouseholderQR<Eigen::MatrixXd> qr(L);
	return qr.matrixQR().topRows(width).triangularView<Eigen::Upper>();
}

} // namespace

std::string rigPoseCovariance(const RigCovarianceInput &in, std::vector<std::array<double, 36>> *covariance)
{
	covariance->assign(in.camRef.size(), std::array<double, 36>{});
	if (in.freeIntrinsics.size() != in.camRef.size() || in.intrinsics.size() != in.camRef.size())
		return "the cameras' parameters do not match";
	const Columns cols = columnsOf(in);
	std::vector<std::vector<const RigCostBlock *>> byInstant(in.refBoard.size());
	for (const RigCostBlock &b : in.blocks) {
		if (b.camera < 0 || b.camera >= static_cast<int>(in.camRef.size()) || b.instant < 0 ||
		    b.instant >= static_cast<int>(in.refBoard.size()))
			return "a view names no camera or instant";
		byInstant[b.instant].push_back(&b);
	}
	Eigen::MatrixXd R = Eigen::MatrixXd::Zero(cols.count, cols.count);
	for (const auto &views : byInstant) {
		std::vector<Eigen::MatrixXd> blocks;
		long rows = 0;
		for (const RigCostBlock *b : views) {
			blocks.push_back(viewBlock(in, *b));
			if (!blocks.back().size())
				return "Jacobian could not be evaluated";
			rows += blocks.back().rows();
		}
		if (!rows)
			continue;
		Eigen::MatrixXd A = Eigen::MatrixXd::Zero(rows, cols.count), P(rows, 6);
		long row = 0;
		for (size_t v = 0; v < views.size(); ++v) {
			const Eigen::MatrixXd &blk = blocks[v];
			P.middleRows(row, blk.rows()) = blk.leftCols(6);
			A.block(row, cols.intrinsics[views[v]->camera], blk.rows(), blk.cols() - 6) = blk.rightCols(blk.cols() - 6);
			row += blk.rows();
		}
		if (std::string why = foldPoseFreeRows(A, P, &R); !why.empty())
			return why;
	}
	Eigen::MatrixXd C;
	if (std::string why = scaledInverse(R, in.variance, &C); !why.empty())
		return why;
	for (size_t cam = 1; cam < in.camRef.size(); ++cam)
		for (int i = 0; i < 6; ++i)
			for (int j = 0; j < 6; ++j)
				(*covariance)[cam][6 * i + j] = C(cols.camRef[cam] + i, cols.camRef[cam] + j);
	return {};
}

} // namespace calibd
