#pragma once

// Whether a saved calibration still holds: new views of the board, the saved
// intrinsics held fixed, compared with what the new views say on their own.
//
//   1. Each new view is posed under the saved model (its intrinsics fixed):
//      the reprojection RMS the saved calibration gives today.
//   2. The new views are calibrated on their own, with the saved lens model.
//   3. The two models are compared over the image after the rotation the
//      board poses absorb (as the held-out check compares its halves), and
//      the difference is set against the 1-sigma the two calibrations'
//      covariances predict for it, point by point of the image grid (where
//      the boards were not, both the difference and its sigma grow). A
//      difference within movedSigma of that is one the uncertainty explains:
//      the calibration holds. One above it, and above noticeablePx, is a
//      lens or sensor that moved (a camera knocked, a refocused lens).
//
// A saved file without a covariance (a Kalibr camchain) predicts with the new
// calibration's covariance alone: the check is then stricter, and says so.
#include <optional>
#include <string>
#include <vector>

#include "calibration.h"
#include "calibrator.h"

namespace calibd {

struct CalibrationCheckOptions {
	// The difference, in its predicted sigmas, beyond which the calibration
	// moved: 3 (a difference the uncertainty explains falls within it 99 %
	// of the time, per pixel of the grid, for a Gaussian error).
	double movedSigma = 3.0;
	// A difference smaller than this is no move anyone would act on, px
	// (mean over the image): 0.1, a fifth of a good calibration's RMS.
	double noticeablePx = 0.1;
	int gridCols = 16;
	int gridRows = 12;
};

enum class CheckVerdict { Holds, Moved, Undecided };
const char *checkVerdictName(CheckVerdict v); // "holds", "moved", "undecided"

struct CalibrationCheck {
	CheckVerdict verdict = CheckVerdict::Undecided;
	std::string reason;              // one sentence, for the user
	int views = 0;                   // new views posed under the saved model
	std::vector<std::string> viewNames;
	std::vector<double> perViewRms;  // under the saved model, px (-1: no pose)
	double rmsUnderSaved = -1.0;     // all new views under the saved model, px
	double savedRms = 0.0;           // the RMS recorded with the saved calibration (0: none)
	bool freeFit = false;            // the new views calibrated on their own
	double rmsFree = 0.0;            // their own RMS, px
	double meanDiffPx = 0.0;         // saved vs the new views' own model, aligned, px
	double worstDiffPx = 0.0;
	cv::Point2d worstAt;
	bool predicted = false;          // a 1-sigma of the difference from the covariances
	bool savedCovariance = false;    // the saved file had one (else the new fit's alone)
	double predictedMeanDiffPx = 0.0;
	double predictedWorstDiffPx = 0.0;
	// The difference in its predicted sigmas: the RMS over the grid of
	// |difference| / sigma there (about 1 to 1.4 when the calibration holds).
	double sigmas = 0.0;
	Calibration fresh;               // the new views' own calibration (freeFit)
};

// Checks `saved` (its model, and its covariance when it has one) against
// `views` of `pattern`. `calibrator` fits the new views with saved's lens kind.
CalibrationCheck checkCalibration(const Calibration &saved, const Calibrator &calibrator, const PatternSpec &pattern,
				  const std::vector<ViewObservation> &views, const CalibrationCheckOptions &options = {});

// A saved calibration to check: calibd's intrinsics YAML (OpenCV or ROS
// layout) or a Kalibr camchain (its cam0; camera `camera` with cam<N>). nullopt
// with the file and what is wrong in *error.
std::optional<Calibration> readCalibrationToCheck(const std::string &path, int camera, std::string *error);

} // namespace calibd
