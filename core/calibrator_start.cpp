// The calibrator's starts: from a previous calibration (warm) or from Zhang's
// closed form and the kind's candidate starts (cold).
#include <algorithm>
#include <cmath>
#include <limits>
#include <unordered_map>

#include "calibrator_fit.h"
#include "homography.h"
#include "uncertainty.h"
#include "zhang.h"

namespace calibd::calibrator_fit {

namespace {

// Pose of a view from its homography to normalized coordinates, undistorting
// the corners with a known model (warm start).
std::optional<Pose> poseWithModel(const CameraModel &model, const ViewData &v, double validRadius = -1.0)
{
	if (validRadius < 0.0)
		validRadius = model.validRadius();
	std::vector<cv::Point2d> board, norm;
	for (const Corner &c : v.corners) {
		cv::Point2d xy;
		if (!model.undistort({ c.u, c.v }, &xy, validRadius))
			continue;
		board.emplace_back(c.X, c.Y);
		norm.push_back(xy);
	}
	auto H = estimateHomography(board, norm);
	if (!H)
		return std::nullopt;
	const Pose pose = toPose(poseFromHomography(cv::Matx33d::eye(), *H));
	if (!inFront(pose, v.corners))
		return std::nullopt;
	return pose;
}

} // namespace

// Starts from a previous result of this camera and pattern: its intrinsics,
// its poses of the views it had, the others' poses from their homographies
// under its model. False (a cold start is needed) when that is not possible.
bool startFromPrevious(const Calibration &prev, const CalibratorOptions &o, const PatternSpec &pattern,
		       cv::Size imageSize, Fit *fit)
{
	CameraModel m = prev.model;
	if (m.kind != o.lens || !finite(m.params.data(), m.params.size()) || !(m.fx() > 0.0) || !(m.fy() > 0.0) ||
	    prev.pattern.cols != pattern.cols || prev.pattern.rows != pattern.rows ||
	    prev.pattern.squareSize != pattern.squareSize || m.imageSize != imageSize)
		return false;
	for (int f : fixedIndices(o))
		m.params[f] = 0.0;
	fit->intr = m.params;
	std::unordered_map<std::string, size_t> previous;
	for (size_t i = 0; i < prev.viewNames.size() && i < prev.poses.size(); ++i)
		previous.emplace(prev.viewNames[i], i);
	fit->poses.assign(fit->views.size(), {});
	for (size_t i = 0; i < fit->views.size(); ++i) {
		const ViewData &v = fit->views[i];
		auto it = v.name.empty() ? previous.end() : previous.find(v.name);
		if (it != previous.end()) {
			const Pose p = toPose(prev.poses[it->second]);
			if (poseUsable(o.lens, p, v.corners)) {
				fit->poses[i] = p;
				continue;
			}
		}
		auto p = poseWithModel(m, v);
		if (!p)
			p = robustPose(m, v);
		if (!p)
			return false;
		fit->poses[i] = *p;
	}
	return true;
}

// The pose by estimatePoseRobust(), when it puts the whole board in front of the camera.
std::optional<Pose> robustPose(const CameraModel &model, const ViewData &v)
{
	std::vector<cv::Point3d> board;
	std::vector<cv::Point2f> corners;
	for (const Corner &c : v.corners) {
		board.emplace_back(c.X, c.Y, 0.0);
		corners.emplace_back(static_cast<float>(c.u), static_cast<float>(c.v));
	}
	const auto p = estimatePoseRobust(model, board, corners);
	if (!p || !inFront(toPose(*p), v.corners))
		return std::nullopt;
	return toPose(*p);
}

namespace {

// Sum of squared residuals of the views at (intr, poses). A view not posed, or
// one whose residuals cannot be evaluated, counts as though each of its corners
// were `penalty` px^2 off: no start is refused for one view it cannot pose.
double sumOfSquares(LensKind kind, const std::vector<ViewData> &views, const Intrinsics &intr,
		    const std::vector<Pose> &poses, const std::vector<bool> &posed, double penalty)
{
	double sum = 0.0;
	for (size_t i = 0; i < views.size(); ++i) {
		const double unposed = penalty * static_cast<double>(views[i].corners.size());
		if (!posed[i]) {
			sum += unposed;
			continue;
		}
		bool ok = false;
		double s = 0.0;
		const ReprojectionCost cost(views[i].corners, kind);
		for (double r : viewResiduals(cost, intr, poses[i], &ok))
			s += r * r;
		sum += ok ? s : unposed;
	}
	return sum;
}

// Each view's pose from its homography under `m` (poseWithModel); posed[i] is
// false where it has none. Returns how many it posed.
size_t posesUnder(const CameraModel &m, const std::vector<ViewData> &views, std::vector<Pose> *poses,
		  std::vector<bool> *posed)
{
	const double validRadius = m.validRadius();
	poses->assign(views.size(), {});
	posed->assign(views.size(), false);
	size_t count = 0;
	for (size_t i = 0; i < views.size(); ++i) {
		if (const auto p = poseWithModel(m, views[i], validRadius)) {
			(*poses)[i] = *p;
			(*posed)[i] = true;
			++count;
		}
	}
	return count;
}

// The start of ds or eucm on the K of the fisheye's start `equidistant` and
// its poses: their nearest lens to it (LensModel::fromPinhole), or where
// that leaves a corner outside its valid region (126 degrees off the axis),
// alpha 0.5, valid to 180 degrees.
Intrinsics unifiedStart(LensKind kind, const CameraModel &equidistant, const std::vector<ViewData> &views,
			const std::vector<Pose> &poses, const std::vector<bool> &posed)
{
	Intrinsics intr = CameraModel::fromLens(LensModel::fromPinhole(kind, equidistant.cameraMatrix(),
								       equidistant.imageSize))
				  .params;
	if (!std::isfinite(sumOfSquares(kind, views, intr, poses, posed, INFINITY)))
		intr[kind == LensKind::DoubleSphere ? CameraModel::K2 : CameraModel::K1] = 0.5;
	return intr;
}

// Zhang's closed form is a pinhole method: on a fisheye's views its K is that
// of boards seen through r = f tan(theta), and on strongly bent boards it may
// have no solution at all. The fisheye starts instead from the equidistant
// lens r = f theta (LensModel::fromPinhole) whose poses, re-estimated under
// it from the corners within 90 degrees of the axis, reproject best: Zhang's
// K when it has one, or a focal length from a geometric sweep with the
// principal point at the image centre. So 180-degree lenses converge. ds and
// eucm start the same way, from their nearest lens to the equidistant one. The
// OpenCV kinds start the same way (a pinhole of each candidate K) when
// Zhang has no solution: few, noisy homographies (partial views of a small
// board) can leave B not positive definite. A view a candidate cannot pose
// counts as though its corners were half the image's diagonal off, and the
// views the chosen one cannot pose are set aside.
Failure startFromCandidates(const CalibratorOptions &o, cv::Size imageSize, const std::optional<cv::Matx33d> &zhang,
			    Fit *fit)
{
	// ds and eucm choose their K and poses as the fisheye does (its
	// equidistant lens is valid to 180 degrees), then start from their own lens on that K.
	const bool unified = o.lens == LensKind::DoubleSphere || o.lens == LensKind::Eucm;
	const LensKind scoredAs = unified ? LensKind::Fisheye : o.lens;
	auto startModel = [&](const cv::Matx33d &K) {
		return lensSeesBehind(o.lens) ? CameraModel::fromLens(LensModel::fromPinhole(scoredAs, K, imageSize))
					      : CameraModel::fromOpenCv(o.lens, K, {}, imageSize);
	};
	std::vector<cv::Matx33d> candidates;
	if (zhang)
		candidates.push_back(*zhang);
	const double diag = std::hypot(imageSize.width, imageSize.height);
	constexpr int kSteps = 24;
	for (int i = 0; i < kSteps; ++i) {
		const double f = diag * 0.05 * std::pow(30.0, i / (kSteps - 1.0)); // 0.05 to 1.5 diagonals
		candidates.push_back({ f, 0.0, (imageSize.width - 1) / 2.0, 0.0, f, (imageSize.height - 1) / 2.0, 0, 0, 1 });
	}
	// Candidates are scored on at most 8 views spread over the set (the sweep
	// is most of a fisheye solve's time otherwise); the chosen one poses all.
	std::vector<ViewData> sample;
	const size_t step = (fit->views.size() + 7) / 8;
	for (size_t i = 0; i < fit->views.size(); i += step)
		sample.push_back(fit->views[i]);
	const double penalty = diag * diag / 4.0;
	double best = std::numeric_limits<double>::infinity();
	std::optional<CameraModel> chosen;
	std::vector<Pose> poses;
	std::vector<bool> posed;
	for (const cv::Matx33d &K : candidates) {
		const CameraModel m = startModel(K);
		if (posesUnder(m, sample, &poses, &posed) == 0)
			continue;
		const double cost = sumOfSquares(scoredAs, sample, m.params, poses, posed, penalty);
		if (cost < best) {
			best = cost;
			chosen = m;
		}
	}
	const char *lens = lensSeesBehind(o.lens) ? "equidistant" : "pinhole";
	if (!chosen || posesUnder(*chosen, fit->views, &fit->poses, &posed) == 0)
		return failure(Code::Degenerate,
			       std::string("degenerate: no ") + lens + " start puts a board in front of the camera");
	fit->intr = unified ? unifiedStart(o.lens, *chosen, fit->views, fit->poses, posed) : chosen->params;
	for (int f : fixedIndices(o))
		fit->intr[f] = 0.0;
	return setAside(o, posed, std::string("the ") + lens + " start puts the board behind the camera", fit);
}

} // namespace

Failure setAside(const CalibratorOptions &o, const std::vector<bool> &posed, const std::string &why, Fit *fit)
{
	std::vector<ViewData> kept;
	std::vector<Pose> poses;
	std::string first;
	for (size_t i = 0; i < fit->views.size(); ++i) {
		if (posed[i]) {
			kept.push_back(std::move(fit->views[i]));
			poses.push_back(fit->poses[i]);
			continue;
		}
		if (first.empty())
			first = "view " + std::to_string(fit->views[i].index) + " (" + fit->views[i].name + ")";
		fit->aside.push_back(std::move(fit->views[i]));
	}
	std::sort(fit->aside.begin(), fit->aside.end(),
		  [](const ViewData &a, const ViewData &b) { return a.index < b.index; });
	fit->views = std::move(kept);
	fit->poses = std::move(poses);
	fit->costs.clear();
	if (static_cast<int>(fit->views.size()) >= minViewCount(o))
		return std::nullopt;
	return failure(Code::Degenerate, "degenerate: " + first + ": " + why + ", and the " +
						 std::to_string(fit->views.size()) + " views posed are too few to start from");
}

// The views set aside are posed by their homographies under the model the
// posed views give (the undistorted corners' homography, robust to corners
// with the wrong id: the closed form's homographies were bent by the
// distortion they ignore and by such corners), after one refinement on those;
// the fit's views stay in the caller's order.
Failure poseSetAside(const CalibratorOptions &o, cv::Size imageSize, const std::atomic<bool> *cancel, Fit *fit)
{
	if (fit->aside.empty())
		return std::nullopt;
	if (auto f = refineFit(o, cancel, fit))
		return f;
	CameraModel m;
	m.kind = o.lens;
	m.params = fit->intr;
	m.imageSize = imageSize;
	std::vector<std::pair<ViewData, Pose>> all;
	for (size_t i = 0; i < fit->views.size(); ++i)
		all.emplace_back(std::move(fit->views[i]), fit->poses[i]);
	std::vector<ViewData> still;
	for (ViewData &v : fit->aside) {
		const auto p = robustPose(m, v);
		if (p && poseUsable(o.lens, *p, v.corners))
			all.emplace_back(std::move(v), *p);
		else
			still.push_back(std::move(v));
	}
	std::sort(all.begin(), all.end(), [](const auto &a, const auto &b) { return a.first.index < b.first.index; });
	fit->aside = std::move(still);
	fit->views.clear();
	fit->poses.clear();
	for (auto &[v, p] : all) {
		fit->views.push_back(std::move(v));
		fit->poses.push_back(p);
	}
	fit->costs.clear();
	return std::nullopt;
}

// Zhang's closed form from the views' homographies, each pose from its own.
// On a wide lens's boards that fill the frame the homographies bend with the
// distortion they do not model, and the pose from one may put part of its
// board behind the camera: such views are set aside (poseSetAside poses them
// once the others gave the distortion). When most are, the closed form is not
// to be trusted, and the candidate starts decide.
Failure startFromClosedForm(const CalibratorOptions &o, cv::Size imageSize, Fit *fit)
{
	std::vector<cv::Matx33d> Hs;
	for (const ViewData &v : fit->views) {
		// Each view's own corners: a partial view gives its homography from its subset.
		std::vector<cv::Point2d> board, img;
		for (const Corner &c : v.corners) {
			board.emplace_back(c.X, c.Y);
			img.emplace_back(c.u, c.v);
		}
		auto H = estimateHomography(board, img);
		if (!H)
			return failure(Code::Degenerate, "degenerate: view " + std::to_string(v.index) + " (" + v.name +
								 "): no homography (corners collinear or coincident)");
		Hs.push_back(*H);
	}
	std::string zhangError;
	auto K = zhangIntrinsics(Hs, o.fixSkew, &zhangError);
	if (lensSeesBehind(o.lens))
		return startFromCandidates(o, imageSize, K, fit);
	if (!K) {
		if (startFromCandidates(o, imageSize, std::nullopt, fit))
			return failure(Code::Degenerate, zhangError);
		return std::nullopt;
	}
	fit->poses.assign(fit->views.size(), {});
	std::vector<bool> posed(fit->views.size());
	size_t count = 0;
	for (size_t i = 0; i < fit->views.size(); ++i) {
		fit->poses[i] = toPose(poseFromHomography(*K, Hs[i]));
		posed[i] = inFront(fit->poses[i], fit->views[i].corners);
		count += posed[i] ? 1 : 0;
	}
	if (2 * count < fit->views.size())
		return startFromCandidates(o, imageSize, K, fit);
	fit->intr = CameraModel::fromOpenCv(o.lens, *K, {}, imageSize).params;
	for (int f : fixedIndices(o))
		fit->intr[f] = 0.0;
	return setAside(o, posed, "closed-form pose puts the board behind the camera", fit);
}

namespace {

// Whether the principal point lies within the middle half of the image.
bool nearCentre(const Intrinsics &intr, cv::Size imageSize)
{
	return std::abs(intr[CameraModel::Cx] - (imageSize.width - 1) / 2.0) <= imageSize.width / 4.0 &&
	       std::abs(intr[CameraModel::Cy] - (imageSize.height - 1) / 2.0) <= imageSize.height / 4.0;
}

// Few homographies of a small board, seen partly through a strong lens, give
// Zhang a principal point far off the centre (a real 4x5 ChArUco set at
// 1280x720: cx 171 against 620), and the refinement from there settles in a
// minimum of 0.76 px RMS (fx 2100, cx -540) where the true one has 0.17. So
// then a second start is refined too, OpenCV's own initialisation: the
// principal point at the centre with Zhang's focal length (or the sweep's);
// the lower cost is kept. A lens's principal point near the centre is the
// common case and costs nothing more.
Failure closedFormStart(const CalibratorOptions &o, cv::Size imageSize, const std::atomic<bool> *cancel, Fit *fit)
{
	if (auto f = startFromClosedForm(o, imageSize, fit))
		return f;
	if (auto f = refineStart(o, cancel, fit))
		return f;
	if (auto f = poseSetAside(o, imageSize, cancel, fit))
		return f;
	if (lensSeesBehind(o.lens) || nearCentre(fit->intr, imageSize))
		return std::nullopt;
	const double f0 = std::sqrt(std::abs(fit->intr[CameraModel::Fx] * fit->intr[CameraModel::Fy]));
	Fit centred;
	centred.kind = fit->kind;
	centred.views = fit->views;
	centred.aside = fit->aside;
	const cv::Matx33d K(f0, 0.0, (imageSize.width - 1) / 2.0, 0.0, f0, (imageSize.height - 1) / 2.0, 0, 0, 1);
	if (startFromCandidates(o, imageSize, K, &centred) || refineStart(o, cancel, &centred) ||
	    poseSetAside(o, imageSize, cancel, &centred) || refineFit(o, cancel, &centred))
		return std::nullopt; // the closed form's start stands
	if (auto f = refineFit(o, cancel, fit))
		return f;
	// More views posed first, then the lower cost.
	if (centred.views.size() > fit->views.size() ||
	    (centred.views.size() == fit->views.size() && centred.last.final_cost < fit->last.final_cost))
		*fit = std::move(centred);
	return std::nullopt;
}

// The rational model's start: the 5-coefficient model's whole fit of the same
// views (its cold start, refinement and outlier pass) — the rational lens with
// k4 k5 k6 = 0 — and each view's pose from it (those it left out posed under
// it as poseSetAside poses them). The rational model contains that lens, so
// from there it can only reproject better. Started on its own from the closed
// form it may not: on the real wide-angle pair's right camera
// (stereo-wagh-charuco-800p), its views a few corners apart once point
// symmetry reads them, it settled at 3.40 px RMS, a board pose not
// determined, where from the 5-coefficient fit (1.09 px) it reaches 0.21 px
// (OpenCV 0.335 px on the 24 views its own solve keeps).
Failure startFromNested(const CalibratorOptions &o, cv::Size imageSize, const std::atomic<bool> *cancel, Fit *fit)
{
	CalibratorOptions nestedOptions = o;
	nestedOptions.lens = LensKind::OpenCv5;
	Fit nested;
	nested.kind = nestedOptions.lens;
	nested.imageSize = imageSize;
	nested.views = fit->views;
	Dropped dropped(fit->views.size());
	Failure f = closedFormStart(nestedOptions, imageSize, cancel, &nested);
	if (!f)
		f = refineFit(nestedOptions, cancel, &nested);
	if (!f && o.outlierSigma > 0.0)
		f = outlierPass(nestedOptions, cancel, &nested, &dropped);
	if (f)
		return f;
	CameraModel m;
	m.kind = o.lens;
	m.params = nested.intr;
	m.imageSize = imageSize;
	std::unordered_map<int, Pose> byIndex;
	for (size_t i = 0; i < nested.views.size(); ++i)
		byIndex.emplace(nested.views[i].index, nested.poses[i]);
	fit->intr = nested.intr;
	fit->poses.assign(fit->views.size(), {});
	std::vector<bool> posed(fit->views.size(), false);
	for (size_t i = 0; i < fit->views.size(); ++i) {
		const auto it = byIndex.find(fit->views[i].index);
		const auto p = it != byIndex.end() ? std::optional<Pose>(it->second) : robustPose(m, fit->views[i]);
		posed[i] = p && poseUsable(o.lens, *p, fit->views[i].corners);
		if (posed[i])
			fit->poses[i] = *p;
	}
	fit->refinements = nested.refinements;
	fit->iterations = nested.iterations;
	fit->initialCost = nested.initialCost;
	if (auto aside = setAside(o, posed, "the 5-coefficient start puts the board behind the camera", fit))
		return aside;
	return poseSetAside(o, imageSize, cancel, fit);
}

} // namespace

// A cold start: the rational model's from the 5-coefficient fit when that one
// can be made (else, and for the other kinds, from the closed form).
Failure coldStart(const CalibratorOptions &o, cv::Size imageSize, const std::atomic<bool> *cancel, Fit *fit)
{
	if (o.lens != LensKind::OpenCv8)
		return closedFormStart(o, imageSize, cancel, fit);
	Fit rational;
	rational.kind = fit->kind;
	rational.imageSize = fit->imageSize;
	rational.views = fit->views;
	const Failure f = startFromNested(o, imageSize, cancel, &rational);
	if (f && f->code == Code::Cancelled)
		return f;
	if (!f) {
		*fit = std::move(rational);
		return std::nullopt;
	}
	return closedFormStart(o, imageSize, cancel, fit);
}

} // namespace calibd::calibrator_fit
