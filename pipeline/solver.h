#pragma once

// The solver: the thread that takes jobs from the SolveScheduler, solves on a
// snapshot of the views (model: auto choosing the lens model at full solves),
// publishes the calibration and its assessment, and writes the state directory's
// calibration and, when done, the output. What only this thread touches lives
// here; the parts it shares are in PipelineParts.
#include <memory>
#include <optional>
#include <vector>

#include "calibrator.h"
#include "component_log.h"
#include "model_selection.h"
#include "pipeline_parts.h"

namespace calibd {

class Solver {
public:
	explicit Solver(PipelineParts parts);
	Solver(const Solver &) = delete;
	Solver &operator=(const Solver &) = delete;

	// The thread's loop, until the scheduler is stopped.
	void run();

private:
	SolveScheduler::Outcome solve(const std::vector<View> &views, const Calibration *warm);
	// model: auto — the candidates fitted anew on a full solve (or until there
	// is a choice).
	void updateModelSelection(const std::vector<ViewObservation> &obs, cv::Size size, bool full);
	std::optional<ModelSuggestion> modelSuggestion(const std::vector<ViewObservation> &obs, cv::Size size, double rms,
						       bool full);
	void fillProvenance(Calibration &c, size_t viewCount) const;
	void onNewCalibration(const std::shared_ptr<const Calibration> &published);
	void assess(const Calibration &c, const std::vector<View> &kept, const ModelSuggestion *better);
	void onDone(const Assessment &a);

	PipelineParts p_;
	const logs::CameraLog logger_; // the pipeline's log, for this camera
	Calibrator calibrator_;
	ModelSelection selection_;             // model: auto's last choice
	ModelSelectionMemory selectionMemory_; // its fits, where the next starts
	std::optional<ModelSuggestion> suggestion_; // a model that fits, from the last bad full solve
};

} // namespace calibd
