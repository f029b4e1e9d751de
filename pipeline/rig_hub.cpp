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
