#include "ros_gate.h"

#include <algorithm>
#include <cmath>

#include "view_quality.h"

namespace calibd {

RosGate::RosGate(const PatternSpec &pattern, RosGateOptions options) : pattern_(pattern), options_(options)
{
}

bool RosGate::consider(const Detection &det, const Detection *previous)
{
	if (done() || !det.found || static_cast<int>(det.corners.size()) != pattern_.cornerCount())
		return false;
	if (!cornersInsideImage(det.corners, det.imageSize))
		return false;
	if (options_.maxMotionPxPerFrame > 0.0 && previous) {
		const double motion = cornerMotionPxPerFrame(det, *previous);
		if (motion < 0.0 || motion > options_.maxMotionPxPerFrame)
			return false;
	}
	const auto p = rosParams(pattern_, det.corners, det.imageSize);
	if (!p)
		return false;
	for (const auto &q : params_)
		if (!(p->distance(q) > options_.paramThreshold))
			return false;
	params_.push_back(*p);
	samples_.push_back(det.corners);
	names_.push_back(det.frameName);
	return true;
}

std::array<double, 4> RosGate::progress() const
{
	std::array<double, 4> out{};
	if (params_.empty())
		return out;
	std::array<double, 4> lo, hi;
	lo.fill(1e9);
	hi.fill(-1e9);
	for (const auto &p : params_) {
		const auto v = p.values();
		for (int i = 0; i < 4; i++) {
			lo[i] = std::min(lo[i], v[i]);
			hi[i] = std::max(hi[i], v[i]);
		}
	}
	lo[2] = lo[3] = 0.0;
	for (int i = 0; i < 4; i++)
		out[i] = options_.ranges[i] > 0.0 ? std::clamp((hi[i] - lo[i]) / options_.ranges[i], 0.0, 1.0) : 1.0;
	return out;
}

bool RosGate::done() const
{
	if (static_cast<int>(samples_.size()) >= options_.maxSamples)
		return true;
	if (params_.empty())
		return false;
	const auto p = progress();
	return std::all_of(p.begin(), p.end(), [](double v) { return v >= 1.0; });
}

} // namespace calibd
