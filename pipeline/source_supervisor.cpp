#include "source_supervisor.h"

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cstring>
#include <utility>

#include "source_factory.h"

namespace calibd {

SourceSupervisor::SourceSupervisor(std::string uri, std::string logName, Hooks hooks,
				   std::chrono::milliseconds recheck)
	: uri_(std::move(uri)), log_(logs::pipeline(), std::move(logName)), hooks_(std::move(hooks)), recheck_(recheck)
{
}

SourceSupervisor::~SourceSupervisor()
{
	stop();
}

void SourceSupervisor::setWanted(bool wanted)
{
	std::lock_guard lock(mutex_);
	wanted_ = wanted;
	cv_.notify_all();
}

bool SourceSupervisor::isOpen() const
{
	std::lock_guard lock(mutex_);
	return source_ != nullptr;
}

// One open at a time. The operator's stop may have come between the caller's
// decision to open and here: stop wins.
bool SourceSupervisor::claimOpen()
{
	std::unique_lock lock(mutex_);
	cv_.wait(lock, [this] { return !opening_; });
	if (!wanted_ || source_ || stop_)
		return false;
	opening_ = true;
	return true;
}

void SourceSupervisor::releaseOpen()
{
	std::lock_guard lock(mutex_);
	opening_ = false;
	cv_.notify_all();
}

int SourceSupervisor::open(std::string *error)
{
	if (!claimOpen())
		return 0;
	std::unique_ptr<FrameSource> src;
	int rc = openDevice(&src, error);
	if (rc == 0)
		rc = checkIdentity(*src, error);
	if (rc == 0)
		rc = startDevice(*src, error);
	std::string description;
	if (rc == 0) {
		description = src->describe();
		std::lock_guard lock(mutex_);
		source_ = std::move(src);
		failedAt_.reset();
	} else {
		if (src)
			src->close();
		std::lock_guard lock(mutex_);
		failedAt_ = std::chrono::steady_clock::now();
	}
	releaseOpen();
	if (rc == 0)
		hooks_.setState(State::Capturing, description);
	return rc;
}

int SourceSupervisor::openDevice(std::unique_ptr<FrameSource> *out, std::string *error)
{
	hooks_.setState(State::Opening, uri_);
	std::string err;
	auto src = hooks_.createSource ? hooks_.createSource(&err) : createFrameSource(uri_, &err);
	if (!src) {
		*error = err;
		return -EINVAL;
	}
	const int rc = src->open();
	if (rc < 0) {
		*error = src->lastError().empty() ? uri_ + ": " + std::strerror(-rc) : src->lastError();
		return rc;
	}
	*out = std::move(src);
	return 0;
}

// Only the first camera opened is taken; later opens must be the same camera.
int SourceSupervisor::checkIdentity(FrameSource &src, std::string *error)
{
	const SourceIdentity id = src.identity();
	bool first = false;
	{
		std::lock_guard lock(mutex_);
		if (info_.haveIdentity && !info_.identity.sameCamera(id)) {
			*error = "source " + uri_ + " is now another camera (" + id.key() + ", expected " +
				 info_.identity.key() + "); not resuming on it";
			return -ENODEV;
		}
		first = !info_.haveIdentity;
	}
	if (first && hooks_.onFirstIdentity)
		hooks_.onFirstIdentity(id);
	std::lock_guard lock(mutex_);
	info_.identity = id;
	info_.haveIdentity = true;
	return 0;
}

int SourceSupervisor::startDevice(FrameSource &src, std::string *error)
{
	if (hooks_.onSourceReady)
		hooks_.onSourceReady(src.isVideo(), src.isLossless());
	{
		// The solver reads these for a calibration's provenance.
		std::lock_guard lock(mutex_);
		info_.provenance = src.provenance();
		info_.description = src.describe();
	}
	const int rc = src.start(hooks_.onFrame,
				 [this](FrameSource::Event e, const std::string &m) { onSourceEvent(e, m); });
	if (rc < 0)
		*error = src.lastError().empty() ? uri_ + ": cannot start: " + std::strerror(-rc) : src.lastError();
	return rc;
}

void SourceSupervisor::close()
{
	std::shared_ptr<FrameSource> src;
	{
		// Waits for an open in progress, so that a `stop` cannot miss the source it makes.
		std::unique_lock lock(mutex_);
		cv_.wait(lock, [this] { return !opening_; });
		src = std::move(source_);
	}
	if (src) {
		src->stop();
		src->close();
	}
}

void SourceSupervisor::onSourceEvent(FrameSource::Event e, const std::string &message)
{
	switch (e) {
	case FrameSource::Event::EndOfStream:
		if (hooks_.onEndOfStream)
			hooks_.onEndOfStream();
		break;
	case FrameSource::Event::Disconnected: {
		// Logged with the state it leads to (reconnecting), by the loop.
		std::lock_guard lock(mutex_);
		disconnected_ = true;
		disconnectedBecause_ = message;
		cv_.notify_all();
		break;
	}
	case FrameSource::Event::Stall:
		log_.warn("source stalled: {}", message);
		if (hooks_.onWarning)
			hooks_.onWarning("stall", message);
		break;
	case FrameSource::Event::Error:
		log_.warn("source error: {}", message);
		if (hooks_.onWarning)
			hooks_.onWarning("error", message);
		break;
	}
}

void SourceSupervisor::startThread()
{
	thread_ = std::thread([this] { loop(); });
}

void SourceSupervisor::stop()
{
	{
		std::lock_guard lock(mutex_);
		stop_ = true;
		wanted_ = false;
		cv_.notify_all();
	}
	if (thread_.joinable())
		thread_.join();
	close();
}

SourceSupervisor::Info SourceSupervisor::info() const
{
	std::lock_guard lock(mutex_);
	return info_;
}

uint64_t SourceSupervisor::rounds() const
{
	std::lock_guard lock(mutex_);
	return rounds_;
}

std::optional<std::map<std::string, uint64_t>> SourceSupervisor::sourceCounters() const
{
	std::shared_ptr<FrameSource> src;
	{
		std::lock_guard lock(mutex_);
		src = source_;
	}
	if (!src)
		return std::nullopt;
	return src->counters();
}

// Keeps the source open while capture is wanted: retries a source that cannot
// be opened and reconnects one that went away, with back-off.
void SourceSupervisor::loop()
{
	using namespace std::chrono;
	auto backoff = milliseconds(500);
	std::unique_lock lock(mutex_);
	while (!stop_) {
		rounds_++;
		if (std::exchange(disconnected_, false)) {
			const std::string why = std::exchange(disconnectedBecause_, std::string());
			lock.unlock();
			close();
			hooks_.setState(State::Reconnecting, "device went away (" + why + "); waiting for it to come back");
			lock.lock();
			backoff = milliseconds(200);
		}
		if (wanted_ && !source_ && !opening_ && failedAt_) {
			// Someone else's open failed (the start's): retry after the back-off.
			const auto retryAt = *std::exchange(failedAt_, std::nullopt) + backoff;
			cv_.wait_until(lock, retryAt, [this] { return stop_; });
			continue;
		}
		if (wanted_ && !source_ && !opening_) {
			lock.unlock();
			std::string err;
			const int rc = open(&err);
			lock.lock();
			if (rc < 0) {
				failedAt_.reset();
				const State s = info_.haveIdentity ? State::Reconnecting : State::Failed;
				lock.unlock();
				hooks_.setState(s, err + " (retrying in " + std::to_string(backoff.count()) + " ms)");
				lock.lock();
				cv_.wait_for(lock, backoff, [this] { return stop_; });
				backoff = std::min(backoff * 2, milliseconds(10000));
				continue;
			}
			backoff = milliseconds(500);
		}
		cv_.wait_for(lock, recheck_, [this] { return stop_ || disconnected_; });
	}
}

} // namespace calibd
