#include "pose_gate.h"

#include <algorithm>
#include <cmath>
#include <set>

#include "assessment.h"
#include "uncertainty.h"
#include "option_error.h"

namespace calibd {

namespace {

constexpr std::array<const char *, kGateReasonCount> kReasonNames = {
	"all", "coverage", "gain", "forced", "no_board", "timeout",
	"partial", "moving", "blurry", "duplicate", "low_gain", "off_grid",
	"done", "averaged",
};

std::string fmt(const char *what, double v)
{
	char buf[96];
	snprintf(buf, sizeof(buf), "%s %.3g", what, v);
	return buf;
}

} // namespace

const char *gateReasonName(GateReason r)
{
	const int i = static_cast<int>(r);
	return i >= 0 && i < kGateReasonCount ? kReasonNames[i] : "unknown";
}

const std::array<const char *, kGateReasonCount> &gateReasonNames()
{
	return kReasonNames;
}

bool gateReasonAccepts(GateReason r)
{
	return r == GateReason::All || r == GateReason::Coverage || r == GateReason::Gain ||
	       r == GateReason::Forced;
}

bool GateOptions::isValid(std::string *error) const
{
	auto fail = [&](const char *key, const char *why) { return optionError(error, key, why); };
	std::string why;
	if (!quality.isValid(&why) || !coverage.isValid(&why))
		return inSection(error, "gate", why);
	if (!std::isfinite(minGain) || minGain < 0.0 || minGain >= 1.0)
		return fail("gate.min_gain", "must be in [0, 1)");
	if (!std::isfinite(minGainStill) || minGainStill < 0.0 || minGainStill >= 1.0)
		return fail("gate.min_gain_still", "must be in [0, 1)");
	if (!(minGainOfBest >= 0.0 && minGainOfBest <= 1.0))
		return fail("gate.min_gain_of_best", "must be in [0, 1]");
	if (!(hypothesisTiltDeg >= 0.0 && hypothesisTiltDeg <= 70.0))
		return fail("gate.hypothesis_tilt_deg", "must be between 0 and 70 degrees");
	if (minViewsForGain < 3 || minViewsForGain > 1000)
		return fail("gate.min_views_for_gain", "must be between 3 and 1000");
	if (gainGridCols < 2 || gainGridRows < 2 || gainGridCols > 64 || gainGridRows > 64)
		return fail("gate.gain_grid", "must be between 2x2 and 64x64 points");
	if (average.maxFrames < 1 || average.maxFrames > 300)
		return fail("gate.average_frames", "must be between 1 and 300");
	if (!(average.maxDeviationPx > 0.0 && average.maxDeviationPx <= 10.0))
		return fail("gate.average_max_deviation_px", "must be in (0, 10] px");
	if (minNewCells < 1)
		return fail("gate.min_new_cells", "must be >= 1");
	if (minCharucoCorners < 6 || minCharucoCorners > 10000)
		return fail("gate.min_charuco_corners", "must be between 6 and 10000");
	if (!std::isfinite(tiltBinDeg) || tiltBinDeg < 1.0 || tiltBinDeg > 90.0)
		return fail("gate.tilt_bin_deg", "must be between 1 and 90 degrees");
	if (!std::isfinite(sizeBin) || sizeBin <= 0.0 || sizeBin > 1.0)
		return fail("gate.size_bin", "must be in (0, 1]");
	return true;
}

CameraModel nominalModel(cv::Size imageSize)
{
	CameraModel m;
	m.imageSize = imageSize;
	m.params[CameraModel::Fx] = imageSize.width;
	m.params[CameraModel::Fy] = imageSize.width;
	m.params[CameraModel::Cx] = (imageSize.width - 1) / 2.0;
	m.params[CameraModel::Cy] = (imageSize.height - 1) / 2.0;
	return m;
}

PoseGate::PoseGate(const PatternSpec &pattern, GateOptions options)
	: pattern_(pattern), options_(options), board_(pattern.boardPoints())
{
}

const std::vector<cv::Point3d> &PoseGate::boardFor(const std::vector<int> &ids, std::vector<cv::Point3d> *subset) const
{
	if (ids.empty())
		return board_;
	*subset = pattern_.boardPoints(ids);
	return *subset;
}

std::string PoseGate::partialReason(const Detection &det) const
{
	std::string why;
	if (!pattern_.validCornerIds(det.ids, det.corners.size(), &why))
		return why;
	if (det.ids.empty() || static_cast<int>(det.ids.size()) == pattern_.cornerCount())
		return {};
	if (!pattern_.hasMarkers())
		return fmt("corners", det.corners.size());
	const int needed = std::min(options_.minCharucoCorners, pattern_.cornerCount());
	if (static_cast<int>(det.ids.size()) < needed)
		return std::to_string(det.ids.size()) + " corners, a partial view needs " + std::to_string(needed);
	if (pattern_.cornersCollinear(det.ids))
		return "the corners lie on one line of the board";
	return {};
}

GateDecision PoseGate::decide(GateReason code, double gain, std::string detail) const
{
	GateDecision d;
	d.code = code;
	d.reason = gateReasonName(code);
	d.accept = gateReasonAccepts(code);
	d.gain = gain;
	d.detail = std::move(detail);
	return d;
}

GateReason gateReasonForFailure(Detection::Failure f)
{
	switch (f) {
	case Detection::Failure::Timeout:
		return GateReason::Timeout;
	case Detection::Failure::Partial:
		return GateReason::Partial;
	case Detection::Failure::OffGrid:
		return GateReason::OffGrid;
	case Detection::Failure::None:
	case Detection::Failure::NoBoard:
		break;
	}
	return GateReason::NoBoard;
}

GateDecision PoseGate::evaluate(const Detection &det, const Detection *previous, const std::vector<View> &kept,
				const Calibration *current, bool force) const
{
	if (!det.found)
		return decide(gateReasonForFailure(det.failure), 0.0, "");
	if (std::string why = partialReason(det); !why.empty())
		return decide(GateReason::Partial, 0.0, why);
	const QualityOptions &q = options_.quality;
	if (!cornersInsideImage(det.corners, det.imageSize, options_.mode == GateOptions::Mode::None ? 0.0 : q.borderPx))
		return decide(GateReason::Partial, 0.0, "corners outside the image");
	if (options_.mode == GateOptions::Mode::None)
		return decide(GateReason::All, 0.0, "");

	if (previous) {
		const double motion = cornerMotionPxPerFrame(det, *previous);
		const uint64_t gap = det.sequence > previous->sequence ? det.sequence - previous->sequence : 1;
		if (motion < 0.0)
			return decide(GateReason::Moving, 0.0,
				      gap > kMaxStillnessGapFrames
					      ? "the frame before was looked at " + std::to_string(gap) + " frames ago"
					      : "no board in the previous frame");
		if (motion > q.maxMotionPxPerFrame && gap == 1)
			return decide(GateReason::Moving, 0.0, fmt("px/frame", motion));
		if (motion > q.maxMotionPxPerFrame) {
			char buf[96];
			snprintf(buf, sizeof(buf), "%.3g px over the %llu frames since the one before was looked at", motion,
				 static_cast<unsigned long long>(gap));
			return decide(GateReason::Moving, 0.0, buf);
		}
	}
	if (q.minSharpness > 0.0 && !(det.sharpness >= q.minSharpness))
		return decide(GateReason::Blurry, 0.0, fmt("sharpness", det.sharpness));
	if (force)
		return decide(GateReason::Forced, 0.0, "");

	const int dup = findDuplicate(det.corners, det.ids, kept, q.duplicatePx);
	if (dup >= 0)
		return decide(GateReason::Duplicate, 0.0, "view " + std::to_string(kept[dup].id));

	if (options_.acceptMissingImageCorners) {
		if (const std::string corner = missingImageCornerReached(det, kept); !corner.empty())
			return decide(GateReason::Coverage, 0.0, "the first view of the " + corner + " corner of the image");
	}

	const bool estimate = current && current->summary.usable && current->model.fx() > 0.0 &&
			      current->model.imageSize == det.imageSize;
	if (estimate && static_cast<int>(kept.size()) >= options_.minViewsForGain) {
		if (auto d = information(det, kept, *current, previous != nullptr))
			return *d;
	}
	return novelty(det, kept);
}

namespace {

// Whether two calibrations give the same baseline: every value it is computed
// from (the model, the covariance, stddev and noise behind the information,
// the views and poses it is summed over when there is no covariance).
bool sameForBaseline(const Calibration &a, const Calibration &b)
{
	const auto samePose = [](const RtCamBoard &p, const RtCamBoard &q) { return p.rvec == q.rvec && p.tvec == q.tvec; };
	return a.model.kind == b.model.kind && a.model.params == b.model.params &&
	       a.model.imageSize == b.model.imageSize && a.stddev == b.stddev && a.covariance == b.covariance &&
	       a.noiseVariance == b.noiseVariance && a.rms == b.rms && a.viewNames == b.viewNames &&
	       std::equal(a.poses.begin(), a.poses.end(), b.poses.begin(), b.poses.end(), samePose);
}

// Whether two lists of kept views are the same for the gate: what it reads of them.
bool sameViews(const std::vector<View> &a, const std::vector<View> &b)
{
	const auto same = [](const View &x, const View &y) {
		return x.id == y.id && x.frameName == y.frameName && x.imageSize == y.imageSize && x.corners == y.corners &&
		       x.ids == y.ids && x.frames == y.frames && x.heldOut == y.heldOut;
	};
	return std::equal(a.begin(), a.end(), b.begin(), b.end(), same);
}

double metricGain(GateOptions::Metric metric, double worstNow, double meanNow, double worstNext, double meanNext)
{
	const double gainWorst = 1.0 - worstNext / worstNow;
	const double gainMean = 1.0 - meanNext / meanNow;
	if (metric == GateOptions::Metric::Mean)
		return gainMean;
	if (metric == GateOptions::Metric::Either)
		return std::max(gainWorst, gainMean);
	return gainWorst;
}

} // namespace

double PoseGate::bestHypothesisGain(const Calibration &current, const std::vector<View> &kept,
				    const Baseline &b) const
{
	double best = 0.0;
	const double distance = guidanceDistance(pattern_, current, 0.0);
	for (const HypothesisOutcome &o : hypothesisOutcomes(pattern_, current.model, distance,
							     options_.hypothesisTiltDeg, b.info,
							     pixelNoiseVariance(current), b.mask, *b.grid))
		if (!duplicatesKeptView(pattern_, current.model, o.view, kept, options_.quality.duplicatePx))
			best = std::max(best, metricGain(options_.metric, b.worstNow, b.meanNow, o.worstPx, o.meanPx));
	return best;
}

std::shared_ptr<const PoseGate::Baseline> PoseGate::baseline(const Calibration &current,
							    const std::vector<View> &kept) const
{
	{
		std::lock_guard lock(cacheMutex_);
		if (baseline_ && sameForBaseline(baseline_->calib, current) && sameViews(baseline_->kept, kept))
			return baseline_;
	}
	auto b = std::make_shared<Baseline>();
	b->calib = current;
	b->kept = kept;
	b->mask = freeIntrinsics(current);
	IntrinsicMatrix covNow;
	if (currentInformation(current, pattern_, kept, b->mask, &b->info) &&
	    covarianceFromInformation(b->info, b->mask, &covNow)) {
		// The gain weighs the whole grid with the rotation fitted over it (not
		// at the boards' pixels, as the reported uncertainty): a view that
		// pins down the image's far corners counts as information here.
		b->grid.emplace(current.model, options_.gainGridCols, options_.gainGridRows, true);
		b->grid->summary(covNow, &b->worstNow, &b->meanNow);
		b->valid = b->grid->validPoints() > 0 && b->worstNow > 0.0 && b->meanNow > 0.0;
	}
	if (b->valid && options_.minGainOfBest > 0.0)
		b->bestGain = bestHypothesisGain(current, kept, *b);
	std::lock_guard lock(cacheMutex_);
	baseline_ = b;
	return b;
}

std::optional<GateDecision> PoseGate::information(const Detection &det, const std::vector<View> &kept,
						  const Calibration &current, bool stream) const
{
	const std::shared_ptr<const Baseline> b = baseline(current, kept);
	if (!b->valid)
		return std::nullopt;
	std::vector<cv::Point3d> subset;
	const std::vector<cv::Point3d> &board = boardFor(det.ids, &subset);
	const auto pose = estimatePose(current.model, board, det.corners);
	if (!pose)
		return std::nullopt;
	IntrinsicMatrix infoView, covNext;
	if (!viewInformation(current.model, *pose, board, &infoView) ||
	    !covarianceFromInformation(b->info + infoView / pixelNoiseVariance(current), b->mask, &covNext))
		return std::nullopt;
	double worstNext, meanNext;
	b->grid->summary(covNext, &worstNext, &meanNext);
	if (!std::isfinite(worstNext) || !std::isfinite(meanNext))
		return std::nullopt;
	const double gain = metricGain(options_.metric, b->worstNow, b->meanNow, worstNext, meanNext);
	double threshold = stream ? options_.minGain : options_.minGainStill;
	if (stream && b->bestGain >= 0.0)
		threshold = std::max(threshold, options_.minGainOfBest * b->bestGain);

	char buf[200];
	snprintf(buf, sizeof(buf), "worst %.4f -> %.4f px, mean %.4f -> %.4f px, gain %.4f (needed %.4f)",
		 b->worstNow, worstNext, b->meanNow, meanNext, gain, threshold);
	GateDecision d = decide(gain >= threshold ? GateReason::Gain : GateReason::LowGain, gain, buf);
	d.pose = pose;
	return d;
}

std::vector<std::string> PoseGate::missingImageCorners(const std::vector<View> &kept, cv::Size imageSize) const
{
	{
		std::lock_guard lock(cacheMutex_);
		if (haveMissing_ && missingSize_ == imageSize && sameViews(missingKept_, kept))
			return missing_;
	}
	Coverage before(pattern_, imageSize, options_.coverage);
	for (const auto &v : kept)
		if (v.imageSize == imageSize)
			before.add(v.corners, nullptr, v.ids);
	std::vector<std::string> missing = before.missingImageCorners();
	std::lock_guard lock(cacheMutex_);
	haveMissing_ = true;
	missingKept_ = kept;
	missingSize_ = imageSize;
	missing_ = missing;
	return missing;
}

std::string PoseGate::missingImageCornerReached(const Detection &det, const std::vector<View> &kept) const
{
	const std::vector<std::string> missing = missingImageCorners(kept, det.imageSize);
	if (missing.empty())
		return {};
	Coverage view(pattern_, det.imageSize, options_.coverage);
	view.add(det.corners, nullptr, det.ids);
	const std::vector<std::string> notReached = view.missingImageCorners();
	for (const auto &c : missing)
		if (std::find(notReached.begin(), notReached.end(), c) == notReached.end())
			return c;
	return {};
}

GateDecision PoseGate::novelty(const Detection &det, const std::vector<View> &kept) const
{
	Coverage cov(pattern_, det.imageSize, options_.coverage);
	const CameraModel nominal = nominalModel(det.imageSize);
	auto tiltBin = [&](const RtCamBoard &p) {
		const Tilt t = boardTilt(p);
		return std::make_pair(static_cast<int>(std::lround(t.aboutX / options_.tiltBinDeg)),
				      static_cast<int>(std::lround(t.aboutY / options_.tiltBinDeg)));
	};
	auto sizeBin = [&](const std::vector<cv::Point2f> &corners, const std::vector<int> &ids) {
		const auto r = rosParams(pattern_, corners, det.imageSize, ids);
		return r ? static_cast<int>(std::floor(r->size / options_.sizeBin)) : -1;
	};

	std::set<std::pair<int, int>> tilts;
	std::set<int> sizes;
	std::vector<cv::Point3d> subset;
	for (const auto &v : kept) {
		if (v.imageSize != det.imageSize || !pattern_.validCornerIds(v.ids, v.corners.size()))
			continue;
		cov.add(v.corners, nullptr, v.ids);
		if (auto p = estimatePose(nominal, boardFor(v.ids, &subset), v.corners))
			tilts.insert(tiltBin(*p));
		sizes.insert(sizeBin(v.corners, v.ids));
	}

	const int cells = cov.newCells(det.corners);
	const auto pose = estimatePose(nominal, boardFor(det.ids, &subset), det.corners);
	const bool newTilt = pose && !tilts.count(tiltBin(*pose));
	const int size = sizeBin(det.corners, det.ids);
	const bool newSize = size >= 0 && !sizes.count(size);

	std::string detail = std::to_string(cells) + " new cells";
	if (newTilt)
		detail += ", new tilt";
	if (newSize)
		detail += ", new size";
	const bool novel = kept.empty() || cells >= options_.minNewCells || newTilt || newSize;
	GateDecision d = decide(novel ? GateReason::Coverage : GateReason::LowGain, 0.0, detail);
	d.pose = pose;
	return d;
}

} // namespace calibd
