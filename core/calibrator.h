#pragma once

#include <atomic>
#include <optional>
#include <string>
#include <vector>

#include "calibration.h"

namespace calibd {

struct CalibratorOptions {
	// The lens model fitted (lens_model.h). The fisheye starts from the
	// equidistant lens on Zhang's K; fixK3 and fixTangential apply to the
	// OpenCV kinds only.
	LensKind lens = LensKind::OpenCv5;
	// Keep the skew fixed at 0 (OpenCV and ROS do; their YAML has no skew).
	bool fixSkew = true;
	// Keep k3 at 0; useful with few or central views where k2/k3 trade off.
	bool fixK3 = false;
	// Keep the tangential terms p1 p2 at 0.
	bool fixTangential = false;
	// Ceres iteration limit for one solve.
	int maxIterations = 100;
	// Ceres threads. 1 keeps results bit-reproducible.
	int numThreads = 1;
	// Compute the covariance / standard deviations (costs a few ms).
	bool computeCovariance = true;
	// Relative change of the cost at which a solve stops; 0 = the solver's own
	// (calibrator_refine.cpp: 1e-11, 1e-8 for a warm rational re-solve). Model
	// selection's fits, which only score held-out views, stop at 1e-7.
	double functionTolerance = 0.0;
	// Outlier pass: after a solve, corners whose residual norm exceeds
	// max(outlierSigma * sigma, outlierMinPx) are dropped and the problem is
	// solved again (up to three rounds), where sigma is the corner noise
	// estimated from the median absolute residual (1.4826 MAD, which gross
	// errors do not inflate as they do the RMS). A view whose median corner
	// residual is beyond that threshold, or that keeps fewer than 6 corners,
	// is dropped as a whole. With clean corners nothing is dropped and the
	// result is the plain least-squares one. 0 disables the pass.
	double outlierSigma = 5.0;
	// Floor of the outlier threshold, px: residuals below it are never
	// outliers (sub-pixel model error near the image edges is not a gross one).
	double outlierMinPx = 1.0;
	// Minimum number of views for a calibration.
	int minViews = 3;

	bool isValid(std::string *error) const;
};

// Why a calibration could not be made.
struct CalibrationError {
	enum class Code { None, BadInput, TooFewViews, Degenerate, SolveFailed, Cancelled };
	Code code = Code::None;
	std::string message;
};
const char *calibrationErrorCodeName(CalibrationError::Code c);

// Zhang's closed form + Ceres refinement of the seed's eq. 10.
class Calibrator {
public:
	explicit Calibrator(CalibratorOptions options = {});

	// Full solve: closed-form start from homographies, then refinement. When
	// warmStart is given (a previous result of the same camera and pattern), the
	// refinement starts from its intrinsics and poses (views it did not have get
	// their pose from their homography) instead of the closed form.
	// `cancel`, when set to true by another thread, makes the solve stop early
	// and return Code::Cancelled.
	std::optional<Calibration> calibrate(const PatternSpec &pattern, cv::Size imageSize,
					     const std::vector<ViewObservation> &views,
					     CalibrationError *error,
					     const Calibration *warmStart = nullptr,
					     const std::atomic<bool> *cancel = nullptr) const;

	const CalibratorOptions &options() const { return options_; }

private:
	CalibratorOptions options_;
};

} // namespace calibd
