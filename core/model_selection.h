#pragma once

#include <array>
#include <atomic>
#include <map>
#include <optional>
#include <vector>

#include "calibrator.h"
#include "cross_validation.h"

namespace calibd {

struct ModelSelectionOptions {
	// The models tried, fewest parameters first (the order a tie goes by).
	std::vector<LensKind> candidates = { LensKind::Fisheye, LensKind::OpenCv5, LensKind::OpenCv8 };
	// Models OpenCV and ROS cannot load (ds, eucm), tried after the
	// candidates when the lens is wide: the fisheye among them scored within
	// clearlyWorseTolerances of the best. One is chosen only when no
	// candidate comes within the tolerance of the best: where a model the
	// consumers load fits as well, it is kept, whatever its parameter count.
	std::vector<LensKind> wideCandidates = { LensKind::DoubleSphere, LensKind::Eucm };
	// "Not clearly worse": a held-out RMS within this many standard errors of
	// the best's. An RMS over M residuals has a relative standard error of
	// about 1 / sqrt(2 M) (M = 2 per held-out corner): 1.4 % for 24 views of
	// 54 corners, so two of them tell a lens error of a third of the corner
	// noise from none.
	double standardErrors = 2.0;
	// Fewest views in each half of the even/odd rule; below twice that, the
	// leave-one-out rule scores each view under a fit of the others, from
	// this many views on (and one more than the calibrator's minimum).
	int minViewsPerHalf = 4;
	int minViewsLeaveOneOut = 4;
	// With a memory, a candidate that stood no chance at the last selection
	// keeps that score (its views say so) and is fitted again only at every
	// other selection: one clearly worse than the best (beyond this many
	// tolerances), or one with more parameters than the model chosen and not
	// better than it by half a tolerance. A few more views do not turn either
	// into the choice, and their fits cost as much as the others'.
	bool carryOver = true;
	double clearlyWorseTolerances = 3.0;
	// The field past which a model OpenCV and ROS load is no longer
	// preferred, degrees off the axis: cv::fisheye undistorts to a pinhole
	// (x/z, y/z), which has no point for a ray at 90 degrees or beyond (it
	// folds back onto the rays in front). When the views' corners reach past
	// it (under the fisheye candidate's fits), ds and eucm are tried and the
	// lowest held-out RMS wins.
	double pinholeFieldDeg = 90.0;
};

// What one selection leaves for the next: each candidate's fit on each half,
// which the next selection's fits start from (warm starts, as the calibrator's
// re-solves; a start that fails falls back to the candidate's cold start). The
// halves are the views by the parity of their place, so views added since keep
// the halves' earlier members. Whoever runs the selections owns it; no lock.
struct ModelSelectionMemory {
	std::map<LensKind, std::array<std::optional<Calibration>, 2>> fits;
	// The held-out poses of each candidate's fit on each half (the other
	// half's views), which the next scoring's pose fits start from.
	std::map<LensKind, std::array<HeldOutPoses, 2>> heldOut;
	// Leave-one-out: each candidate's fit on all the views, which the next
	// one's fit on all the views starts from.
	std::map<LensKind, std::optional<Calibration>> allViews;
	// The last selection that ran: its candidates as scored (or carried over),
	// its choice and tolerance, and the field its views reached (degrees off
	// the axis, see ModelSelectionOptions::pinholeFieldDeg).
	ModelSelection last;
	double lastFieldDeg = 0.0;
};

// `model: auto`: fits each candidate on the even views and scores the odd
// ones (their poses re-solved under the fitted intrinsics, heldOutRms()) and
// back, pooling the two folds; keeps the candidate with the fewest parameters
// whose held-out RMS is within `tolerance` of the best. With fewer views than
// two halves need, leave-one-out: each view scored under the candidate's fit
// on the others (each fit started from its fit on all the views), pooled over
// the views. `rule` says which. The base options' lens is ignored. ran =
// false (and the reason) when there are too few views or no candidate could
// be scored; cancel stops between solves. With `memory` the fits start from
// the last selection's and are kept for the next.
ModelSelection selectLensModel(const CalibratorOptions &base, const PatternSpec &pattern, cv::Size imageSize,
			       const std::vector<ViewObservation> &views, const std::atomic<bool> *cancel = nullptr,
			       const ModelSelectionOptions &options = {}, ModelSelectionMemory *memory = nullptr);

// The fewest views selectLensModel() works with (by leave-one-out), and the
// fewest it halves (the even/odd rule).
int modelSelectionMinViews(const CalibratorOptions &base, const ModelSelectionOptions &options = {});
int evenOddMinViews(const CalibratorOptions &base, const ModelSelectionOptions &options = {});

// For views the model `base.lens` fits badly (`rms` above `maxRms`, or its
// solve failed: rms < 0): the model selectLensModel() chooses among the
// others and `base.lens`, when it is another one and its fit of all the
// views is under `maxRms` (0: any) and better than `rms`. Costs a selection
// and one fit; for a result that is bad, not for every solve.
std::optional<ModelSuggestion> suggestLensModel(const CalibratorOptions &base, const PatternSpec &pattern,
						cv::Size imageSize, const std::vector<ViewObservation> &views,
						double rms, double maxRms, const std::atomic<bool> *cancel = nullptr);

} // namespace calibd
