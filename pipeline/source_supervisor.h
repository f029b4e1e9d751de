#pragma once

#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>

#include "component_log.h"
#include "frame_source.h"

namespace calibd {

// Opens one camera's FrameSource, keeps it open while capture is wanted (a
// thread that retries a source that cannot be opened and reconnects one that
// went away, with back-off, only onto the same camera), and knows what was
// opened: identity, description, provenance. One lock, never held over a call
// into the driver: an open in progress is a flag that close() waits for, and
// sourceCounters() takes a share of the open source under the lock and asks it
// for its counters after letting go.
class SourceSupervisor {
public:
	enum class State { Opening, Capturing, Reconnecting, Failed };

	// Called on the thread that opens (the caller of open(), or the supervisor's);
	// onFrame and onEndOfStream on the driver's thread.
	struct Hooks {
		std::function<void(State, const std::string &message)> setState;
		// The first camera opened in this run, before its frames flow.
		std::function<void(const SourceIdentity &)> onFirstIdentity;
		// A source is about to start delivering.
		std::function<void(bool isVideo, bool isLossless)> onSourceReady;
		FrameSource::FrameCallback onFrame;
		std::function<void()> onEndOfStream;
		// A stall or an error the source reported ("stall" / "error", message).
		std::function<void(const std::string &kind, const std::string &message)> onWarning;
		// Makes the source (empty: createFrameSource() on the URI).
		std::function<std::unique_ptr<FrameSource>(std::string *error)> createSource;
	};

	// What the open source said about itself.
	struct Info {
		bool haveIdentity = false;
		SourceIdentity identity; // of the first camera opened; later opens must match it
		std::string description;
		std::map<std::string, std::string> provenance; // FrameSource::provenance()
	};

	// `recheck`: how often the loop looks at what is wanted when nothing wakes it.
	SourceSupervisor(std::string uri, std::string logName, Hooks hooks,
			 std::chrono::milliseconds recheck = std::chrono::seconds(1));
	SourceSupervisor(const SourceSupervisor &) = delete;
	SourceSupervisor &operator=(const SourceSupervisor &) = delete;
	~SourceSupervisor(); // stop()

	void setWanted(bool wanted); // the operator's start/stop
	// Opens and starts the source unless it is open or capture is not wanted.
	// Returns 0 or -errno (message in *error).
	int open(std::string *error);
	void close(); // waits for an open in progress
	bool isOpen() const;

	void startThread(); // the retry/reconnect loop (not in one-shot runs)
	void stop();        // ends the loop and closes the source; idempotent

	Info info() const;
	// How many times the loop has looked at what is wanted (for tests to wait on).
	uint64_t rounds() const;
	// The open source's counters (none when closed). The call may overlap a
	// close() on another thread, which the drivers' counters allow (atomics that
	// stay valid after stop); the source lives until the call is done.
	std::optional<std::map<std::string, uint64_t>> sourceCounters() const;

private:
	void onSourceEvent(FrameSource::Event e, const std::string &message);
	void loop();
	bool claimOpen();   // under no lock: takes mutex_
	void releaseOpen(); // under no lock: takes mutex_
	int openDevice(std::unique_ptr<FrameSource> *out, std::string *error);
	int checkIdentity(FrameSource &src, std::string *error);
	int startDevice(FrameSource &src, std::string *error);

	const std::string uri_;
	const logs::CameraLog log_;
	const Hooks hooks_;
	const std::chrono::milliseconds recheck_;

	mutable std::mutex mutex_;
	std::condition_variable cv_;
	bool wanted_ = false;
	bool opening_ = false;
	bool disconnected_ = false;
	std::string disconnectedBecause_; // the source's message, for the reconnecting state
	bool stop_ = false;
	uint64_t rounds_ = 0;
	// When an open failed, so that the loop's first retry waits its back-off
	// from then (a failed start is not retried at once); empty once waited for.
	std::optional<std::chrono::steady_clock::time_point> failedAt_;
	std::shared_ptr<FrameSource> source_; // shared out only to sourceCounters()
	Info info_;
	std::thread thread_;
};

} // namespace calibd
