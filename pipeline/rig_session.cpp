#include "rig_session.h"

#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstring>
#include <fstream>

#include <nlohmann/json.hpp>

#include "atomic_file.h"
#include "thread_priority.h"
#include "view_quality.h"

namespace calibd {

namespace {

constexpr int64_t kMinHorizonNs = 500000000; // detections of two cameras may run this far apart

nlohmann::json instantToJson(const RigInstant &in, const std::vector<std::string> &names)
{
	nlohmann::json views = nlohmann::json::array();
	for (size_t c = 0; c < in.views.size() && c < names.size(); ++c) {
		if (!in.views[c])
			continue;
		const View &v = *in.views[c];
		std::vector<float> xy;
		for (const cv::Point2f &p : v.corners) {
			xy.push_back(p.x);
			xy.push_back(p.y);
		}
		views.push_back({ { "camera", names[c] }, { "frame", v.frameName }, { "t", v.timestampNs },
				  { "size", { v.imageSize.width, v.imageSize.height } }, { "corners", xy },
				  { "ids", v.ids } });
	}
	return { { "id", in.id }, { "t", in.timestampNs }, { "views", views } };
}

// One view of a journal line; false when it is not one of this rig's cameras or malformed.
bool viewFromJson(const nlohmann::json &j, const std::vector<std::string> &names, size_t *camera, View *v)
{
	const auto it = std::find(names.begin(), names.end(), j.at("camera").get<std::string>());
	if (it == names.end())
		return false;
	*camera = size_t(it - names.begin());
	v->frameName = j.at("frame").get<std::string>();
	v->timestampNs = j.at("t").get<int64_t>();
	const auto size = j.at("size").get<std::vector<int>>();
	const auto xy = j.at("corners").get<std::vector<float>>();
	v->ids = j.at("ids").get<std::vector<int>>();
	if (size.size() != 2 || size[0] <= 0 || size[1] <= 0 || xy.size() % 2 || xy.size() < 8 ||
	    (!v->ids.empty() && v->ids.size() * 2 != xy.size()))
		return false;
	v->imageSize = { size[0], size[1] };
	for (size_t k = 0; k + 1 < xy.size(); k += 2)
		v->corners.emplace_back(xy[k], xy[k + 1]);
	return true;
}

// A journal line as an instant; false for a line that is not one (a torn last line).
bool instantFromJson(const std::string &line, const std::vector<std::string> &names, RigInstant *in)
{
	const nlohmann::json j = nlohmann::json::parse(line, nullptr, false);
	if (!j.is_object())
		return false;
	try {
		in->id = j.at("id").get<uint64_t>();
		in->timestampNs = j.at("t").get<int64_t>();
		in->views.assign(names.size(), std::nullopt);
		int seen = 0;
		for (const auto &jv : j.at("views")) {
			size_t c;
			View v;
			if (viewFromJson(jv, names, &c, &v)) {
				in->views[c] = std::move(v);
				seen++;
			}
		}
		return seen >= 2;
	} catch (const nlohmann::json::exception &) {
		return false;
	}
}

int appendLine(const std::string &path, const std::string &line, std::string *error)
{
	const int fd = ::open(path.c_str(), O_WRONLY | O_CREAT | O_APPEND | O_CLOEXEC, 0644);
	if (fd < 0) {
		*error = path + ": " + std::strerror(errno);
		return -errno;
	}
	const std::string data = line + "\n";
	const ssize_t n = ::write(fd, data.data(), data.size());
	const int err = n < 0 ? errno : n != ssize_t(data.size()) ? ENOSPC : ::fdatasync(fd) < 0 ? errno : 0;
	::close(fd);
	if (err)
		*error = path + ": " + std::strerror(err);
	return -err;
}

} // namespace

const char *rigStateName(RigStatus::State s)
{
	switch (s) {
	case RigStatus::State::Waiting:
		return "waiting";
	case RigStatus::State::Collecting:
		return "collecting";
	case RigStatus::State::Done:
		return "done";
	case RigStatus::State::Failed:
		return "failed";
	}
	return "waiting";
}

bool RigStopOptions::isValid(std::string *why) const
{
	if (!(targetPx >= 0.0) || !std::isfinite(targetPx))
		*why = "target_uncertainty_px: must be a number >= 0";
	else if (!(distanceM >= 0.0) || !std::isfinite(distanceM))
		*why = "distance_m: must be a number >= 0";
	else if (minInstants < 2)
		*why = "min_instants: must be at least 2";
	else if (maxInstants < minInstants)
		*why = "max_instants: must be at least min_instants";
	else
		return true;
	return false;
}

RigSession::RigSession(RigConfig config, CalibrationOf calibrationOf, Sink sink)
	: config_(std::move(config)), calibrationOf_(std::move(calibrationOf)), sink_(std::move(sink)),
	  pairer_(config_.cameras.size(), config_.syncToleranceNs,
		  std::max(kMinHorizonNs, 4 * config_.syncToleranceNs))
{
	status_.name = config_.name;
	status_.targetPx = config_.stop.targetPx;
	status_.cameras.resize(config_.cameras.size());
	for (size_t c = 0; c < config_.cameras.size(); ++c)
		status_.cameras[c].name = config_.cameras[c];
	status_.message = "waiting for the cameras' own calibrations";
}

RigSession::~RigSession()
{
	shutdown();
}

std::string RigSession::journalPath() const
{
	return config_.stateDir.empty() ? std::string() : config_.stateDir + "/rig-" + config_.name + ".jsonl";
}

int RigSession::start(std::string *error)
{
	if (const std::string path = journalPath(); !path.empty()) {
		std::ifstream in(path);
		std::string line;
		int torn = 0;
		while (std::getline(in, line)) {
			RigInstant instant;
			if (instantFromJson(line, config_.cameras, &instant)) {
				nextId_ = std::max(nextId_, instant.id + 1);
				kept_.push_back(std::move(instant));
			} else if (!line.empty()) {
				torn++;
			}
		}
		if (torn) // rewritten without them, on the session's thread
			rewrite_ = true;
		(void)error;
	}
	status_.instants = kept_.size();
	thread_ = std::thread([this] {
		lowerThisThreadPriority(); // its solves wait behind the capture threads
		run();
	});
	return 0;
}

void RigSession::shutdown()
{
	{
		std::lock_guard lock(mutex_);
		stop_ = true;
	}
	wake_.notify_all();
	if (thread_.joinable())
		thread_.join();
}

void RigSession::offer(size_t camera, const Detection &det)
{
	if (camera >= config_.cameras.size() || !det.found)
		return;
	{
		std::lock_guard lock(mutex_);
		if (stop_ || queue_.size() > 256) // far behind: the newest frames are worth more
			return;
		queue_.push_back({ camera, det });
	}
	wake_.notify_one();
}

void RigSession::finish()
{
	std::unique_lock lock(mutex_);
	const uint64_t ticket = ++flushAsked_;
	wake_.notify_one();
	finished_.wait(lock, [&] { return flushDone_ >= ticket || stop_; });
}

void RigSession::run()
{
	bool solveAtStart = true;
	for (;;) {
		std::deque<Offer> offers;
		bool flush, rewrite;
		uint64_t flushTicket;
		{
			std::unique_lock lock(mutex_);
			wake_.wait_for(lock, std::chrono::seconds(1), [&] {
				return stop_ || !queue_.empty() || flushAsked_ > flushDone_ || rewrite_;
			});
			if (stop_)
				break;
			offers.swap(queue_);
			flushTicket = flushAsked_;
			flush = flushAsked_ > flushDone_;
			rewrite = std::exchange(rewrite_, false);
		}
		if (rewrite)
			rewriteJournal();
		takeOffers(&offers);
		if (flush)
			for (const auto &g : pairer_.flush())
				consider(g);
		const bool waiting = status().state == RigStatus::State::Waiting;
		if (flush || solveAtStart || rewrite || (waiting && !instants().empty()))
			solve();
		solveAtStart = false;
		if (flush) {
			std::lock_guard lock(mutex_);
			flushDone_ = flushTicket;
			finished_.notify_all();
		}
	}
	std::lock_guard lock(mutex_);
	finished_.notify_all();
}

void RigSession::takeOffers(std::deque<Offer> *offers)
{
	for (Offer &o : *offers) {
		const uint64_t token = nextToken_++;
		const int64_t t = o.det.timestampNs;
		{
			std::lock_guard lock(mutex_);
			status_.cameras[o.camera].offered++;
		}
		buffered_.push_back(std::move(o.det));
		for (const auto &g : pairer_.offer(int(o.camera), t, token))
			consider(g);
	}
	// Frames the pairer has let go (paired or not) are older than its horizon.
	while (buffered_.size() > kBuffered) {
		buffered_.pop_front();
		bufferedBase_++;
	}
}

void RigSession::consider(const StreamPairer::Group &group)
{
	RigInstant in;
	in.views.assign(config_.cameras.size(), std::nullopt);
	in.timestampNs = group.front().timestampNs;
	for (const auto &o : group) {
		if (o.token < bufferedBase_ || o.token - bufferedBase_ >= buffered_.size())
			continue;
		const Detection &d = buffered_[o.token - bufferedBase_];
		View v;
		v.frameName = d.frameName;
		v.sequence = d.sequence;
		v.timestampNs = d.timestampNs;
		v.imageSize = d.imageSize;
		v.corners = d.corners;
		v.ids = d.ids;
		v.cornerCovariance = d.cornerCovariance;
		v.reason = "rig";
		in.views[size_t(o.camera)] = std::move(v);
	}
	if (std::count_if(in.views.begin(), in.views.end(), [](const auto &v) { return v.has_value(); }) < 2)
		return;
	if (duplicate(in)) {
		std::lock_guard lock(mutex_);
		status_.duplicates++;
		return;
	}
	keep(std::move(in));
}

bool RigSession::duplicate(const RigInstant &in) const
{
	std::lock_guard lock(mutex_);
	if (kept_.size() >= size_t(config_.stop.maxInstants))
		return true;
	for (const RigInstant &k : kept_) {
		bool same = true;
		for (size_t c = 0; c < in.views.size() && same; ++c) {
			if (!in.views[c])
				continue;
			same = k.views[c] && meanCornerDistance(in.views[c]->corners, in.views[c]->ids, k.views[c]->corners,
								k.views[c]->ids) < config_.duplicatePx;
		}
		if (same)
			return true;
	}
	return false;
}

void RigSession::keep(RigInstant in)
{
	{
		std::lock_guard lock(mutex_);
		in.id = nextId_++;
	}
	std::string error;
	if (const std::string path = journalPath(); !path.empty())
		appendLine(path, instantToJson(in, config_.cameras).dump(), &error);
	{
		std::lock_guard lock(mutex_);
		status_.persistError = error;
		kept_.push_back(std::move(in));
		status_.instants = kept_.size();
	}
	solve();
}

void RigSession::rewriteJournal()
{
	const std::string path = journalPath();
	if (path.empty())
		return;
	std::string text, error;
	for (const RigInstant &in : instants())
		text += instantToJson(in, config_.cameras).dump() + "\n";
	writeFileAtomic(path, text, &error);
	std::lock_guard lock(mutex_);
	status_.persistError = error;
}

} // namespace calibd
