// The calibrator's outlier pass: corners and views beyond a robust threshold
// of the residuals are left out and the rest solved again.
#include <algorithm>
#include <cmath>

#include "calibrator_fit.h"

namespace calibd::calibrator_fit {

namespace {

double median(std::vector<double> v)
{
	if (v.empty())
		return 0.0;
	const auto mid = v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2);
	std::nth_element(v.begin(), mid, v.end());
	return *mid;
}

// The residual norm of each corner of `views`, per view, and the corner noise
// estimated from the median absolute residual: sigma = 1.4826 MAD of the x
// and y residuals (their median is 0 at the optimum), which a few gross errors
// barely move.
struct Residuals {
	std::vector<std::vector<double>> norms;
	double sigma = 0.0;
};

Failure residualsOf(const std::vector<std::unique_ptr<ceres::CostFunction>> &costs, const Intrinsics &intr,
		    const std::vector<Pose> &poses, Residuals *out)
{
	std::vector<double> absolute;
	out->norms.assign(costs.size(), {});
	for (size_t i = 0; i < costs.size(); ++i) {
		bool ok = false;
		const std::vector<double> r = viewResiduals(*costs[i], intr, poses[i], &ok);
		if (!ok)
			return failure(Code::SolveFailed, "non-finite residuals after the solve");
		for (size_t k = 0; 2 * k + 1 < r.size(); ++k) {
			out->norms[i].push_back(std::sqrt(r[2 * k] * r[2 * k] + r[2 * k + 1] * r[2 * k + 1]));
			absolute.push_back(std::abs(r[2 * k]));
			absolute.push_back(std::abs(r[2 * k + 1]));
		}
	}
	out->sigma = 1.4826 * median(std::move(absolute));
	return std::nullopt;
}

// A view whose median corner is beyond the threshold may be a good view whose
// pose a few gross corners pulled off (a misread marker's corners where other
// ids belong). Its pose is estimated again from its corners (robustPose, under
// the current intrinsics), and it is judged at that pose when its median
// corner is within the threshold there.
void reposePulledViews(const Fit &fit, const std::vector<ViewData> &views,
		       const std::vector<std::unique_ptr<ceres::CostFunction>> &costs, double threshold,
		       std::vector<Pose> *poses, Residuals *res)
{
	CameraModel model;
	model.kind = fit.kind;
	model.params = fit.intr;
	model.imageSize = fit.imageSize;
	for (size_t i = 0; i < views.size(); ++i) {
		if (!(median(res->norms[i]) > threshold))
			continue;
		const auto pose = robustPose(model, views[i]);
		if (!pose)
			continue;
		bool ok = false;
		const std::vector<double> r = viewResiduals(*costs[i], fit.intr, *pose, &ok);
		std::vector<double> norms;
		for (size_t k = 0; 2 * k + 1 < r.size(); ++k)
			norms.push_back(std::hypot(r[2 * k], r[2 * k + 1]));
		if (ok && median(norms) <= threshold) {
			(*poses)[i] = *pose;
			res->norms[i] = std::move(norms);
		}
	}
}

// What to leave out of the fit: the corners of `all` beyond `threshold`, and
// whole views whose median corner is beyond it or that keep too few corners.
Dropped selectOutliers(const std::vector<ViewData> &all, const Residuals &res, double threshold)
{
	Dropped d(all.size());
	d.thresholdPx = threshold;
	for (size_t i = 0; i < all.size(); ++i) {
		const std::vector<double> &norm = res.norms[i];
		for (size_t c = 0; c < norm.size(); ++c)
			if (!(norm[c] <= threshold))
				d.corners[i].push_back(all[i].cornerIds[c]);
		const size_t minKept = std::min(kMinCornersPerView, norm.size()); // boards of 4-5 corners
		d.whole[i] = median(norm) > threshold || norm.size() - d.corners[i].size() < minKept;
		if (d.whole[i])
			d.corners[i].clear();
	}
	return d;
}

bool sameSelection(const Dropped &a, const Dropped &b)
{
	return a.corners == b.corners && a.whole == b.whole;
}

// Puts into the fit the views and corners of `all` that `d` keeps, with their
// poses; returns the position in `all` of each view put in.
std::vector<size_t> applySelection(const std::vector<ViewData> &all, const std::vector<Pose> &allPoses,
				   const Dropped &d, Fit *fit)
{
	std::vector<size_t> positions;
	fit->views.clear();
	fit->poses.clear();
	for (size_t i = 0; i < all.size(); ++i) {
		if (d.whole[i])
			continue;
		ViewData v{ all[i].name, all[i].index, {}, {}, {} };
		const bool covariance = all[i].covariance.size() == all[i].corners.size();
		size_t next = 0; // d.corners[i] is ascending, like cornerIds
		for (size_t c = 0; c < all[i].corners.size(); ++c) {
			if (next < d.corners[i].size() && d.corners[i][next] == all[i].cornerIds[c]) {
				++next;
				continue;
			}
			v.corners.push_back(all[i].corners[c]);
			v.cornerIds.push_back(all[i].cornerIds[c]);
			if (covariance)
				v.covariance.push_back(all[i].covariance[c]);
		}
		fit->views.push_back(std::move(v));
		fit->poses.push_back(allPoses[i]);
		positions.push_back(i);
	}
	return positions;
}

// A selection over the views of `all` as the caller's views number them.
void toCallerIndices(const std::vector<ViewData> &all, const Dropped &d, Dropped *out)
{
	for (size_t i = 0; i < all.size(); ++i) {
		out->corners[all[i].index] = d.corners[i];
		out->whole[all[i].index] = d.whole[i];
	}
	out->thresholdPx = d.thresholdPx;
}

} // namespace

// The outlier pass, on a fit of every corner of every view. Each round judges
// every corner (those left out before included) at the current solution, so a
// good corner that a gross error next to it had pulled off comes back once the
// error is out; the round's selection is solved again, until it no longer
// changes (at most four rounds). *dropped gets the last selection.
Failure outlierPass(const CalibratorOptions &o, const std::atomic<bool> *cancel, Fit *fit, Dropped *dropped)
{
	// Every corner of every view of the fit, with its cost functions: the
	// fit's own until something is dropped (clean data costs one residual
	// evaluation). Selections are by position in it.
	std::vector<ViewData> all;
	std::vector<std::unique_ptr<ceres::CostFunction>> allCosts;
	std::vector<Pose> allPoses = fit->poses;
	Dropped current(fit->views.size());
	constexpr int kMaxRounds = 4;
	for (int round = 0; round < kMaxRounds; ++round) {
		const bool whole = all.empty(); // the fit still holds every corner
		Residuals res;
		if (auto f = residualsOf(whole ? fit->costs : allCosts, fit->intr, allPoses, &res))
			return f;
		const std::vector<ViewData> &views = whole ? fit->views : all;
		const double threshold = std::max(o.outlierSigma * res.sigma, o.outlierMinPx);
		reposePulledViews(*fit, views, whole ? fit->costs : allCosts, threshold, &allPoses, &res);
		Dropped next = selectOutliers(views, res, threshold);
		const bool unchanged = sameSelection(next, current);
		current = std::move(next);
		toCallerIndices(views, current, dropped);
		if (unchanged)
			return std::nullopt;
		if (whole) {
			all = std::move(fit->views);
			allCosts = std::move(fit->costs);
		}
		const std::vector<size_t> positions = applySelection(all, allPoses, current, fit);
		if (static_cast<int>(fit->views.size()) < minViewCount(o))
			return failure(Code::Degenerate, "degenerate: the outlier pass left " +
								 std::to_string(fit->views.size()) + " views");
		if (auto f = refineFit(o, cancel, fit))
			return f;
		for (size_t j = 0; j < fit->views.size(); ++j)
			allPoses[positions[j]] = fit->poses[j];
	}
	return std::nullopt;
}

} // namespace calibd::calibrator_fit
