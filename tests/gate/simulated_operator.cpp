#include "simulated_operator.h"

#include <cmath>

#include <opencv2/calib3d.hpp>

#include "assessment.h"
#include "renderer.h"

namespace calibd::testing {

namespace {

// Starts and ends at rest.
double smooth(double s)
{
	s = std::clamp(s, 0.0, 1.0);
	return s * s * (3.0 - 2.0 * s);
}

bool samePose(const RtCamBoard &a, const RtCamBoard &b)
{
	return cv::norm(a.rvec - b.rvec) < 1e-9 && cv::norm(a.tvec - b.tvec) < 1e-9;
}

// The opening: where the image centre is, in fractions of the image, and the tilts.
struct OpeningPose {
	double fx, fy, tiltX, tiltY; // tilts in units of the opening tilt
};
constexpr OpeningPose kOpening[] = {
	{ 0.5, 0.5, 0, 0 }, { 0.5, 0.5, 0, 1 }, { 0.5, 0.5, 1, 0 }, { 0.5, 0.5, 0, -1 }, { 0.5, 0.5, -1, 0 },
	{ 0.3, 0.3, 0, 0 }, { 0.7, 0.7, 0, 0 }, { 0.7, 0.3, 0, 0 }, { 0.3, 0.7, 0, 0 },
};

} // namespace

Tremor::Tremor(double translationM, double rotationDeg, uint32_t seed)
	: translation_(translationM), rotation_(rotationDeg * M_PI / 180.0), rng_(seed)
{
}

RtCamBoard Tremor::apply(const RtCamBoard &held)
{
	// a = 0.8 per frame: a wobble of a few hertz at 30 fps; the innovation
	// keeps the stationary amplitude at 1.
	constexpr double a = 0.8;
	const double b = std::sqrt(1.0 - a * a);
	std::normal_distribution<double> n(0.0, 1.0);
	for (double &s : state_)
		s = a * s + b * n(rng_);
	RtCamBoard p = held;
	for (int i = 0; i < 3; i++) {
		p.tvec[i] += translation_ * state_[i];
		p.rvec[i] += rotation_ * state_[3 + i];
	}
	return p;
}

SimulatedOperator::SimulatedOperator(const CameraModel &truth, const PatternSpec &pattern, double distance,
				     const OperatorOptions &options, StatusReader read)
	: truth_(truth), pattern_(pattern), distance_(distance), options_(options), read_(std::move(read)),
	  tremor_(options.tremorM, options.tremorDeg, options.seed)
{
}

RtCamBoard SimulatedOperator::poseFor(const CameraModel &camera, const PatternSpec &pattern, const cv::Point2d &target,
				     double distance, double tiltAboutXDeg, double tiltAboutYDeg)
{
	cv::Point2d xy;
	if (!camera.undistort(target, &xy)) {
		cv::Vec3d ray;
		xy = camera.unprojectRay(target, &ray) && ray[2] > 1e-6 ? cv::Point2d(ray[0] / ray[2], ray[1] / ray[2])
									: cv::Point2d(0, 0);
	}
	return boardPoseAt(pattern, { xy.x * distance, xy.y * distance, distance }, tiltAboutXDeg, tiltAboutYDeg);
}

void SimulatedOperator::planStep(const Step &s)
{
	steps_.push_back(s);
	from_ = to_;
	to_ = poseFor(truth_, pattern_, s.target, s.distance, s.tiltAboutXDeg, s.tiltAboutYDeg);
	phaseFrame_ = 0;
}

// At the end of a hold: done, the guidance's next view, or the opening's.
bool SimulatedOperator::planNext(uint64_t index)
{
	const nlohmann::json status = read_();
	if (status.value("done", false)) {
		sawDone_ = true;
		return false;
	}
	Step s{};
	s.frame = index;
	const nlohmann::json *g = nullptr;
	if (status.contains("assessment") && status["assessment"].is_object() &&
	    status["assessment"].contains("guidance") && status["assessment"]["guidance"].is_object())
		g = &status["assessment"]["guidance"];
	if (g) {
		s.source = g->value("text", "");
		s.target = { g->at("target_px")[0].get<double>(), g->at("target_px")[1].get<double>() };
		s.tiltAboutXDeg = g->at("tilt_deg").at("about_x").get<double>();
		s.tiltAboutYDeg = g->at("tilt_deg").at("about_y").get<double>();
		s.distance = g->at("distance_m").get<double>();
	} else {
		const OpeningPose &o = kOpening[opening_++ % std::size(kOpening)];
		s.source = "opening";
		s.target = { o.fx * (truth_.imageSize.width - 1), o.fy * (truth_.imageSize.height - 1) };
		s.tiltAboutXDeg = o.tiltX * options_.openingTiltDeg;
		s.tiltAboutYDeg = o.tiltY * options_.openingTiltDeg;
		s.distance = distance_;
	}
	planStep(s);
	return true;
}

bool SimulatedOperator::next(uint64_t index, Exposure *e)
{
	if (!advance(index, e)) {
		ended_ = true;
		return false;
	}
	return true;
}

bool SimulatedOperator::advance(uint64_t index, Exposure *e)
{
	if (index >= static_cast<uint64_t>(options_.maxSeconds * VirtualCamera::kFps))
		return false;
	if (!started_) {
		// The board starts at the opening's first pose: no move before the first hold.
		started_ = true;
		const OpeningPose &o = kOpening[opening_++];
		Step s{ "opening",
			{ o.fx * (truth_.imageSize.width - 1), o.fy * (truth_.imageSize.height - 1) },
			0.0,
			0.0,
			distance_,
			index };
		planStep(s);
		from_ = to_;
		phaseFrame_ = options_.moveFrames;
	}
	if (phaseFrame_ >= options_.moveFrames + options_.holdFrames && !planNext(index))
		return false;
	if (phaseFrame_ < options_.moveFrames && !samePose(from_, to_)) {
		const double m = options_.moveFrames;
		e->start = lerpPose(from_, to_, smooth(phaseFrame_ / m));
		e->end = lerpPose(from_, to_, smooth((phaseFrame_ + options_.exposureFrames) / m));
		e->moving = true;
	} else {
		e->start = e->end = tremor_.apply(to_);
		e->moving = false;
	}
	phaseFrame_++;
	return true;
}

} // namespace calibd::testing
