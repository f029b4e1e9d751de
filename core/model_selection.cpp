#include "model_selection.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "cross_validation.h"

namespace calibd {

namespace {

const char *const kEvenOdd = "even_odd";
const char *const kLeaveOneOut = "leave_one_out";

std::string px(double v)
{
	char buf[32];
	std::snprintf(buf, sizeof(buf), "%.3f px", v);
	return buf;
}

// One candidate's fit on one half: from the last selection's fit of that half
// when there is one (and it gives a usable fit), else from the closed form.
std::optional<Calibration> fitHalf(const Calibrator &calibrator, const PatternSpec &pattern, cv::Size imageSize,
				   const std::vector<ViewObservation> &half, const std::atomic<bool> *cancel,
				   std::optional<Calibration> *last, CalibrationError *err)
{
	if (last && *last) {
		auto warm = calibrator.calibrate(pattern, imageSize, half, err, &**last, cancel);
		if (warm && warm->summary.usable)
			return warm;
	}
	return calibrator.calibrate(pattern, imageSize, half, err, nullptr, cancel);
}

// The widest ray off the axis among the views' corners under `model`, degrees.
double widestRayDeg(const CameraModel &model, const std::vector<ViewObservation> &views)
{
	const double rValid = model.validRadius();
	double widest = 0.0;
	for (const ViewObservation &v : views)
		for (const cv::Point2f &c : v.imagePoints) {
			cv::Vec3d ray;
			if (model.unprojectRay({ c.x, c.y }, &ray, rValid))
				widest = std::max(widest, std::acos(std::clamp(ray[2] / cv::norm(ray), -1.0, 1.0)));
		}
	return widest * 180.0 / CV_PI;
}

// A candidate's options for the selection's fits.
CalibratorOptions candidateOptions(const CalibratorOptions &base, LensKind kind)
{
	CalibratorOptions o = base;
	o.lens = kind;
	// A held-out score needs the fit, not its covariance, and not its last
	// 1e-7 of the cost: that moves a held-out RMS by 0.1 % at most (the
	// rational model, along its k1..k3 / k4..k6 valley), where the choice's
	// tolerance is a few per cent of it.
	o.computeCovariance = false;
	o.functionTolerance = 1e-7;
	return o;
}

ModelCandidate newCandidate(const CalibratorOptions &o, LensKind kind)
{
	ModelCandidate c;
	c.kind = kind;
	c.parameters = CameraModel::kDistortion + lensDistortionCount(kind) - (o.fixSkew ? 1 : 0);
	return c;
}

// Both folds of one candidate: fit on one half, score the other; *widestDeg
// the widest ray its fits give the corners they were fitted on.
ModelCandidate tryCandidate(const CalibratorOptions &base, LensKind kind, const PatternSpec &pattern,
			    cv::Size imageSize, const std::vector<ViewObservation> halves[2],
			    const std::atomic<bool> *cancel, ModelSelectionMemory *memory, double *widestDeg)
{
	const CalibratorOptions o = candidateOptions(base, kind);
	ModelCandidate c = newCandidate(o, kind);
	const Calibrator calibrator(o);
	double sum = 0.0;
	for (int h = 0; h < 2; ++h) {
		CalibrationError err;
		std::optional<Calibration> *lastFit = memory ? &memory->fits[kind][h] : nullptr;
		auto fit = fitHalf(calibrator, pattern, imageSize, halves[h], cancel, lastFit, &err);
		if (!fit || !fit->summary.usable) {
			c.error = std::string(h ? "odd" : "even") + " half: " +
				  (fit ? "not usable (" + fit->summary.termination + ")" : err.message);
			if (lastFit)
				lastFit->reset();
			return c;
		}
		const double rms =
			heldOutRms(fit->model, pattern, halves[1 - h], memory ? &memory->heldOut[kind][h] : nullptr);
		if (rms < 0.0) {
			c.error = "no pose for the held-out views";
			return c;
		}
		sum += rms * rms;
		*widestDeg = std::max(*widestDeg, widestRayDeg(fit->model, halves[h]));
		if (lastFit)
			*lastFit = std::move(fit);
	}
	c.ok = true;
	c.heldOutRms = std::sqrt(sum / 2.0);
	c.views = static_cast<int>(halves[0].size() + halves[1].size());
	return c;
}

// The pose `all` gave the view, where its held-out pose fit starts.
HeldOutPoses poseFrom(const Calibration &all, const ViewObservation &v)
{
	HeldOutPoses p;
	p.byPlace.resize(1);
	for (size_t i = 0; i < all.viewNames.size() && i < all.poses.size() && !v.imagePoints.empty(); ++i)
		if (all.viewNames[i] == v.name)
			p.byPlace[0] = HeldOutPoses::Entry{ v.imagePoints.front(), v.imagePoints.size(), all.poses[i] };
	return p;
}

// Leave-one-out for one candidate: its fit on all the views (from the last
// one's), then for each view a fit on the others started from it, and the
// view scored under that fit (its pose re-solved, from the one the fit on all
// the views gave it); the squared errors pooled over the views' corners.
// *widestDeg: the widest ray the fit on all the views gives their corners.
ModelCandidate tryLeaveOneOut(const CalibratorOptions &base, LensKind kind, const PatternSpec &pattern,
			      cv::Size imageSize, const std::vector<ViewObservation> &views,
			      const std::atomic<bool> *cancel, ModelSelectionMemory *memory, double *widestDeg)
{
	const CalibratorOptions o = candidateOptions(base, kind);
	ModelCandidate c = newCandidate(o, kind);
	const Calibrator calibrator(o);
	CalibrationError err;
	std::optional<Calibration> *lastAll = memory ? &memory->allViews[kind] : nullptr;
	const std::optional<Calibration> all = fitHalf(calibrator, pattern, imageSize, views, cancel, lastAll, &err);
	if (!all || !all->summary.usable) {
		c.error = "all views: " + (all ? "not usable (" + all->summary.termination + ")" : err.message);
		if (lastAll)
			lastAll->reset();
		return c;
	}
	*widestDeg = widestRayDeg(all->model, views);
	double sum = 0.0, corners = 0.0;
	for (size_t i = 0; i < views.size(); ++i) {
		std::vector<ViewObservation> others(views);
		others.erase(others.begin() + static_cast<std::ptrdiff_t>(i));
		std::optional<Calibration> start = all;
		const auto fit = fitHalf(calibrator, pattern, imageSize, others, cancel, &start, &err);
		if (!fit || !fit->summary.usable) {
			c.error = "without view " + views[i].name + ": " +
				  (fit ? "not usable (" + fit->summary.termination + ")" : err.message);
			return c;
		}
		HeldOutPoses pose = poseFrom(*all, views[i]);
		const double rms = heldOutRms(fit->model, pattern, { views[i] }, &pose);
		if (rms < 0.0) {
			c.error = "no pose for view " + views[i].name;
			return c;
		}
		const double n = static_cast<double>(views[i].imagePoints.size());
		sum += rms * rms * n;
		corners += n;
	}
	if (lastAll)
		*lastAll = all;
	c.ok = corners > 0.0;
	c.heldOutRms = c.ok ? std::sqrt(sum / corners) : 0.0;
	c.views = static_cast<int>(views.size());
	return c;
}

bool isWideCandidate(const ModelSelectionOptions &options, LensKind kind)
{
	return std::find(options.wideCandidates.begin(), options.wideCandidates.end(), kind) !=
	       options.wideCandidates.end();
}

// The last selection's score of `kind`, when that selection fitted it (it
// was not carried over itself) and it stood no chance there: clearly worse
// than the best, or with more parameters than the model chosen and not
// better than it by half the tolerance (to be chosen it would have to beat
// it by the whole tolerance), or a wide candidate no better than it by half
// the tolerance.
std::optional<ModelCandidate> carriedOver(const ModelSelectionOptions &options, LensKind kind,
					  const ModelSelectionMemory *memory, int views)
{
	if (!memory || !options.carryOver || !memory->last.ran || memory->last.rule != kEvenOdd)
		return std::nullopt;
	const ModelSelection &last = memory->last;
	const ModelCandidate *c = nullptr, *pick = nullptr;
	double best = INFINITY;
	for (const ModelCandidate &k : last.candidates) {
		c = k.kind == kind ? &k : c;
		pick = k.kind == last.chosen ? &k : pick;
		best = k.ok ? std::min(best, k.heldOutRms) : best;
	}
	if (!c || !pick || c == pick || !c->ok || c->views != last.views || c->views >= views)
		return std::nullopt;
	const double tolerance = last.toleranceFraction;
	const bool clearlyWorse = c->heldOutRms > best * (1.0 + options.clearlyWorseTolerances * tolerance);
	const bool noBetter = c->heldOutRms >= pick->heldOutRms * (1.0 - 0.5 * tolerance);
	const bool richerAndNoBetter = c->parameters > pick->parameters && noBetter;
	// A wide candidate is chosen over the others only by beating them by the
	// tolerance (within the pinhole's field).
	const bool wideAndNoBetter = memory->lastFieldDeg <= options.pinholeFieldDeg &&
				     isWideCandidate(options, c->kind) && !isWideCandidate(options, pick->kind) &&
				     noBetter;
	if (!clearlyWorse && !richerAndNoBetter && !wideAndNoBetter)
		return std::nullopt;
	return *c;
}

// A relative standard error's multiple: the choice's tolerance on an RMS
// over `residuals` residuals.
double toleranceOf(const ModelSelectionOptions &options, double residuals)
{
	return options.standardErrors / std::sqrt(2.0 * std::max(residuals, 1.0));
}

// Whether the wide candidates are worth their fits: the fisheye was scored
// and came within clearlyWorseTolerances of the best.
bool lensIsWide(const ModelSelectionOptions &options, double residuals, const std::vector<ModelCandidate> &scored)
{
	const ModelCandidate *fisheye = nullptr;
	double best = INFINITY;
	for (const ModelCandidate &c : scored) {
		fisheye = c.kind == LensKind::Fisheye && c.ok ? &c : fisheye;
		best = c.ok ? std::min(best, c.heldOutRms) : best;
	}
	return fisheye &&
	       fisheye->heldOutRms <= best * (1.0 + options.clearlyWorseTolerances * toleranceOf(options, residuals));
}

// Past the pinhole's field the lowest held-out RMS wins, and why.
void chooseBeyondThePinhole(const ModelCandidate &best, double tolerance, double fieldDeg, ModelSelection *s)
{
	s->chosen = best.kind;
	char num[64];
	std::snprintf(num, sizeof(num), "%.0f degrees", fieldDeg);
	s->reason = std::string(lensKindName(best.kind)) + ": the lowest held-out RMS (" + px(best.heldOutRms) +
		    "); the views reach " + num +
		    " off the axis, past the 90 a pinhole undistortion represents (OpenCV's cv::fisheye, ROS), so "
		    "no model is preferred for being loaded there and the lowest held-out error wins";
	std::string near;
	for (const ModelCandidate &c : s->candidates)
		if (c.ok && &c != &best && c.heldOutRms <= best.heldOutRms * (1.0 + tolerance))
			near += std::string(near.empty() ? "" : ", ") + lensKindName(c.kind) + " " + px(c.heldOutRms);
	if (near.empty())
		return;
	std::snprintf(num, sizeof(num), "%.1f %%", 100.0 * tolerance);
	s->reason += std::string(" (within ") + num + " of it, as close as the noise tells apart: " + near +
		     "; a held-out error already charges a model for its parameters)";
}

// The fewest-parameter candidate within tolerance of the best, and why (a
// wide candidate only when no other is within it); past the pinhole's field
// (`fieldDeg` beyond options.pinholeFieldDeg) the best. `residuals` is the
// number of held-out residuals each RMS is over.
void choose(const ModelSelectionOptions &options, double residuals, double fieldDeg, ModelSelection *s)
{
	const ModelCandidate *best = nullptr;
	for (const ModelCandidate &c : s->candidates)
		if (c.ok && (!best || c.heldOutRms < best->heldOutRms))
			best = &c;
	if (!best) {
		s->reason = "no rule chose: no candidate model could be fitted and scored by " + s->rule;
		for (const ModelCandidate &c : s->candidates)
			s->reason += std::string("; ") + lensKindName(c.kind) + ": " + c.error;
		return;
	}
	const double tolerance = toleranceOf(options, residuals);
	s->toleranceFraction = tolerance;
	s->ran = true;
	if (fieldDeg > options.pinholeFieldDeg) {
		chooseBeyondThePinhole(*best, tolerance, fieldDeg, s);
		return;
	}
	const double limit = best->heldOutRms * (1.0 + tolerance);
	const ModelCandidate *pick = best;
	for (const ModelCandidate &c : s->candidates) {
		if (!c.ok || c.heldOutRms > limit)
			continue;
		const bool wide = isWideCandidate(options, c.kind), pickWide = isWideCandidate(options, pick->kind);
		if ((pickWide && !wide) || (wide == pickWide && c.parameters < pick->parameters))
			pick = &c;
	}
	s->chosen = pick->kind;
	const std::string name = lensKindName(pick->kind);
	char pct[16];
	std::snprintf(pct, sizeof(pct), "%.1f %%", 100.0 * tolerance);
	if (pick == best)
		s->reason = name + ": the lowest held-out RMS (" + px(best->heldOutRms) +
			    "); no model with fewer parameters within " + pct + " of it";
	else if (pick->parameters >= best->parameters)
		s->reason = name + ": held-out RMS " + px(pick->heldOutRms) + ", within " + pct + " of the best (" +
			    lensKindName(best->kind) + ", " + px(best->heldOutRms) +
			    ", a model OpenCV and ROS do not load)";
	else
		s->reason = name + ": held-out RMS " + px(pick->heldOutRms) + ", within " + pct + " of the best (" +
			    lensKindName(best->kind) + ", " + px(best->heldOutRms) + ") with fewer parameters (" +
			    std::to_string(pick->parameters) + " vs " + std::to_string(best->parameters) + ")";
}

// The field the views reach, degrees off the axis: under the fisheye
// candidate's fits (the model a consumer would undistort them with), or the
// last selection's when it was carried over; without one, the widest any
// candidate's fits give.
double fieldOf(const ModelSelection &s, const std::map<LensKind, double> &widest, const ModelSelectionMemory *memory)
{
	double any = 0.0;
	for (const ModelCandidate &c : s.candidates) {
		const auto w = widest.find(c.kind);
		if (!c.ok)
			continue;
		if (c.kind == LensKind::Fisheye)
			return w != widest.end() ? w->second : memory ? memory->lastFieldDeg : 0.0;
		any = std::max(any, w != widest.end() ? w->second : 0.0);
	}
	return any;
}

} // namespace

int modelSelectionMinViews(const CalibratorOptions &base, const ModelSelectionOptions &options)
{
	return std::max({ options.minViewsLeaveOneOut, base.minViews + 1, 4 });
}

int evenOddMinViews(const CalibratorOptions &base, const ModelSelectionOptions &options)
{
	return 2 * std::max({ options.minViewsPerHalf, base.minViews, 3 });
}

ModelSelection selectLensModel(const CalibratorOptions &base, const PatternSpec &pattern, cv::Size imageSize,
			       const std::vector<ViewObservation> &views, const std::atomic<bool> *cancel,
			       const ModelSelectionOptions &options, ModelSelectionMemory *memory)
{
	ModelSelection s;
	s.views = static_cast<int>(views.size());
	const int need = modelSelectionMinViews(base, options);
	if (s.views < need) {
		s.reason = "no rule chose: leave-one-out needs at least " + std::to_string(need) + " views, has " +
			   std::to_string(s.views);
		return s;
	}
	const bool halve = s.views >= evenOddMinViews(base, options);
	s.rule = halve ? kEvenOdd : kLeaveOneOut;
	std::vector<ViewObservation> halves[2];
	double corners = 0.0; // partial views hold fewer than the pattern's
	for (size_t i = 0; i < views.size(); ++i) {
		halves[i % 2].push_back(views[i]);
		corners += static_cast<double>(views[i].imagePoints.size());
	}
	std::map<LensKind, double> widest; // of the candidates fitted here
	auto score = [&](LensKind kind) {
		if (!halve)
			s.candidates.push_back(
				tryLeaveOneOut(base, kind, pattern, imageSize, views, cancel, memory, &widest[kind]));
		else if (auto carried = carriedOver(options, kind, memory, s.views))
			s.candidates.push_back(*carried);
		else
			s.candidates.push_back(
				tryCandidate(base, kind, pattern, imageSize, halves, cancel, memory, &widest[kind]));
	};
	for (LensKind kind : options.candidates)
		if (!(cancel && cancel->load()))
			score(kind);
	const bool pastThePinhole = fieldOf(s, widest, memory) > options.pinholeFieldDeg;
	if (pastThePinhole || lensIsWide(options, 2.0 * corners, s.candidates))
		for (LensKind kind : options.wideCandidates)
			if (!(cancel && cancel->load()))
				score(kind);
	const double fieldDeg = fieldOf(s, widest, memory);
	choose(options, 2.0 * corners, fieldDeg, &s);
	if (!s.ran)
		s.rule.clear();
	if (memory && s.ran && !(cancel && cancel->load())) {
		memory->last = s;
		memory->lastFieldDeg = fieldDeg;
	}
	return s;
}

std::optional<ModelSuggestion> suggestLensModel(const CalibratorOptions &base, const PatternSpec &pattern,
						cv::Size imageSize, const std::vector<ViewObservation> &views,
						double rms, double maxRms, const std::atomic<bool> *cancel)
{
	const ModelSelection s = selectLensModel(base, pattern, imageSize, views, cancel);
	if (!s.ran || s.chosen == base.lens || (cancel && cancel->load()))
		return std::nullopt;
	CalibratorOptions o = base;
	o.lens = s.chosen;
	o.computeCovariance = false;
	CalibrationError err;
	const auto fit = Calibrator(o).calibrate(pattern, imageSize, views, &err, nullptr, cancel);
	if (!fit || !fit->summary.usable || (maxRms > 0.0 && fit->rms > maxRms) || (rms >= 0.0 && fit->rms >= rms))
		return std::nullopt;
	return ModelSuggestion{ s.chosen, fit->rms, static_cast<int>(fit->viewNames.size()) };
}

} // namespace calibd
