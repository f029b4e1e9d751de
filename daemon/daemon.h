#pragma once

#include <chrono>
#include <deque>
#include <future>
#include <list>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "config.h"
#include "control_server.h"
#include "notify.h"
#include "pipeline.h"

namespace calibd {

// The daemon: one event loop thread (epoll over the control socket, a signalfd
// for SIGTERM/SIGINT/SIGHUP, a timerfd for the watchdog and housekeeping and an
// eventfd that pipelines' threads use to hand over events), one Pipeline per
// camera. Pipelines never call into the loop; they queue JSON events.
//
// Members are declared in dependency order: the message queue outlives the
// pipelines that post to it, the pipelines outlive nothing that refers to them.
class Daemon {
public:
	// `config.path` non-empty: SIGHUP reloads from there.
	explicit Daemon(DaemonConfig config);
	Daemon(const Daemon &) = delete;
	Daemon &operator=(const Daemon &) = delete;
	~Daemon();

	// Runs until SIGTERM/SIGINT. Returns the process exit code (0 on a clean stop).
	int run();

private:
	struct Camera {
		CameraConfig config;
		std::shared_ptr<Pipeline> pipeline;
		std::string lastState;
	};
	// Posted from any thread to the loop: an event (client == 0) or a deferred reply.
	struct Message {
		uint64_t client = 0;
		nlohmann::json payload;
	};

	int setup(std::string *error);
	void loop();
	void onSignal();
	void onTimer();
	void onMessages();
	void post(Message m);

	void startCamera(const CameraConfig &config);
	void stopCamera(Camera &cam);
	void reload();
	void applyConfig(DaemonConfig next);
	void shutdownAll();
	std::string summary() const;
	void reapWorkers(bool all);

	using Outcome = ControlServer::Outcome;
	Outcome handle(uint64_t client, const PeerInfo &peer, const protocol::Request &req);
	Camera *selectCamera(const protocol::Request &req, nlohmann::json *error);
	Outcome cmdStatus(const protocol::Request &req);
	Outcome cmdStart(Camera &cam, const protocol::Request &req);
	Outcome cmdStop(Camera &cam, const protocol::Request &req);
	Outcome cmdCapture(Camera &cam, const protocol::Request &req);
	Outcome cmdCalibrate(uint64_t client, Camera &cam, const protocol::Request &req);
	Outcome cmdSave(Camera &cam, const protocol::Request &req);
	Outcome cmdReset(Camera &cam, const protocol::Request &req);
	Outcome cmdViews(Camera &cam, const protocol::Request &req);
	Outcome cmdDiscard(Camera &cam, const protocol::Request &req);
	Outcome cmdSnapshot(Camera &cam, const protocol::Request &req);
	Outcome cmdWatch(const protocol::Request &req);

	DaemonConfig config_;
	Notifier notifier_;

	std::mutex queueMutex_;
	std::deque<Message> queue_;
	uint64_t droppedEvents_ = 0;
	UniqueFd eventFd_;
	UniqueFd signalFd_;
	UniqueFd timerFd_;
	UniqueFd epoll_;

	std::unique_ptr<ControlServer> server_;
	std::vector<Camera> cameras_;
	std::list<std::future<void>> workers_; // deferred commands (calibrate) in flight

	bool stopping_ = false;
	std::chrono::steady_clock::time_point started_;
	std::chrono::steady_clock::time_point lastWatchdog_;
	std::chrono::microseconds watchdogInterval_{ 0 }; // half of WATCHDOG_USEC
	std::chrono::microseconds tick_{ 0 };
	bool watchdogWarned_ = false;
};

} // namespace calibd
