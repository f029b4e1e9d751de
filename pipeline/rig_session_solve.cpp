// RigSession: the joint solve after each kept instant, the stop rule, and what
// the operator sees and asks for (status, instants, discard, reset, save).
#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>

#include "rig_guidance.h"
#include "rig_io.h"
#include "rig_session.h"

namespace calibd {

namespace {

std::string fmt(const char *f, double a, double b = 0.0)
{
	char buf[160];
	snprintf(buf, sizeof buf, f, a, b);
	return buf;
}

std::string joined(const std::vector<std::string> &names)
{
	std::string s;
	for (size_t i = 0; i < names.size(); ++i)
		s += (i ? i + 1 == names.size() ? " and " : ", " : "") + names[i];
	return s;
}

// The kept instants' views as the joint solve takes them, instant i at index i.
std::vector<RigView> rigViewsOf(const std::vector<RigInstant> &kept)
{
	std::vector<RigView> views;
	for (size_t i = 0; i < kept.size(); ++i)
		for (size_t c = 0; c < kept[i].views.size(); ++c)
			if (kept[i].views[c])
				views.push_back({ int(c), int(i), kept[i].views[c]->observation() });
	return views;
}

// The last solve as the next one's start: its intrinsics and camera poses,
// and its board pose for each kept instant it solved (by id: a discard moves
// the others' indices).
RigWarmStart warmStartFrom(const RigCalibration &rig, const std::vector<uint64_t> &solvedIds,
			   const std::vector<RigInstant> &kept)
{
	RigWarmStart warm{ rig.cameras, rig.rtCamRef, {} };
	for (const RigInstant &in : kept) {
		const auto at = std::find(solvedIds.begin(), solvedIds.end(), in.id) - solvedIds.begin();
		const bool solved = at < static_cast<long>(solvedIds.size()) && at < static_cast<long>(rig.rtRefBoard.size()) &&
				    rig.instantSeen[at];
		warm.rtRefBoard.push_back(solved ? std::optional(rig.rtRefBoard[at]) : std::nullopt);
	}
	return warm;
}

double medianBoardDepth(const RigCalibration &rig)
{
	std::vector<double> z;
	for (size_t i = 0; i < rig.rtRefBoard.size(); ++i)
		if (i < rig.instantSeen.size() && rig.instantSeen[i] && rig.rtRefBoard[i].tvec[2] > 0.0)
			z.push_back(rig.rtRefBoard[i].tvec[2]);
	if (z.empty())
		return 1.0;
	std::nth_element(z.begin(), z.begin() + long(z.size() / 2), z.end());
	return z[z.size() / 2];
}

// Each camera's pose, sigmas and their pixels (RigStopOptions) from the solve.
void describeRig(const RigCalibration &rig, const RigStopOptions &stop, RigStatus *s)
{
	s->rms = rig.rms;
	s->distanceM = stop.distanceM > 0.0 ? stop.distanceM : medianBoardDepth(rig);
	s->worstSigmaPx = 0.0;
	constexpr double kDeg = M_PI / 180.0;
	for (size_t c = 0; c < s->cameras.size() && c < rig.cameras.size(); ++c) {
		RigCameraStatus &cs = s->cameras[c];
		cs.posed = true;
		cs.rtCamRef = rig.rtCamRef[c];
		cs.sigma = poseSigmaOf(rig, c);
		cs.rms = c < rig.cameraRms.size() ? rig.cameraRms[c] : 0.0;
		cs.baselineM = cv::norm(rig.rtCamRef[c].tvec);
		cs.imageSize = rig.cameras[c].imageSize;
		const double rot = cs.sigma.rotationDeg * kDeg, t = cs.sigma.translationMm / 1000.0 / s->distanceM;
		cs.projectionSigmaPx = rig.cameras[c].fx() * std::sqrt(rot * rot + t * t);
		if (c > 0)
			s->worstSigmaPx = std::isfinite(cs.projectionSigmaPx)
						  ? std::max(s->worstSigmaPx, cs.projectionSigmaPx)
						  : INFINITY;
	}
}

// Done, and what is missing while not: the stop rule of RigStopOptions.
void applyStopRule(const RigConfig &config, RigStatus *s)
{
	const RigStopOptions &stop = config.stop;
	const std::string where = "hold the board still where " + joined(config.cameras) + " all see it";
	if (s->instants >= size_t(stop.maxInstants)) {
		s->state = RigStatus::State::Done;
		s->message = "the instant budget is reached";
	} else if (s->instants < size_t(stop.minInstants)) {
		s->state = RigStatus::State::Collecting;
		s->message = fmt("%.0f of at least %.0f instants", double(s->instants), double(stop.minInstants));
		s->guidance = where + ", at places and tilts not used yet (" + s->message + ")";
	} else if (!std::isfinite(s->worstSigmaPx)) {
		s->state = RigStatus::State::Collecting;
		s->message = "no covariance of the cameras' poses yet";
		s->guidance = where + ", tilted the other way";
	} else if (stop.targetPx > 0.0 && s->worstSigmaPx > stop.targetPx) {
		s->state = RigStatus::State::Collecting;
		s->message = fmt("the cameras' poses project %.3f px > %.3f px", s->worstSigmaPx, stop.targetPx);
		s->guidance = where + ", nearer, farther and tilted: " + s->message;
	} else {
		s->state = RigStatus::State::Done;
		s->message = fmt("the cameras' poses project within %.3f px at %.2f m", s->worstSigmaPx, s->distanceM);
	}
	if (s->state == RigStatus::State::Done)
		s->guidance.clear();
}

// While collecting: the instant to ask for, its outline in each camera, and its sentence.
void guideTo(const RigConfig &config, const RigCalibration &rig, const std::vector<RigInstant> &kept, RigStatus *s)
{
	if (s->state != RigStatus::State::Collecting)
		return;
	s->target = guideRig(config.pattern, rig, kept, s->cameras, s->distanceM, config.duplicatePx);
	if (!s->target.valid)
		return;
	const auto outlines = rigTargetOutlines(config.pattern, rig, s->target);
	for (size_t c = 0; c < s->cameras.size() && c < outlines.size(); ++c)
		s->cameras[c].targetOutline = outlines[c];
	s->guidance = rigTargetText(s->target, config.cameras) + " (" + s->message + ")";
}

} // namespace

void RigSession::solve()
{
	std::vector<RigInstant> kept;
	uint64_t gen;
	RigStatus s;
	std::shared_ptr<const RigCalibration> previous;
	std::vector<uint64_t> previousIds;
	{
		std::lock_guard lock(mutex_);
		kept = kept_;
		gen = generation_;
		s = status_;
		previous = rig_;
		previousIds = rigInstants_;
	}
	s.instants = kept.size();
	s.target = {};
	for (size_t c = 0; c < s.cameras.size(); ++c) {
		s.cameras[c].unpaired = pairer_.unpaired()[c];
		s.cameras[c].targetOutline.clear();
		s.cameras[c].keptOutlines = keptBoardOutlines(kept, c);
	}
	std::vector<CameraModel> start;
	std::vector<std::string> missing;
	for (size_t c = 0; c < config_.cameras.size(); ++c) {
		const auto cal = calibrationOf_(c);
		if (cal && cal->summary.usable)
			start.push_back(cal->model);
		else
			missing.push_back(config_.cameras[c]);
	}
	std::shared_ptr<const RigCalibration> rig;
	if (!missing.empty()) {
		s.state = RigStatus::State::Waiting;
		s.message = "waiting for the own calibration of " + joined(missing);
		s.guidance = "calibrate " + joined(missing) + " first (the rig starts from each camera's own calibration)";
	} else {
		const std::vector<RigView> views = rigViewsOf(kept);
		CalibrationError err;
		std::optional<RigCalibration> solved;
		const std::optional<RigWarmStart> warm =
			previous ? std::optional(warmStartFrom(*previous, previousIds, kept)) : std::nullopt;
		if (!views.empty())
			solved = calibrateRig(config_.pattern, start, views, {}, &err, warm ? &*warm : nullptr);
		if (solved) {
			rig = std::make_shared<const RigCalibration>(std::move(*solved));
			describeRig(*rig, config_.stop, &s);
			applyStopRule(config_, &s);
			guideTo(config_, *rig, kept, &s);
		} else {
			s.state = kept.size() < size_t(config_.stop.minInstants) ? RigStatus::State::Collecting
										 : RigStatus::State::Failed;
			s.message = views.empty() ? "no instant yet" : "the joint solve failed: " + err.message;
			if (views.empty() && pairer_.lastMissNs() >= 0)
				s.message += fmt(": the cameras' frames that show the board are %.1f ms apart or more, beyond "
						 "sync_tolerance_ms %.1f (clocks apart, or not triggered together?)",
						 double(pairer_.lastMissNs()) / 1e6, double(config_.syncToleranceNs) / 1e6);
			s.guidance = "hold the board still where " + joined(config_.cameras) + " all see it";
		}
	}
	{
		std::lock_guard lock(mutex_);
		if (gen != generation_)
			return; // discarded or reset meanwhile: solved again after the journal is rewritten
		status_ = s;
		if (rig) {
			rig_ = rig;
			rigInstants_.clear();
			for (const RigInstant &in : kept)
				rigInstants_.push_back(in.id);
		}
	}
	if (s.state == RigStatus::State::Done && config_.saveWhenDone && !config_.outputPath.empty() && s.saved.empty()) {
		std::string written, error;
		save("", &written, &error);
	}
	publish();
}

void RigSession::publish()
{
	if (sink_)
		sink_(status());
}

RigStatus RigSession::status() const
{
	std::lock_guard lock(mutex_);
	return status_;
}

std::vector<RigInstant> RigSession::instants() const
{
	std::lock_guard lock(mutex_);
	return kept_;
}

std::optional<RigCalibration> RigSession::calibration() const
{
	std::lock_guard lock(mutex_);
	if (!rig_)
		return std::nullopt;
	return *rig_;
}

bool RigSession::discard(uint64_t id)
{
	{
		std::lock_guard lock(mutex_);
		const auto it = std::find_if(kept_.begin(), kept_.end(), [&](const RigInstant &in) { return in.id == id; });
		if (it == kept_.end())
			return false;
		kept_.erase(it);
		status_.instants = kept_.size();
		generation_++;
		rewrite_ = true;
	}
	wake_.notify_one();
	return true;
}

void RigSession::reset()
{
	{
		std::lock_guard lock(mutex_);
		kept_.clear();
		rig_.reset();
		generation_++;
		status_.instants = 0;
		status_.rms.reset();
		status_.saved.clear();
		status_.target = {};
		for (RigCameraStatus &c : status_.cameras) {
			RigCameraStatus fresh;
			fresh.name = c.name;
			fresh.offered = c.offered;
			fresh.unpaired = c.unpaired;
			c = fresh;
		}
		rewrite_ = true;
	}
	wake_.notify_one();
}

int RigSession::save(const std::string &path, std::string *written, std::string *error)
{
	std::shared_ptr<const RigCalibration> rig;
	{
		std::lock_guard lock(mutex_);
		rig = rig_;
	}
	const std::string to = path.empty() ? config_.outputPath : path;
	if (!rig) {
		*error = "rig '" + config_.name + "' has no calibration yet";
		return -ENODATA;
	}
	if (to.empty()) {
		*error = "rig '" + config_.name + "' has no output configured";
		return -EINVAL;
	}
	std::vector<std::string> notes;
	if (!writeRigFiles(to, *rig, config_.cameras, &notes, error))
		return -EIO;
	*written = to;
	std::lock_guard lock(mutex_);
	status_.saved = to;
	return 0;
}

} // namespace calibd
