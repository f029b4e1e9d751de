// RigSession's report: the rig from above with its figures, as a PNG (drawn on
// the caller's thread from copies of the status and the latest solve).
#include <cstdio>

#include <opencv2/imgcodecs.hpp>

#include "pictures.h"
#include "rig_session.h"

namespace calibd {

namespace {

std::string fmt(const char *f, double a, double b = 0.0)
{
	char buf[160];
	std::snprintf(buf, sizeof buf, f, a, b);
	return buf;
}

} // namespace

std::optional<std::vector<uint8_t>> RigSession::reportPng() const
{
	const std::optional<RigCalibration> rig = calibration();
	if (!rig)
		return std::nullopt;
	const RigStatus st = status();
	std::vector<std::string> lines = { std::string("state: ") + rigStateName(st.state) +
						   fmt(", %.0f instants kept", double(st.instants)),
					   fmt("worst pose sigma %.3f px (target %.2f px)", st.worstSigmaPx, st.targetPx) +
						   fmt(" at %.2f m", st.distanceM) };
	if (!st.message.empty())
		lines.push_back(st.message);
	if (!st.guidance.empty())
		lines.push_back("next: " + st.guidance);
	const RigReportScene scene{ config_.name, config_.cameras, config_.pattern, *rig, lines };
	const RigReportPicture pic = drawRigReport(scene);
	std::vector<uint8_t> png;
	if (pic.image.empty() || !cv::imencode(".png", pic.image, png))
		return std::nullopt;
	return png;
}

} // namespace calibd
