#pragma once

#include <optional>
#include <string>
#include <vector>

#include "calibration.h"
#include "detection.h"
#include "pattern.h"
#include "view.h"

namespace calibd {

struct GateOptions {
	enum class Mode {
		None,        // accept every detected view (fully inside the image)
		Information, // accept on coverage novelty, then on information gain
	};
	Mode mode = Mode::Information;

	bool isValid(std::string *error) const;
};

// The decision for one detection. `reason` is one of a fixed vocabulary so it
// can be counted: accepted: "all", "coverage", "gain", "forced";
// rejected: "no_board", "timeout", "partial", "moving", "blurry", "duplicate", "low_gain".
struct GateDecision {
	bool accept = false;
	std::string reason;
	double gain = 0.0;
};

// Decides which detections become views. Pure: no I/O, no threads.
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
	PatternSpec pattern_;
	GateOptions options_;
};

} // namespace calibd
