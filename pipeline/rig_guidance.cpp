// The rig's guidance: candidate boards both cameras see, each scored by the
// information it would add to the least certain camera's pose (rig_guidance.h).
#include "rig_guidance.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <optional>

#include <opencv2/imgproc.hpp>

#include "assessment.h"
#include "uncertainty.h"
#include "view_quality.h"

namespace calibd {

namespace {

std::string fmt(const char *f, double a, double b = 0.0)
{
	char buf[160];
	snprintf(buf, sizeof buf, f, a, b);
	return buf;
}


bool insideImage(const std::vector<cv::Point2d> &px, cv::Size size, double margin)
{
	for (const cv::Point2d &p : px)
		if (!(p.x >= margin && p.y >= margin && p.x <= size.width - 1 - margin && p.y <= size.height - 1 - margin))
			return false;
	return true;
}

// The 2N x 6 Jacobian of the pixels of `pts` under `model` at pose a∘b with
// respect to a's (wrtA) or b's rotation vector and translation, by central differences.
bool poseJacobian(const CameraModel &model, const RtCamBoard &a, const RtCamBoard &b,
		  const std::vector<cv::Point3d> &pts, bool wrtA, cv::Mat *J)
{
	constexpr double h = 1e-6;
	*J = cv::Mat(int(2 * pts.size()), 6, CV_64F);
	std::vector<cv::Point2d> plus, minus;
	for (int k = 0; k < 6; ++k) {
		RtCamBoard p = wrtA ? a : b, m = p;
		(k < 3 ? p.rvec[k] : p.tvec[k - 3]) += h;
		(k < 3 ? m.rvec[k] : m.tvec[k - 3]) -= h;
		if (!projectBoard(model, wrtA ? composePoses(p, b) : composePoses(a, p), pts, &plus) ||
		    !projectBoard(model, wrtA ? composePoses(m, b) : composePoses(a, m), pts, &minus))
			return false;
		for (size_t i = 0; i < pts.size(); ++i) {
			J->at<double>(int(2 * i), k) = (plus[i].x - minus[i].x) / (2 * h);
			J->at<double>(int(2 * i + 1), k) = (plus[i].y - minus[i].y) / (2 * h);
		}
	}
	return true;
}

// What one instant tells of camera w's pose (unit corner noise): the reference
// saw `refPts`, camera w `camPts`, the board's pose at the instant marginalized.
std::optional<cv::Mat> instantInformation(const RigCalibration &rig, size_t w, const RtCamBoard &rtRefBoard,
					  const std::vector<cv::Point3d> &refPts, const std::vector<cv::Point3d> &camPts)
{
	const RtCamBoard identity{ { 0, 0, 0 }, { 0, 0, 0 } };
	cv::Mat J0b, Jwp, Jwb, Dinv;
	if (!poseJacobian(rig.cameras[0], identity, rtRefBoard, refPts, false, &J0b) ||
	    !poseJacobian(rig.cameras[w], rig.rtCamRef[w], rtRefBoard, camPts, true, &Jwp) ||
	    !poseJacobian(rig.cameras[w], rig.rtCamRef[w], rtRefBoard, camPts, false, &Jwb))
		return std::nullopt;
	const cv::Mat C = Jwp.t() * Jwb, D = J0b.t() * J0b + Jwb.t() * Jwb;
	if (cv::invert(D, Dinv, cv::DECOMP_CHOLESKY) == 0)
		return std::nullopt;
	return cv::Mat(Jwp.t() * Jwp - C * Dinv * C.t());
}

// fx * sqrt(tr Cov_rot + tr Cov_t / d^2): RigCameraStatus::projectionSigmaPx's
// reading of the pose covariance the information `info` leaves (unit noise).
double poseSigmaPx(const cv::Mat &info, double fx, double d)
{
	cv::Mat cov;
	if (cv::invert(info, cov, cv::DECOMP_CHOLESKY) == 0)
		return INFINITY;
	double rot = 0.0, t = 0.0;
	for (int k = 0; k < 3; ++k) {
		rot += cov.at<double>(k, k);
		t += cov.at<double>(k + 3, k + 3);
	}
	return fx * std::sqrt(rot + t / (d * d));
}

// A board the candidates may ask for, with its corners in the reference and in camera w.
struct Candidate {
	const char *region;
	double aboutXDeg, aboutYDeg;
	RtCamBoard rtRefBoard;
	std::vector<cv::Point2d> refPx, camPx;
};

// HypotheticalView's regions and tilts, each slid towards the reference's centre
// until the whole board is 1.5 squares inside both pictures.
std::vector<Candidate> candidates(const PatternSpec &pattern, const RigCalibration &rig, size_t w, double distance)
{
	std::vector<Candidate> out;
	const CameraModel &ref = rig.cameras[0], &cam = rig.cameras[w];
	const std::vector<cv::Point3d> board = pattern.boardPoints();
	const double refMargin = 1.5 * ref.fx() * pattern.squareSize / distance;
	const double camMargin = 1.5 * cam.fx() * pattern.squareSize / distance;
	const double T = kRigGuidanceTiltDeg;
	const std::pair<double, double> tilts[] = { { 0, 0 }, { 0, T }, { 0, -T }, { T, 0 }, { -T, 0 } };
	const cv::Point2d centre((ref.imageSize.width - 1) / 2.0, (ref.imageSize.height - 1) / 2.0);
	for (const GuidanceRegion &region : kGuidanceRegions) {
		const cv::Point2d target(region.fx * (ref.imageSize.width - 1), region.fy * (ref.imageSize.height - 1));
		for (const auto &[tx, ty] : tilts) {
			for (int step = 0; step <= 10; step++) {
				Candidate c{ region.name, tx, ty, {}, {}, {} };
				cv::Point2d xy;
				if (!ref.undistort(centre + (target - centre) * (1.0 - step / 10.0), &xy))
					continue;
				c.rtRefBoard = boardPoseAt(pattern, { xy.x * distance, xy.y * distance, distance }, tx, ty);
				if (!projectBoard(ref, c.rtRefBoard, board, &c.refPx) ||
				    !projectBoard(cam, composePoses(rig.rtCamRef[w], c.rtRefBoard), board, &c.camPx))
					continue;
				if (insideImage(c.refPx, ref.imageSize, refMargin) && insideImage(c.camPx, cam.imageSize, camMargin)) {
					out.push_back(std::move(c));
					break;
				}
			}
		}
	}
	return out;
}

cv::Point2d mean(const std::vector<cv::Point2d> &px)
{
	cv::Point2d m(0, 0);
	for (const cv::Point2d &p : px)
		m += p;
	return px.empty() ? m : m * (1.0 / double(px.size()));
}

bool onKeptBoard(const cv::Point2d &p, const std::vector<std::vector<cv::Point2d>> &outlines)
{
	for (const auto &o : outlines) {
		const std::vector<cv::Point2f> poly(o.begin(), o.end());
		if (poly.size() >= 3 && cv::pointPolygonTest(poly, cv::Point2f(p), false) >= 0)
			return true;
	}
	return false;
}

// The gate of the session refuses it: within duplicatePx of a kept instant in both cameras.
bool duplicatesKept(const Candidate &c, const std::vector<RigInstant> &kept, size_t w, double duplicatePx)
{
	const std::vector<cv::Point2f> ref(c.refPx.begin(), c.refPx.end()), cam(c.camPx.begin(), c.camPx.end());
	for (const RigInstant &in : kept)
		if (in.views.size() > w && in.views[0] && in.views[w] &&
		    meanCornerDistance(ref, {}, in.views[0]->corners, in.views[0]->ids) < duplicatePx &&
		    meanCornerDistance(cam, {}, in.views[w]->corners, in.views[w]->ids) < duplicatePx)
			return true;
	return false;
}

size_t leastCertainCamera(const std::vector<RigCameraStatus> &cameras)
{
	size_t w = 0;
	for (size_t c = 1; c < cameras.size(); ++c)
		if (cameras[c].posed && (w == 0 || !(cameras[c].projectionSigmaPx <= cameras[w].projectionSigmaPx)))
			w = c;
	return w;
}

// The information every kept instant seen by the reference and camera w gives w's pose.
cv::Mat keptInformation(const PatternSpec &pattern, const RigCalibration &rig, const std::vector<RigInstant> &kept,
			size_t w)
{
	cv::Mat info = cv::Mat::zeros(6, 6, CV_64F);
	for (size_t i = 0; i < kept.size() && i < rig.rtRefBoard.size() && i < rig.instantSeen.size(); ++i) {
		const RigInstant &in = kept[i];
		if (!rig.instantSeen[i] || in.views.size() <= w || !in.views[0] || !in.views[w])
			continue;
		if (const auto add = instantInformation(rig, w, rig.rtRefBoard[i], pattern.boardPoints(in.views[0]->ids),
							pattern.boardPoints(in.views[w]->ids)))
			info += *add;
	}
	return info;
}

} // namespace

RigTarget guideRig(const PatternSpec &pattern, const RigCalibration &rig, const std::vector<RigInstant> &kept,
		   const std::vector<RigCameraStatus> &cameras, double distanceM, double duplicatePx)
{
	RigTarget best;
	const size_t w = leastCertainCamera(cameras);
	if (w == 0 || w >= rig.cameras.size() || w >= rig.rtCamRef.size() || !(distanceM > 0.0) ||
	    !(rig.cameras[0].fx() > 0.0))
		return best;
	const cv::Mat infoNow = keptInformation(pattern, rig, kept, w);
	const double fx = rig.cameras[w].fx(), now = poseSigmaPx(infoNow, fx, distanceM);
	const auto refKept = keptBoardOutlines(kept, 0), camKept = keptBoardOutlines(kept, w);
	const std::vector<cv::Point3d> board = pattern.boardPoints();
	double bestSigma = INFINITY;
	bool bestUncovered = false;
	for (const Candidate &c : candidates(pattern, rig, w, distanceM)) {
		if (duplicatesKept(c, kept, w, duplicatePx))
			continue;
		const auto add = instantInformation(rig, w, c.rtRefBoard, board, board);
		if (!add)
			continue;
		const double sigma = poseSigmaPx(infoNow + *add, fx, distanceM);
		const bool uncovered = !onKeptBoard(mean(c.refPx), refKept) && !onKeptBoard(mean(c.camPx), camKept);
		if (best.valid && (uncovered != bestUncovered ? !uncovered : !(sigma < bestSigma)))
			continue;
		best.valid = true;
		best.region = c.region;
		best.tiltAboutXDeg = c.aboutXDeg;
		best.tiltAboutYDeg = c.aboutYDeg;
		best.rtRefBoard = c.rtRefBoard;
		bestSigma = sigma;
		bestUncovered = uncovered;
	}
	if (!best.valid)
		return best;
	best.distanceM = distanceM;
	best.camera = w;
	best.sigmaPx = cameras[w].projectionSigmaPx;
	if (std::isfinite(now) && now > 0.0 && std::isfinite(best.sigmaPx) && std::isfinite(bestSigma))
		best.predictedSigmaPx = best.sigmaPx * bestSigma / now;
	return best;
}

std::vector<std::vector<cv::Point2d>> rigTargetOutlines(const PatternSpec &pattern, const RigCalibration &rig,
							 const RigTarget &target)
{
	std::vector<std::vector<cv::Point2d>> out(rig.cameras.size());
	if (!target.valid)
		return out;
	const std::vector<cv::Point3d> board = pattern.boardPoints();
	std::vector<cv::Point2d> px;
	for (size_t c = 0; c < rig.cameras.size() && c < rig.rtCamRef.size(); ++c) {
		const RtCamBoard pose = composePoses(rig.rtCamRef[c], target.rtRefBoard);
		if (projectBoard(rig.cameras[c], pose, board, &px) && insideImage(px, rig.cameras[c].imageSize, 0.0))
			out[c] = boardOutline(pattern, rig.cameras[c], pose);
	}
	return out;
}

std::vector<std::vector<cv::Point2d>> keptBoardOutlines(const std::vector<RigInstant> &kept, size_t camera)
{
	std::vector<std::vector<cv::Point2d>> out;
	for (const RigInstant &in : kept) {
		if (in.views.size() <= camera || !in.views[camera] || in.views[camera]->corners.size() < 3)
			continue;
		std::vector<cv::Point2f> hull, poly;
		cv::convexHull(in.views[camera]->corners, hull);
		cv::approxPolyDP(hull, poly, 1.0, true);
		out.emplace_back(poly.begin(), poly.end());
	}
	return out;
}

std::string rigTargetText(const RigTarget &t, const std::vector<std::string> &names)
{
	if (!t.valid || t.camera >= names.size() || names.empty())
		return "";
	std::string s = "hold the board where " + names[0] + " and " + names[t.camera] + " both see it, in the " +
			t.region + " of " + names[0] + "'s picture, " + tiltDescription(t.tiltAboutXDeg, t.tiltAboutYDeg, "facing the cameras") +
			fmt(", at about %.2f m", t.distanceM);
	if (t.predictedSigmaPx > 0.0)
		s += " (" + names[t.camera] + fmt("'s pose %.3f -> %.3f px)", t.sigmaPx, t.predictedSigmaPx);
	return s;
}

} // namespace calibd
