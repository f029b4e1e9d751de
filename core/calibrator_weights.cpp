// The calibrator's weighing of corners by their measured covariances
// (calibrator_fit.h, corner_weights.h).
#include <cmath>

#include "calibrator_fit.h"
#include "corner_weights.h"

namespace calibd::calibrator_fit {

namespace {

bool anyCovariance(const Fit &fit)
{
	for (const ViewData &v : fit.views)
		if (v.covariance.size() == v.corners.size())
			for (const cv::Vec3f &c : v.covariance)
				if (positiveDefinite(c))
					return true;
	return false;
}

// The residuals' variance per axis at the fit's parameters: their sum of
// squares over the degrees of freedom; 0 when it cannot be told.
double residualVariance(const CalibratorOptions &o, const Fit &fit)
{
	double sumSq = 0.0;
	long residuals = 0;
	for (size_t i = 0; i < fit.views.size(); ++i) {
		bool ok = false;
		for (const double r : viewResiduals(*fit.costs[i], fit.intr, fit.poses[i], &ok))
			sumSq += r * r;
		if (!ok)
			return 0.0;
		residuals += 2 * static_cast<long>(fit.views[i].corners.size());
	}
	const long dof = residuals - 6 * static_cast<long>(fit.views.size()) - freeCount(o) +
			 static_cast<long>(fit.held.size());
	return dof > 0 ? sumSq / static_cast<double>(dof) : 0.0;
}

// What the fit was before the weights.
struct Unweighted {
	Intrinsics intr;
	std::vector<Pose> poses;
	std::vector<ViewData> views;
	ceres::Solver::Summary last;
};

} // namespace

Failure weighCorners(const CalibratorOptions &o, const std::atomic<bool> *cancel, Fit *fit)
{
	fit->cornerFloor = 0.0;
	if (!anyCovariance(*fit))
		return std::nullopt;
	const double floor = residualVariance(o, *fit);
	if (!(floor > 0.0) || !std::isfinite(floor))
		return std::nullopt;
	Unweighted plain{ fit->intr, fit->poses, fit->views, fit->last };
	bool any = false;
	for (ViewData &v : fit->views) {
		if (v.covariance.size() != v.corners.size())
			continue;
		for (size_t k = 0; k < v.corners.size(); ++k) {
			const CornerWhitening w = cornerWhitening(v.covariance[k], floor);
			v.corners[k].wuu = w.uu;
			v.corners[k].wuv = w.uv;
			v.corners[k].wvv = w.vv;
			any = any || v.corners[k].weighted();
		}
	}
	if (!any)
		return std::nullopt;
	if (auto f = refineFit(o, cancel, fit, fit->held); f && f->code == Code::Cancelled)
		return f;
	if (fit->last.termination_type == ceres::CONVERGENCE && finite(fit->intr.data(), fit->intr.size())) {
		fit->cornerFloor = floor;
		return std::nullopt;
	}
	// The weighted solve did not converge where the unweighted one did (a
	// flat valley of the rational model's coefficients): the unweighted fit.
	fit->intr = plain.intr;
	fit->poses = plain.poses;
	fit->views = std::move(plain.views);
	fit->last = plain.last;
	fit->costs.clear();
	for (const ViewData &v : fit->views)
		fit->costs.push_back(ReprojectionCost::create(v.corners, o.lens));
	return std::nullopt;
}

} // namespace calibd::calibrator_fit
