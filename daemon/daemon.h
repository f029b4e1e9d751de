#pragma once

#include <chrono>
#include <deque>
#include <functional>
#include <future>
#include <list>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "config.h"
#include "detection_pool.h"
#include "control_server.h"
#include "live_stream.h"
#include "notify.h"
#include "pipeline.h"
#include "rig_hub.h"
#include "rig_session.h"
#include "web_server.h"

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
	struct Rig {
		RigConfigEntry config;
		std::shared_ptr<RigSession> session;
	};
	// A request from the web page, run on the loop like a control client's; the
	// web server's thread waits for `reply`.
	struct WebCall {
		nlohmann::json request;
		std::promise<nlohmann::json> reply;
	};
	// Posted from any thread to the loop: an event (client == 0), a deferred reply,
	// or a request from the web page (`web` set).
	struct Message {
		uint64_t client = 0;
		nlohmann::json payload;
		std::shared_ptr<WebCall> web;
	};

	int setup(std::string *error);
	void loop();
	void onSignal();
	void onTimer();
	void onMessages();
	void post(Message m);

	void startRigs();
	void shutdownRigs();
	void startCamera(const CameraConfig &config);
	void stopCamera(Camera &cam);
	void reload();
	void applyConfig(DaemonConfig next);
	void shutdownAll();
	std::string summary() const;
	void reapWorkers(bool all);

	// The web page (WebServer, LiveStream), when `http.listen` is set.
	int setupWeb(std::string *error);
	nlohmann::json webCall(nlohmann::json request, std::chrono::milliseconds timeout); // any thread
	void onWebCall(const std::shared_ptr<WebCall> &call);
	bool answerWebCall(uint64_t client, nlohmann::json reply);
	void publishCameras();
	void closeWeb();
	std::string webUrl() const;

	// One request being handled: who asked, and the camera it acts on (set when
	// the command needs one, see protocol::CommandSpec::needsCamera).
	struct Call {
		uint64_t client;
		Camera *camera;
		const protocol::Request &req;
	};
	using Outcome = ControlServer::Outcome;
	using Handler = Outcome (Daemon::*)(const Call &);
	// A handler for each of protocol::kCommands, in its order.
	struct Binding {
		protocol::Command command;
		Handler handler;
	};
	Outcome handle(uint64_t client, const PeerInfo &peer, const protocol::Request &req);
	Camera *selectCamera(const protocol::Request &req, nlohmann::json *error);
	Outcome cmdStatus(const Call &call);
	Outcome cmdStart(const Call &call);
	Outcome cmdStop(const Call &call);
	Outcome cmdCapture(const Call &call);
	Outcome cmdCalibrate(const Call &call);
	Outcome cmdSave(const Call &call);
	Outcome cmdReset(const Call &call);
	Outcome cmdViews(const Call &call);
	Outcome cmdDiscard(const Call &call);
	Outcome cmdSnapshot(const Call &call);
	Outcome cmdWatch(const Call &call);
	Outcome cmdReport(const Call &call);
	Outcome deferPicture(const Call &call, std::function<std::optional<std::vector<uint8_t>>()> draw,
			     const char *notReady);
	Outcome cmdWeb(const Call &call);
	Outcome cmdRig(const Call &call);
	Outcome cmdCheck(const Call &call);
	Outcome rigAction(Rig &rig, const std::string &action, const protocol::Request &req);
	Outcome rigCheck(const Call &call, Rig &rig);
	nlohmann::json rigsStatus() const;
	// Rig r's status with its cameras' pipeline states (RigHub::addCameraStates).
	RigStatus rigStatusOf(const RigSession &r) const;
	// Camera `name`'s pipeline event sink: each event, and after a change of its
	// state the status of each rig it is in (which names the cameras it waits for).
	Pipeline::EventSink cameraSink(const std::string &name);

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
	// Routes the cameras' still detections to the rigs; outlives both (the
	// pipelines and the rigs are shut down before it is cleared).
	std::shared_ptr<RigHub> rigHub_ = std::make_shared<RigHub>();
	// The cameras' shared detection threads (null: a thread per camera), made once
	// the signals are blocked (setup()); outlives the pipelines that use it.
	std::shared_ptr<DetectionPool> detectionPool_;
	std::vector<Rig> rigs_;
	std::vector<Camera> cameras_;
	std::list<std::future<void>> workers_; // deferred commands (calibrate) in flight

	// The web page. live_ and web_ are stopped before the pipelines (closeWeb()).
	std::string webToken_;
	std::unique_ptr<LiveStream> live_;
	std::unique_ptr<WebServer> web_;
	bool webClosed_ = false;               // under queueMutex_: no more web calls are queued
	uint64_t nextWebClient_ = 0;           // loop only; web calls' client ids (high bit set)
	std::map<uint64_t, std::shared_ptr<WebCall>> webPending_; // loop only: deferred web replies

	bool stopping_ = false;
	std::chrono::steady_clock::time_point started_;
	std::chrono::steady_clock::time_point lastWatchdog_;
	std::chrono::microseconds watchdogInterval_{ 0 }; // half of WATCHDOG_USEC
	std::chrono::microseconds tick_{ 0 };
	bool watchdogWarned_ = false;
};

} // namespace calibd
