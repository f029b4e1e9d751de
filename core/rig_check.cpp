#include "rig_check.h"

#include <cmath>
#include <cstdio>
#include <map>

#include "camchain_io.h"
#include "cross_validation.h"

namespace calibd {

namespace {

// Each instant's board pose in one camera, under its saved model.
std::map<int, RtCamBoard> boardPoses(const Calibration &saved, const PatternSpec &pattern,
				     const std::vector<RigView> &views, int camera)
{
	std::map<int, RtCamBoard> out;
	for (const RigView &v : views) {
		if (v.camera != camera)
			continue;
		HeldOutPoses poses;
		if (heldOutRms(saved.model, pattern, { v.view }, &poses) >= 0.0 && poses.byPlace[0])
			out[v.instant] = poses.byPlace[0]->pose;
	}
	return out;
}

// Mean and standard error of the rows of `x` (n x 3), norm of the mean and
// of the per-axis standard errors.
void meanAndError(const std::vector<cv::Vec3d> &x, double *norm, double *se)
{
	cv::Vec3d mean(0, 0, 0), var(0, 0, 0);
	for (const cv::Vec3d &v : x)
		mean += v;
	mean *= 1.0 / x.size();
	for (const cv::Vec3d &v : x)
		for (int k = 0; k < 3; ++k)
			var[k] += (v[k] - mean[k]) * (v[k] - mean[k]);
	const double n = static_cast<double>(x.size());
	*norm = cv::norm(mean);
	*se = std::sqrt((var[0] + var[1] + var[2]) / (n - 1.0) / n);
}

RigPoseCheck checkPose(const std::map<int, RtCamBoard> &ref, const std::map<int, RtCamBoard> &cam,
		       const RtCamBoard &savedCamRef, const RigCheckOptions &o)
{
	RigPoseCheck out;
	std::vector<cv::Vec3d> rot, trans;
	const RtCamBoard savedInverse = invertPose(savedCamRef);
	for (const auto &[instant, refBoard] : ref) {
		const auto it = cam.find(instant);
		if (it == cam.end())
			continue;
		// This instant's T_cam_ref, and its offset from the saved one.
		const RtCamBoard camRef = composePoses(it->second, invertPose(refBoard));
		const RtCamBoard offset = composePoses(camRef, savedInverse);
		rot.push_back(offset.rvec * (180.0 / M_PI));
		trans.push_back(offset.tvec * 1e3);
	}
	out.instants = static_cast<int>(rot.size());
	if (out.instants < o.minInstants) {
		out.reason = std::to_string(out.instants) + " instants seen with the reference; " +
			     std::to_string(o.minInstants) + " needed";
		return out;
	}
	meanAndError(rot, &out.rotationDeg, &out.rotationSeDeg);
	meanAndError(trans, &out.translationMm, &out.translationSeMm);
	const bool rotated = out.rotationDeg > o.movedSigma * out.rotationSeDeg && out.rotationDeg > o.noticeableDeg;
	const bool shifted =
		out.translationMm > o.movedSigma * out.translationSeMm && out.translationMm > o.noticeableMm;
	out.verdict = rotated || shifted ? CheckVerdict::Moved : CheckVerdict::Holds;
	char b[256];
	snprintf(b, sizeof(b),
		 "over %d instants its pose in the rig is %.3f deg (standard error %.3f) and %.2f mm (%.2f) from the "
		 "saved one: %s",
		 out.instants, out.rotationDeg, out.rotationSeDeg, out.translationMm, out.translationSeMm,
		 rotated || shifted ? "it has moved on the rig" : "it holds");
	out.reason = b;
	return out;
}

} // namespace

RigCheck checkRig(const std::vector<Calibration> &saved, const std::vector<RtCamBoard> &rtCamRef,
		  const Calibrator &calibrator, const PatternSpec &pattern, const std::vector<RigView> &views,
		  const RigCheckOptions &options)
{
	RigCheck out;
	out.verdict = CheckVerdict::Holds;
	const std::map<int, RtCamBoard> ref = saved.empty() ? std::map<int, RtCamBoard>{}
							    : boardPoses(saved[0], pattern, views, 0);
	for (size_t c = 0; c < saved.size(); ++c) {
		std::vector<ViewObservation> own;
		for (const RigView &v : views)
			if (v.camera == static_cast<int>(c))
				own.push_back(v.view);
		out.cameras.push_back(checkCalibration(saved[c], calibrator, pattern, own, options.camera));
		RigPoseCheck pose;
		if (c == 0) {
			pose.verdict = CheckVerdict::Holds;
			pose.reason = "the reference";
		} else {
			pose = checkPose(ref, boardPoses(saved[c], pattern, views, static_cast<int>(c)), rtCamRef[c],
					 options);
		}
		out.poses.push_back(pose);
		for (CheckVerdict v : { out.cameras.back().verdict, pose.verdict })
			if (v == CheckVerdict::Moved)
				out.verdict = CheckVerdict::Moved;
			else if (v == CheckVerdict::Undecided && out.verdict == CheckVerdict::Holds)
				out.verdict = CheckVerdict::Undecided;
	}
	return out;
}

bool readSavedRig(const std::string &path, size_t cameras, std::vector<Calibration> *saved,
		  std::vector<RtCamBoard> *rtCamRef, std::string *why)
{
	const auto chain = readCamchain(path, why);
	if (!chain)
		return false;
	if (chain->size() != cameras) {
		*why = "camchain '" + path + "' has " + std::to_string(chain->size()) + " cameras, the rig " +
		       std::to_string(cameras);
		return false;
	}
	for (size_t c = 0; c < chain->size(); ++c) {
		Calibration k;
		k.model = (*chain)[c].model;
		saved->push_back(k);
		rtCamRef->push_back(c == 0 ? RtCamBoard{} : composePoses(*(*chain)[c].tCnCnm1, rtCamRef->back()));
	}
	return true;
}

} // namespace calibd
