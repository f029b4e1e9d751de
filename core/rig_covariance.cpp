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

// One view's rows of the board-free columns (into A) and of its instant's board
// pose (into P), from row `row` on. Returns false when the cost cannot be evaluated.
bool viewRows(const RigCovarianceInput &in, const Columns &cols, const RigCostBlock &b, long row, Eigen::MatrixXd *A,
	      Eigen::MatrixXd *P)
{
	const int m = b.cost->num_residuals();
	const int ni = b.cost->parameter_block_sizes().at(0);
	std::vector<double> r(m), ji(static_cast<size_t>(m) * ni), jc(m * 6), jb(m * 6);
	double *jac[3] = { ji.data(), jc.data(), jb.data() };
	const double *params[3] = { in.intrinsics[b.camera].data(), in.camRef[b.camera].data(),
				    in.refBoard[b.instant].data() };
	if (!b.cost->Evaluate(params, r.data(), jac))
		return false;
	const Eigen::Map<const Rows> Ji(ji.data(), m, ni), Jc(jc.data(), m, 6), Jb(jb.data(), m, 6);
	for (int k = 0; k < m; ++k) {
		const std::vector<int> &free = in.freeIntrinsics[b.camera];
		for (size_t j = 0; j < free.size(); ++j)
			(*A)(row + k, cols.intrinsics[b.camera] + j) = Ji(k, free[j]);
		if (cols.camRef[b.camera] >= 0)
			A->block<1, 6>(row + k, cols.camRef[b.camera]) = Jc.row(k);
		P->row(row + k) = Jb.row(k);
	}
	return A->allFinite() && P->allFinite();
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
		long rows = 0;
		for (const RigCostBlock *b : views)
			rows += b->cost->num_residuals();
		if (!rows)
			continue;
		Eigen::MatrixXd A = Eigen::MatrixXd::Zero(rows, cols.count), P(rows, 6);
		long row = 0;
		for (const RigCostBlock *b : views) {
			if (!viewRows(in, cols, *b, row, &A, &P))
				return "Jacobian could not be evaluated";
			row += b->cost->num_residuals();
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
