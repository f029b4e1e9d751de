#include "rig_hub.h"

#include <algorithm>

#include "pipeline.h"
#include "rig_session.h"

namespace calibd {

void RigHub::setCamera(const std::string &name, std::shared_ptr<Pipeline> pipeline)
{
	std::lock_guard lock(mutex_);
	if (pipeline)
		cameras_[name] = std::move(pipeline);
	else
		cameras_.erase(name);
}

void RigHub::addRig(std::shared_ptr<RigSession> rig)
{
	std::lock_guard lock(mutex_);
	rigs_.push_back(std::move(rig));
}

void RigHub::clearRigs()
{
	std::lock_guard lock(mutex_);
	rigs_.clear();
}

void RigHub::offer(const std::string &camera, const Detection &det) const
{
	std::vector<std::pair<std::shared_ptr<RigSession>, size_t>> to;
	{
		std::lock_guard lock(mutex_);
		for (const auto &rig : rigs_) {
			const auto &names = rig->config().cameras;
			if (const auto it = std::find(names.begin(), names.end(), camera); it != names.end())
				to.emplace_back(rig, size_t(it - names.begin()));
		}
	}
	for (const auto &[rig, index] : to)
		rig->offer(index, det);
}

namespace {

// A camera the rig can take no instant from while its pipeline is in `s`.
bool keepsRigWaiting(PipelineState s)
{
	return s == PipelineState::Idle || s == PipelineState::Opening || s == PipelineState::Reconnecting ||
	       s == PipelineState::Failed;
}

} // namespace

void RigHub::addCameraStates(RigStatus *s) const
{
	std::vector<std::shared_ptr<Pipeline>> pipelines;
	{
		std::lock_guard lock(mutex_);
		for (const RigCameraStatus &c : s->cameras) {
			const auto it = cameras_.find(c.name);
			pipelines.push_back(it == cameras_.end() ? nullptr : it->second);
		}
	}
	std::string attention;
	int waiting = 0;
	for (size_t i = 0; i < s->cameras.size(); ++i) {
		RigCameraStatus &c = s->cameras[i];
		c.pipelineState.reset();
		c.pipelineMessage.clear();
		std::string why;
		if (!pipelines[i]) {
			why = c.name + " is not running";
		} else {
			const Pipeline::Summary sum = pipelines[i]->summary();
			c.pipelineState = sum.state;
			c.pipelineMessage = sum.stateMessage;
			if (keepsRigWaiting(sum.state))
				why = c.name + " is " + pipelineStateName(sum.state) +
				      (sum.stateMessage.empty() ? "" : ": " + sum.stateMessage);
		}
		if (!why.empty())
			attention += (waiting++ ? "; " : "") + why;
	}
	// Instants already kept stay; the other cameras' pairs go on.
	s->attention = !waiting ? "" : attention + " (the rig's instants are kept; it goes on when " +
						 (waiting > 1 ? "they capture" : "it captures") + " again)";
}

std::optional<Calibration> RigHub::calibrationOf(const std::string &name) const
{
	std::shared_ptr<Pipeline> p;
	{
		std::lock_guard lock(mutex_);
		if (const auto it = cameras_.find(name); it != cameras_.end())
			p = it->second;
	}
	if (!p)
		return std::nullopt;
	return p->calibration();
}

std::function<void(const Detection &)> RigHub::feedFor(const std::string &name,
						       const std::vector<std::string> &rigCameras) const
{
	if (std::find(rigCameras.begin(), rigCameras.end(), name) == rigCameras.end())
		return nullptr;
	return [this, name](const Detection &det) { offer(name, det); };
}

} // namespace calibd
