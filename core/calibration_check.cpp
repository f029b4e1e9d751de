#include "calibration_check.h"

#include <cmath>
#include <cstdio>
#include <fstream>
#include <sstream>

#include <yaml-cpp/yaml.h>

#include "camchain_io.h"
#include "cross_validation.h"
#include "intrinsics_io.h"
#include "uncertainty.h"

namespace calibd {

const char *checkVerdictName(CheckVerdict v)
{
	switch (v) {
	case CheckVerdict::Holds:
		return "holds";
	case CheckVerdict::Moved:
		return "moved";
	case CheckVerdict::Undecided:
		break;
	}
	return "undecided";
}

namespace {

std::string px(double v)
{
	char b[32];
	snprintf(b, sizeof(b), "%.3f px", v);
	return b;
}

// Each view, and all of them, posed under the saved model.
void underSaved(const CameraModel &model, const PatternSpec &pattern, const std::vector<ViewObservation> &views,
		CalibrationCheck *out)
{
	std::vector<ViewObservation> posed;
	for (const ViewObservation &v : views) {
		const double rms = heldOutRms(model, pattern, { v });
		out->viewNames.push_back(v.name);
		out->perViewRms.push_back(rms);
		if (rms >= 0.0)
			posed.push_back(v);
	}
	out->views = static_cast<int>(posed.size());
	out->rmsUnderSaved = posed.empty() ? -1.0 : heldOutRms(model, pattern, posed);
}

// The difference's 1-sigma from the two covariances summed (independent
// calibrations), or the new one's alone; and the difference in those sigmas,
// point by point of the grid (the RMS of |d| / sigma: about 1 to 1.4 where
// the uncertainty explains the difference, sigma being the worst direction's).
void predict(const Calibration &saved, const Calibration &fresh, const std::vector<cv::Point2d> &seen,
	     const std::vector<cv::Point2d> &px, const std::vector<cv::Point2d> &d, const CalibrationCheckOptions &o,
	     CalibrationCheck *out)
{
	IntrinsicMatrix cs, cf;
	if (!calibrationCovariance(fresh, &cf) || !(cf.trace() > 0.0))
		return;
	out->savedCovariance = calibrationCovariance(saved, &cs) && cs.trace() > 0.0;
	const ProjectionGrid grid(saved.model, o.gridCols, o.gridRows, true, seen);
	const ProjectionUncertainty u = grid.evaluate(out->savedCovariance ? IntrinsicMatrix(cs + cf) : cf);
	if (!u.valid)
		return;
	double sum = 0.0;
	int n = 0;
	size_t k = 0;
	for (int r = 0; r < o.gridRows; ++r)
		for (int c = 0; c < o.gridCols && k < px.size(); ++c) {
			if (px[k] != gridPixel(saved.model.imageSize, o.gridCols, o.gridRows, c, r))
				continue; // no ray there
			const double sigma = u.grid[r * o.gridCols + c];
			const double norm = std::hypot(d[k].x, d[k].y);
			++k;
			if (std::isfinite(sigma) && sigma > 0.0)
				sum += norm * norm / (sigma * sigma), ++n;
		}
	if (n == 0)
		return;
	out->predicted = true;
	out->predictedMeanDiffPx = u.meanPx;
	out->predictedWorstDiffPx = u.worstPx;
	out->sigmas = std::sqrt(sum / n);
}

void decide(const CalibrationCheckOptions &o, CalibrationCheck *c)
{
	const std::string diff = "the new views' own calibration differs from the saved one by " + px(c->meanDiffPx) +
				 " on average (" + px(c->worstDiffPx) + " at worst)";
	if (!c->predicted) {
		c->verdict = c->meanDiffPx > o.noticeablePx ? CheckVerdict::Moved : CheckVerdict::Holds;
		c->reason = diff + "; no covariance to weigh it by, against " + px(o.noticeablePx);
		return;
	}
	char b[160];
	snprintf(b, sizeof(b), ", %.1f sigma of what its uncertainty%s explains (1 sigma %s on average)", c->sigmas,
		 c->savedCovariance ? "" : " (the new views' alone)", px(c->predictedMeanDiffPx).c_str());
	const bool moved = c->sigmas > o.movedSigma && c->meanDiffPx > o.noticeablePx;
	c->verdict = moved ? CheckVerdict::Moved : CheckVerdict::Holds;
	c->reason = diff + b + (moved ? ": the camera has moved, or its model does not fit the lens" : ": the calibration holds");
}

} // namespace

CalibrationCheck checkCalibration(const Calibration &saved, const Calibrator &calibrator, const PatternSpec &pattern,
				  const std::vector<ViewObservation> &views, const CalibrationCheckOptions &options)
{
	CalibrationCheck out;
	out.savedRms = saved.rms;
	underSaved(saved.model, pattern, views, &out);
	if (out.views == 0) {
		out.reason = "no view of the board could be posed under the saved calibration";
		return out;
	}
	CalibratorOptions co = calibrator.options();
	co.lens = saved.model.kind;
	CalibrationError err;
	const auto fresh = Calibrator(co).calibrate(pattern, saved.model.imageSize, views, &err);
	if (!fresh || !fresh->summary.usable) {
		out.reason = "the new views do not calibrate on their own (" +
			     (fresh ? fresh->summary.termination : err.message) + "): under the saved calibration " +
			     px(out.rmsUnderSaved) + " RMS";
		return out;
	}
	out.freeFit = true;
	out.fresh = *fresh;
	out.rmsFree = fresh->rms;
	const std::vector<cv::Point2d> seen = seenPixels(views);
	std::vector<cv::Point2d> px, d;
	if (!projectionDifferences(saved.model, fresh->model, options.gridCols, options.gridRows, true, &px, &d, seen)) {
		out.reason = "the saved and the new calibration do not map the same image";
		return out;
	}
	summarizeDifferences(px, d, &out.meanDiffPx, &out.worstDiffPx, &out.worstAt);
	predict(saved, *fresh, seen, px, d, options, &out);
	decide(options, &out);
	return out;
}

std::optional<Calibration> readCalibrationToCheck(const std::string &path, int camera, std::string *error)
{
	std::ifstream in(path);
	if (!in) {
		*error = "'" + path + "': cannot be read";
		return std::nullopt;
	}
	std::ostringstream text;
	text << in.rdbuf();
	bool camchain = false;
	try {
		const YAML::Node root = YAML::Load(text.str());
		camchain = root.IsMap() && root["cam0"];
	} catch (const YAML::Exception &) {
		// an OpenCV FileStorage file (%YAML:1.0) is not yaml-cpp's: intrinsics
	}
	if (!camchain) {
		auto c = parseIntrinsics(text.str(), error);
		if (!c)
			*error = "'" + path + "': " + *error;
		return c;
	}
	const auto chain = parseCamchain(text.str(), path, error);
	if (!chain)
		return std::nullopt;
	if (camera < 0 || camera >= static_cast<int>(chain->size())) {
		*error = "camchain '" + path + "': no cam" + std::to_string(camera) + " (it has " +
			 std::to_string(chain->size()) + ")";
		return std::nullopt;
	}
	Calibration c;
	c.model = (*chain)[camera].model;
	return c;
}

} // namespace calibd
