#include "assessment.h"

#include <algorithm>
#include <cmath>
#include <map>

#include <opencv2/calib3d.hpp>

#include "view_quality.h"
#include "option_error.h"

namespace calibd {

namespace {

std::string fmt(const char *f, double a, double b = 0.0, double c = 0.0, double d = 0.0)
{
	char buf[256];
	snprintf(buf, sizeof(buf), f, a, b, c, d);
	return buf;
}

// Board pose with its centre on the ray through `pixel` at depth `distance`,
// tilted about its own x then y axes.
std::optional<RtCamBoard> hypotheticalPose(const CameraModel &model, const PatternSpec &pattern,
					  const cv::Point2d &pixel, double distance, double aboutXDeg,
					  double aboutYDeg)
{
	cv::Point2d xy;
	if (!model.undistort(pixel, &xy))
		return std::nullopt;
	return boardPoseAt(pattern, { xy.x * distance, xy.y * distance, distance }, aboutXDeg, aboutYDeg);
}

bool inside(const cv::Point2d &p, cv::Size size, double margin)
{
	return p.x >= margin && p.y >= margin && p.x <= size.width - 1 - margin && p.y <= size.height - 1 - margin;
}

bool insideImage(const std::vector<cv::Point2d> &px, cv::Size size, double margin)
{
	for (const auto &p : px)
		if (!inside(p, size, margin))
			return false;
	return true;
}

// A ChArUco board or an AprilGrid seen in part: the ids of its corners `margin` inside the
// image when they are at least half of the board's and not on one line; else none.
std::vector<int> partlyInView(const PatternSpec &pattern, const std::vector<cv::Point2d> &px, cv::Size size,
			      double margin)
{
	std::vector<int> ids;
	if (!pattern.hasMarkers())
		return ids;
	for (size_t k = 0; k < px.size(); ++k)
		if (inside(px[k], size, margin))
			ids.push_back(static_cast<int>(k));
	if (2 * ids.size() < px.size() || pattern.cornersCollinear(ids))
		ids.clear();
	return ids;
}

} // namespace

const GuidanceRegion kGuidanceRegions[9] = {
	{ "top-left corner", 0.15, 0.15 },    { "top edge", 0.5, 0.15 },       { "top-right corner", 0.85, 0.15 },
	{ "left edge", 0.15, 0.5 },           { "centre", 0.5, 0.5 },          { "right edge", 0.85, 0.5 },
	{ "bottom-left corner", 0.15, 0.85 }, { "bottom edge", 0.5, 0.85 },    { "bottom-right corner", 0.85, 0.85 },
};

std::string tiltDescription(double aboutX, double aboutY, const char *facing)
{
	if (std::abs(aboutY) > 0.5)
		return fmt("tilted ~%.0f\xC2\xB0 about its vertical axis, ", std::abs(aboutY)) +
		       (aboutY > 0 ? "left edge away" : "right edge away");
	if (std::abs(aboutX) > 0.5)
		return fmt("tilted ~%.0f\xC2\xB0 about its horizontal axis, ", std::abs(aboutX)) +
		       (aboutX > 0 ? "bottom edge away" : "top edge away");
	return facing;
}

bool StopOptions::isValid(std::string *error) const
{
	auto fail = [&](const char *key, const char *why) { return optionError(error, key, why); };
	std::string why;
	if (!std::isfinite(targetUncertaintyPx) || targetUncertaintyPx < 0.0)
		return fail("stop.target_uncertainty_px", "must be >= 0 px (0 disables it)");
	if (!std::isfinite(maxRelativeFocalSigma) || maxRelativeFocalSigma < 0.0 || maxRelativeFocalSigma >= 1.0)
		return fail("stop.max_relative_focal_sigma", "must be in [0, 1) (0 disables it)");
	if (maxViews < 0)
		return fail("stop.max_views", "must be >= 0 (0: none)");
	if (minViews < 3)
		return fail("stop.min_views", "must be >= 3");
	if (!std::isfinite(maxRmsPx) || maxRmsPx < 0.0)
		return fail("stop.max_rms_px", "must be >= 0 px (0 disables it)");
	if (maxViews > 0 && maxViews < minViews)
		return fail("stop.max_views", "must not be below stop.min_views");
	if (targetUncertaintyPx == 0.0 && maxRelativeFocalSigma == 0.0 && maxViews == 0)
		return fail("stop", "no criterion enabled: set stop.target_uncertainty_px, stop.max_relative_focal_sigma or stop.max_views");
	if (!uncertainty.isValid(&why) || !coverage.isValid(&why))
		return inSection(error, "stop", why);
	if (!std::isfinite(guidanceDistance))
		return fail("stop.guidance_distance_m", "must be finite");
	if (!std::isfinite(guidanceTiltDeg) || guidanceTiltDeg < 0.0 || guidanceTiltDeg > 70.0)
		return fail("stop.guidance_tilt_deg", "must be between 0 and 70 degrees");
	if (!std::isfinite(guidanceDuplicatePx) || guidanceDuplicatePx < 0.0)
		return fail("stop.guidance_duplicate_px", "must be >= 0 px (0: none)");
	return true;
}

std::vector<HypotheticalView> hypotheticalViews(const PatternSpec &pattern, const CameraModel &model, double distance,
						double tiltDeg)
{
	std::vector<HypotheticalView> out;
	if (!(model.fx() > 0.0) || model.imageSize.width <= 0 || !(distance > 0.0))
		return out;
	const std::vector<cv::Point3d> board = pattern.boardPoints();
	// A view a detector can find: the outer squares and a little of the
	// white border in the image, i.e. the corners ~1.5 squares in from the edges.
	const double margin = 1.5 * model.fx() * pattern.squareSize / distance;
	const double T = tiltDeg;
	const std::pair<double, double> tilts[] = { { 0, 0 }, { 0, T }, { 0, -T }, { T, 0 }, { -T, 0 } };
	const cv::Point2d centre((model.imageSize.width - 1) / 2.0, (model.imageSize.height - 1) / 2.0);
	std::vector<cv::Point2d> px;
	for (const GuidanceRegion &region : kGuidanceRegions) {
		const cv::Point2d target(region.fx * (model.imageSize.width - 1), region.fy * (model.imageSize.height - 1));
		for (const auto &[tx, ty] : tilts) {
			// Slide towards the centre until the whole board (a ChArUco
			// board: half of it) is in the image.
			for (int step = 0; step <= 10; step++) {
				const double s = 1.0 - step / 10.0;
				const cv::Point2d at = centre + (target - centre) * s;
				auto p = hypotheticalPose(model, pattern, at, distance, tx, ty);
				if (!p || !projectBoard(model, *p, board, &px))
					continue;
				if (insideImage(px, model.imageSize, margin)) {
					out.push_back({ region.name, at, tx, ty, *p });
					break;
				}
				// A ChArUco board may be seen in part (and needs no quiet
				// zone: half a square clears its corners' windows).
				if (std::vector<int> ids = partlyInView(pattern, px, model.imageSize, margin / 3.0);
				    !ids.empty()) {
					out.push_back({ region.name, at, tx, ty, *p, std::move(ids) });
					break;
				}
			}
		}
	}
	return out;
}

RtCamBoard boardPoseAt(const PatternSpec &pattern, const cv::Vec3d &centre, double aboutXDeg, double aboutYDeg)
{
	const double ax = aboutXDeg * M_PI / 180.0, ay = aboutYDeg * M_PI / 180.0;
	const cv::Matx33d Rx(1, 0, 0, 0, std::cos(ax), -std::sin(ax), 0, std::sin(ax), std::cos(ax));
	const cv::Matx33d Ry(std::cos(ay), 0, std::sin(ay), 0, 1, 0, -std::sin(ay), 0, std::cos(ay));
	const cv::Matx33d R = Ry * Rx;
	const cv::Vec3d cb((pattern.cols - 1) * pattern.squareSize / 2.0, (pattern.rows - 1) * pattern.squareSize / 2.0,
			   0.0);
	RtCamBoard pose;
	cv::Rodrigues(R, pose.rvec);
	pose.tvec = centre - R * cb;
	return pose;
}

std::vector<cv::Point2d> boardOutline(const PatternSpec &pattern, const CameraModel &model, const RtCamBoard &pose)
{
	const double a = pattern.squareSize;
	const double right = pattern.cols * a, bottom = pattern.rows * a; // one square past the last corner
	const std::vector<cv::Point3d> corners = { { -a, -a, 0.0 }, { right, -a, 0.0 }, { right, bottom, 0.0 },
						   { -a, bottom, 0.0 } };
	std::vector<cv::Point2d> px;
	if (pattern.cols < 1 || !projectBoard(model, pose, corners, &px))
		return {};
	for (const cv::Point2d &p : px)
		if (!std::isfinite(p.x) || !std::isfinite(p.y))
			return {};
	return px;
}

bool duplicatesKeptView(const PatternSpec &pattern, const CameraModel &model, const HypotheticalView &h,
			const std::vector<View> &kept, double thresholdPx)
{
	if (!(thresholdPx > 0.0) || kept.empty())
		return false;
	std::vector<cv::Point2d> px;
	if (!projectBoard(model, h.pose, h.ids.empty() ? pattern.boardPoints() : pattern.boardPoints(h.ids), &px))
		return false;
	const std::vector<cv::Point2f> corners(px.begin(), px.end());
	return findDuplicate(corners, h.ids, kept, thresholdPx) >= 0;
}

std::vector<HypothesisOutcome> hypothesisOutcomes(const PatternSpec &pattern, const CameraModel &model,
						  double distance, double tiltDeg, const IntrinsicMatrix &info,
						  double noiseVariance, const IntrinsicMask &mask,
						  const ProjectionGrid &grid)
{
	std::vector<HypothesisOutcome> out;
	const std::vector<cv::Point3d> board = pattern.boardPoints();
	std::vector<cv::Point3d> subset;
	IntrinsicMatrix v, cov;
	for (const HypotheticalView &h : hypotheticalViews(pattern, model, distance, tiltDeg)) {
		if (!h.ids.empty())
			subset = pattern.boardPoints(h.ids);
		if (!viewInformation(model, h.pose, h.ids.empty() ? board : subset, &v) ||
		    !covarianceFromInformation(info + v / noiseVariance, mask, &cov))
			continue;
		double worst, mean;
		grid.summary(cov, &worst, &mean);
		if (std::isfinite(worst) && std::isfinite(mean))
			out.push_back({ h, worst, mean });
	}
	return out;
}

namespace {

// The median depth of the calibration's board centres, m (0 if none): what
// hypotheticalPose() calls a view's distance. medianBoardDistance() is the
// range of each board's first corner, which off the axis is the larger, the
// wider the lens: guidance at that distance walks the board away view after
// view, until a fisheye's corner views are too small to be found.
double medianBoardCentreDepth(const PatternSpec &pattern, const Calibration &calib)
{
	const cv::Vec3d cb((pattern.cols - 1) * pattern.squareSize / 2.0, (pattern.rows - 1) * pattern.squareSize / 2.0,
			   0.0);
	std::vector<double> depths;
	for (const RtCamBoard &p : calib.poses) {
		cv::Matx33d R;
		cv::Rodrigues(p.rvec, R);
		const double z = (R * cb + p.tvec)[2];
		if (std::isfinite(z) && z > 0.0)
			depths.push_back(z);
	}
	if (depths.empty())
		return 0.0;
	std::nth_element(depths.begin(), depths.begin() + depths.size() / 2, depths.end());
	return depths[depths.size() / 2];
}

} // namespace

double guidanceDistance(const PatternSpec &pattern, const Calibration &calib, double requested)
{
	double distance = requested > 0.0 ? requested : medianBoardCentreDepth(pattern, calib);
	if (!(distance > 0.0) && calib.model.imageSize.width > 0) // the board a third of the image wide
		distance = calib.model.fx() * (pattern.cols + 1) * pattern.squareSize /
			   (calib.model.imageSize.width / 3.0);
	return distance;
}

namespace {

// The kept views' corners (with their poses where the calibration has them).
void addCoverage(const Calibration &calib, const std::vector<View> &kept, Coverage *coverage)
{
	std::map<std::string, const RtCamBoard *> poses;
	for (size_t i = 0; i < calib.viewNames.size() && i < calib.poses.size(); i++)
		poses[calib.viewNames[i]] = &calib.poses[i];
	for (const auto &v : kept) {
		if (v.imageSize != calib.model.imageSize)
			continue;
		const auto it = poses.find(v.frameName);
		coverage->add(v.corners, it != poses.end() ? it->second : nullptr, v.ids);
	}
}

// The guidance regions a view must come from: the image corners the stop rule
// still needs ("top-right corner", ...), or any region (empty).
std::vector<std::string> wantedRegions(const PatternSpec &pattern, const Calibration &calib, const std::vector<View> &kept,
				       const StopOptions &options)
{
	std::vector<std::string> wanted;
	if (!options.requireImageCorners)
		return wanted;
	Coverage coverage(pattern, calib.model.imageSize, options.coverage);
	addCoverage(calib, kept, &coverage);
	for (const auto &c : coverage.missingImageCorners())
		wanted.push_back(c + " corner");
	return wanted;
}

} // namespace

namespace {

// The worst uncertainty now and with the guidance's view added, as the
// assessment reports them: the rotation the board poses absorb fitted at the
// kept boards' pixels and, with the view, at its corners too (they move the
// fitted rotation: a prediction without them was 4.6 % off the calibration
// with the view on a rendered set). The ranking itself uses the grid-fitted
// rotation, as the gate's gain does, so both weigh views alike.
void reportedWorst(const PatternSpec &pattern, const Calibration &calib, const IntrinsicMatrix &info,
		   const IntrinsicMatrix &covNow, const IntrinsicMask &mask, const UncertaintyOptions &options,
		   const std::vector<int> &ids, Guidance *g, double *worstNow)
{
	const CameraModel &model = calib.model;
	std::vector<cv::Point2d> at = alignmentPixels(calib);
	double mean;
	ProjectionGrid(model, options.gridCols, options.gridRows, options.alignRotation, at).summary(covNow, worstNow,
												       &mean);
	const std::vector<cv::Point3d> board = ids.empty() ? pattern.boardPoints() : pattern.boardPoints(ids);
	std::vector<cv::Point2d> px;
	IntrinsicMatrix v, cov;
	if (!projectBoard(model, g->pose, board, &px) || !viewInformation(model, g->pose, board, &v) ||
	    !covarianceFromInformation(info + v / pixelNoiseVariance(calib), mask, &cov))
		return;
	const cv::Rect2d image(0.0, 0.0, model.imageSize.width, model.imageSize.height);
	const size_t step = std::max<size_t>(1, px.size() * (calib.poses.size() + 1) / 400);
	for (size_t i = 0; i < px.size(); i += step)
		if (image.contains(px[i]))
			at.push_back(px[i]);
	double worst;
	ProjectionGrid(model, options.gridCols, options.gridRows, options.alignRotation, at).summary(cov, &worst,
												     &mean);
	if (std::isfinite(worst))
		g->predictedWorstPx = worst;
}

} // namespace

Guidance guideNextView(const PatternSpec &pattern, const Calibration &calib, const std::vector<View> &kept,
		       const StopOptions &options)
{
	Guidance best;
	std::vector<int> bestIds;
	const CameraModel &model = calib.model;
	if (!(model.fx() > 0.0) || model.imageSize.width <= 0 || pattern.cornerCount() < 4)
		return best;
	const IntrinsicMask mask = freeIntrinsics(calib);
	IntrinsicMatrix info, covNow;
	if (!currentInformation(calib, pattern, kept, mask, &info) || !covarianceFromInformation(info, mask, &covNow))
		return best;
	const ProjectionGrid grid(model, options.uncertainty.gridCols, options.uncertainty.gridRows,
				  options.uncertainty.alignRotation);
	double worstNow, meanNow;
	grid.summary(covNow, &worstNow, &meanNow);
	if (!(worstNow > 0.0))
		return best;

	const double distance = guidanceDistance(pattern, calib, options.guidanceDistance);
	const std::vector<std::string> wanted = wantedRegions(pattern, calib, kept, options);
	for (const HypothesisOutcome &o : hypothesisOutcomes(pattern, model, distance, options.guidanceTiltDeg, info,
							     pixelNoiseVariance(calib), mask, grid)) {
		const double gain = 1.0 - o.worstPx / worstNow;
		if (!wanted.empty() && std::find(wanted.begin(), wanted.end(), o.view.region) == wanted.end())
			continue;
		// Asking again for a view the gate keeps refusing would hold the operator there.
		if (duplicatesKeptView(pattern, model, o.view, kept, options.guidanceDuplicatePx))
			continue;
		if (!best.valid || gain > best.gain) {
			best.valid = true;
			best.region = o.view.region;
			best.target = o.view.target;
			best.tiltAboutXDeg = o.view.tiltAboutXDeg;
			best.tiltAboutYDeg = o.view.tiltAboutYDeg;
			best.distance = distance;
			best.predictedWorstPx = o.worstPx;
			best.gain = gain;
			best.pose = o.view.pose;
			bestIds = o.view.ids;
		}
	}
	if (!best.valid)
		return best;
	reportedWorst(pattern, calib, info, covNow, mask, options.uncertainty, bestIds, &best, &worstNow);
	best.outline = boardOutline(pattern, model, best.pose);
	best.text = "hold the board in the " + best.region + " of the image, " +
		    tiltDescription(best.tiltAboutXDeg, best.tiltAboutYDeg, "facing the camera") + fmt(", at about %.2f m", best.distance) +
		    fmt(" (worst uncertainty %.3f -> %.3f px)", worstNow, best.predictedWorstPx);
	return best;
}

namespace {

// The main stop criterion: the worst uncertainty below the target and, when
// asked for, the image corners covered. Says what is missing in a->missing.
bool uncertaintyTargetMet(const StopOptions &options, Assessment *a)
{
	bool met = true;
	if (!a->uncertainty.valid) {
		a->missing.push_back("no projection uncertainty (no covariance)");
		met = false;
	} else if (!(a->uncertainty.worstPx < options.targetUncertaintyPx)) {
		a->missing.push_back(fmt("worst uncertainty %.3f px > %.3f px at (%.0f, %.0f)", a->uncertainty.worstPx,
					 options.targetUncertaintyPx, a->uncertainty.worstAt.x,
					 a->uncertainty.worstAt.y));
		met = false;
	}
	if (options.requireImageCorners) {
		for (const auto &c : a->coverage.missingImageCorners()) {
			a->missing.push_back("no corners in the " + c + " of the image");
			met = false;
		}
	}
	return met;
}

} // namespace

Assessment assessCalibration(const PatternSpec &pattern, const Calibration &calib, const std::vector<View> &kept,
			     const StopOptions &options, const ModelSuggestion *suggestion)
{
	Assessment a(Coverage(pattern, calib.model.imageSize, options.coverage));
	std::string why;
	if (!options.isValid(&why)) {
		a.missing.push_back(why);
		return a;
	}

	addCoverage(calib, kept, &a.coverage);
	a.views = static_cast<int>(kept.size());
	a.uncertainty = projectionUncertainty(calib, options.uncertainty);
	if (calib.model.fx() > 0.0 && calib.model.fy() > 0.0)
		a.maxRelativeFocalSigma = std::max(calib.stddev[CameraModel::Fx] / calib.model.fx(),
						   calib.stddev[CameraModel::Fy] / calib.model.fy());

	const bool usable = calib.summary.usable;
	if (!usable)
		a.missing.push_back("no usable calibration yet");
	// A fit this poor is wrong in a way its covariance cannot show.
	const bool rmsOk = !(options.maxRmsPx > 0.0) || calib.rms <= options.maxRmsPx;
	const std::string better = suggestion ? ": " + suggestion->text() : std::string();
	if (usable && !rmsOk)
		a.warnings.push_back(fmt("reprojection RMS %.2f px > %.2f px: the board may be bent or not flat, the "
					 "pattern or square size may be wrong, corners may be blurred, or the lens "
					 "needs another model",
					 calib.rms, options.maxRmsPx) +
				     better);
	if (!usable && suggestion)
		a.warnings.push_back(std::string("the ") + lensKindName(calib.model.kind) + " solve is not usable (" +
				     calib.summary.termination + ")" + better);
	if (options.maxViews > 0 && a.views >= options.maxViews) {
		a.done = true;
		a.stopReason = "view_budget";
		return a;
	}
	if (a.views < options.minViews)
		a.missing.push_back("at least " + std::to_string(options.minViews) + " views needed, " +
				    std::to_string(a.views) + " kept");
	const bool enough = usable && rmsOk && a.views >= options.minViews;
	if (!a.warnings.empty())
		a.missing.push_back(a.warnings.front());

	if (options.targetUncertaintyPx > 0.0) {
		if (uncertaintyTargetMet(options, &a) && enough) {
			a.done = true;
			a.stopReason = "uncertainty";
		}
	}
	if (!a.done && options.maxRelativeFocalSigma > 0.0 && enough && a.maxRelativeFocalSigma > 0.0) {
		if (a.maxRelativeFocalSigma < options.maxRelativeFocalSigma) {
			a.done = true;
			a.stopReason = "focal_sigma";
		} else {
			a.missing.push_back(fmt("focal sigma %.4f > %.4f of f", a.maxRelativeFocalSigma,
						options.maxRelativeFocalSigma));
		}
	}
	if (a.done)
		a.missing.clear();
	else if (usable)
		a.guidance = guideNextView(pattern, calib, kept, options);
	return a;
}

std::string Assessment::brief() const
{
	std::string s;
	if (done)
		s = "done (" + stopReason + ")";
	else
		s = "collecting";
	s += ", " + std::to_string(views) + " views";
	if (uncertainty.valid)
		s += fmt(", worst %.3f px, mean %.3f px", uncertainty.worstPx, uncertainty.meanPx);
	if (!done && !missing.empty())
		s += "; " + missing.front();
	if (done && !warnings.empty())
		s += "; warning: " + warnings.front();
	if (!done && guidance.valid)
		s += "; next: " + guidance.text;
	return s;
}

} // namespace calibd
