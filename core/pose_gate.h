#pragma once

#include <array>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include "calibration.h"
#include "coverage.h"
#include "detection.h"
#include "hold_average.h"
#include "pattern.h"
#include "uncertainty.h"
#include "view.h"
#include "view_quality.h"

namespace calibd {

struct GateOptions {
	enum class Mode {
		None,        // accept every detected view (fully inside the image)
		Information, // accept on coverage novelty, then on information gain
	};
	Mode mode = Mode::Information;

	// Stillness, sharpness, duplicate and border checks (Information mode).
	QualityOptions quality;

	// ChArUco and AprilGrid: the fewest corners a partial view must hold, not all on one
	// line of the board (fewer, or collinear ones, are refused as Partial).
	// Clipped to the board's corner count; at least 6.
	int minCharucoCorners = 12;

	// Which scalar the gain is the relative drop of: the worst or the mean
	// 1-sigma projection uncertainty over the gate's image grid, or Either,
	// the larger of the two drops (a view that helps the bulk of the image
	// counts as much as one that helps its worst part). Worst alone follows
	// the stopping rule but turns down views that make the centre better.
	enum class Metric { Worst, Mean, Either };
	Metric metric = Metric::Either;
	// Accept a view when it lowers the metric by at least this fraction
	// (0.01: 1 %). Lower it to keep more views, raise it for fewer.
	double minGain = 0.01;
	// On a video stream, also require at least this fraction of the gain of
	// the best view one could ask for now (the guidance's 45 hypothetical
	// views, tilted by hypothesisTiltDeg): early on, when a good view halves
	// the uncertainty, a view that takes 5 % off is not kept; late, when
	// the best takes 5 % off, 1 % is. A stream offers many candidates, so the
	// gate can wait for the good ones (and the guidance says where they
	// are); a directory of stills is a deliberate set (see minGainStill).
	// 0 disables it.
	double minGainOfBest = 0.35;
	// For stills, the gain a view needs instead of minGain: a directory of
	// stills was chosen image by image, so each sharp, distinct one that
	// adds anything measurable is used.
	double minGainStill = 0.002;
	double hypothesisTiltDeg = 40.0;
	// Below this many kept views, or without a usable calibration, views are
	// accepted on coverage novelty instead of gain.
	int minViewsForGain = 4;
	// Grid the gain is evaluated on (see gridPixel()).
	int gainGridCols = 16;
	int gainGridRows = 12;

	// On a video stream, the still frames that follow an accepted view are
	// averaged into it (its corners' noise falls as 1/sqrt(frames)); applied
	// by the caller (the pipeline), see HoldAverager.
	HoldAverageOptions average;

	// Coverage novelty (before there is an estimate): a view is novel when its
	// corners reach at least minNewCells cells of the coverage grid that no
	// kept view reached, or when its tilt falls in a tilt bin (tiltBinDeg wide,
	// about each board axis) or its size in a size bin no kept view has.
	CoverageOptions coverage;
	int minNewCells = 3;
	// Accept, whatever its gain, a view whose corners reach a corner cell of
	// the coverage grid that no kept view reaches: the stop rule asks for all
	// four (StopOptions::requireImageCorners), and a view there can add little
	// to the worst uncertainty when that lies in another corner.
	bool acceptMissingImageCorners = true;
	double tiltBinDeg = 25.0;
	// Bins of ROS's size parameter (sqrt of the board's area over the image's).
	double sizeBin = 0.15;

	bool isValid(std::string *error) const;
};

// The fixed vocabulary of gate decisions (counted by the pipeline).
enum class GateReason {
	All,       // accepted: mode None
	Coverage,  // accepted: new coverage before there is an estimate, or an image corner no view reached
	Gain,      // accepted: lowers the projection uncertainty enough
	Forced,    // accepted: the operator asked (capture)
	NoBoard,   // rejected: no board in the frame
	Timeout,   // rejected: the detector ran out of time
	Partial,   // rejected: the board is not fully inside the image
	Moving,    // rejected: the board moved since the previous frame (video), or stillness unknown
	Blurry,    // rejected: not sharp enough
	Duplicate, // rejected: nearly the same as a kept view
	LowGain,   // rejected: adds too little (no novelty / too small a gain)
	OffGrid,   // rejected: a corner stays off the grid its neighbours predict
	// Decided by the pipeline, not by PoseGate::decide(), and counted with the rest:
	Done,      // not gated: the stop rule is met (a one-shot run takes no more views)
	Averaged,  // a still frame of a held board, averaged into the view just kept
};
constexpr int kGateReasonCount = 14;
const char *gateReasonName(GateReason r);
// All names, in enum order: "all", "coverage", "gain", "forced", "no_board",
// "timeout", "partial", "moving", "blurry", "duplicate", "low_gain", "off_grid",
// "done", "averaged".
const std::array<const char *, kGateReasonCount> &gateReasonNames();
bool gateReasonAccepts(GateReason r);
// Why a detection that found no board is rejected (NoBoard, Timeout, Partial or OffGrid).
GateReason gateReasonForFailure(Detection::Failure f);

// The decision for one detection. `reason` is one of a fixed vocabulary so it
// can be counted: accepted: "all", "coverage", "gain", "forced";
// rejected: "no_board", "timeout", "partial", "moving", "blurry", "duplicate", "low_gain",
// "off_grid".
struct GateDecision {
	bool accept = false;
	std::string reason;       // gateReasonName(code)
	double gain = 0.0;        // relative drop of the metric, where computed
	GateReason code = GateReason::NoBoard;
	std::string detail;       // for logs: the measured value behind the decision
	// The pose the gate estimated for the view (under the current model, or a
	// nominal one before there is an estimate), where it computed one.
	std::optional<RtCamBoard> pose;
};

// Decides which detections become views: a decision depends only on the
// arguments and the options, and evaluate() has no I/O and no threads of its
// own. What a candidate is weighed against is cached (under a mutex, so that
// several threads may evaluate at once), keyed by copies of the values it was
// computed from, compared by value: never by an address, which a later
// calibration or view list could reuse.
class PoseGate {
public:
	PoseGate(const PatternSpec &pattern, GateOptions options);

	// `previous` is the detection of the frame before this one when the source
	// is a video (for the stillness check), nullptr otherwise. `current` is the
	// latest calibration, if any. `force` accepts the next good detection
	// regardless of gain (the operator's `capture`).
	GateDecision evaluate(const Detection &det, const Detection *previous,
			      const std::vector<View> &kept, const Calibration *current, bool force) const;

	const GateOptions &options() const { return options_; }

private:
	GateDecision decide(GateReason code, double gain, std::string detail) const;
	GateDecision novelty(const Detection &det, const std::vector<View> &kept) const;
	// The name ("top-right", ...) of an image corner cell the view reaches and
	// no kept view does; empty when there is none.
	std::string missingImageCornerReached(const Detection &det, const std::vector<View> &kept) const;
	std::optional<GateDecision> information(const Detection &det, const std::vector<View> &kept,
						const Calibration &current, bool stream) const;

	// What a candidate is weighed against: it changes only with the
	// calibration and the kept views, so it is computed once for them, not for
	// every frame. It keeps the calibration and the views it was computed from.
	struct Baseline {
		Calibration calib;
		std::vector<View> kept;
		bool valid = false;
		IntrinsicMask mask{};
		IntrinsicMatrix info;  // the information now (noise divided out)
		std::optional<ProjectionGrid> grid;
		double worstNow = 0.0, meanNow = 0.0;
		double bestGain = -1.0; // of the best hypothetical view; -1 when not asked for
	};
	std::shared_ptr<const Baseline> baseline(const Calibration &current, const std::vector<View> &kept) const;
	// The gain of the best hypothetical view under `current` that is no
	// duplicate of a kept view (the guidance does not ask for those).
	double bestHypothesisGain(const Calibration &current, const std::vector<View> &kept, const Baseline &b) const;
	// The image corners no kept view of this image size reaches, cached.
	std::vector<std::string> missingImageCorners(const std::vector<View> &kept, cv::Size imageSize) const;

	PatternSpec pattern_;
	GateOptions options_;
	std::vector<cv::Point3d> board_;
	// The board points of a view's corners: board_ for a whole view, else
	// the subset, stored in *subset.
	const std::vector<cv::Point3d> &boardFor(const std::vector<int> &ids, std::vector<cv::Point3d> *subset) const;
	// Why a detection's corners cannot make a view (empty: they can).
	std::string partialReason(const Detection &det) const;

	mutable std::mutex cacheMutex_;
	mutable std::shared_ptr<const Baseline> baseline_;
	// missingImageCorners()'s last answer, and the views and image size it was for.
	mutable bool haveMissing_ = false;
	mutable std::vector<View> missingKept_;
	mutable cv::Size missingSize_;
	mutable std::vector<std::string> missing_;
};

// A plausible camera for an image size when there is no estimate yet (focal
// length = image width, principal point at the centre, no distortion). Used
// only to bin tilts before the first calibration.
CameraModel nominalModel(cv::Size imageSize);

} // namespace calibd
