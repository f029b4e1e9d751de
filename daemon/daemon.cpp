#include "daemon.h"

#include <algorithm>
#include <array>
#include <cerrno>
#include <csignal>
#include <cstring>
#include <grp.h>
#include <sys/epoll.h>
#include <sys/eventfd.h>
#include <sys/signalfd.h>
#include <sys/timerfd.h>
#include <unistd.h>

#include "atomic_file.h"
#include "calibd_version.h"
#include "component_log.h"
#include "control_replies.h"
#include "logging.h"
#include "protocol_payloads.h"

namespace calibd {

namespace {

std::string joinNames(const std::vector<std::string> &names)
{
	std::string s;
	for (const std::string &n : names)
		s += (s.empty() ? "" : ", ") + n;
	return s;
}

enum LoopSource : uint32_t { kSignal = 1, kTimer, kMessages, kServer };
constexpr size_t kMaxQueuedEvents = 10000;
constexpr auto kTick = std::chrono::milliseconds(500);
constexpr size_t kMaxWorkers = 8; // deferred commands in flight (pictures refuse more)

using protocol::errorReply;
using protocol::okReply;
namespace code = protocol::code;

int addToEpoll(int epfd, int fd, uint32_t tag)
{
	epoll_event ev{};
	ev.events = EPOLLIN;
	ev.data.u32 = tag;
	return epoll_ctl(epfd, EPOLL_CTL_ADD, fd, &ev) < 0 ? -errno : 0;
}

std::optional<gid_t> lookupGroup(const std::string &name, std::string *error)
{
	if (name.empty())
		return std::nullopt;
	std::vector<char> buf(16384);
	group gr{};
	group *result = nullptr;
	const int ret = getgrnam_r(name.c_str(), &gr, buf.data(), buf.size(), &result);
	if (ret != 0 || !result) {
		*error = "socket group '" + name + "' does not exist" + (ret ? std::string(": ") + std::strerror(ret) : "");
		return std::nullopt;
	}
	return result->gr_gid;
}

} // namespace

Daemon::Daemon(DaemonConfig config)
	: config_(std::move(config))
{
}

Daemon::~Daemon()
{
	shutdownAll();
}

void Daemon::post(Message m)
{
	{
		std::lock_guard lock(queueMutex_);
		if (m.client == 0 && queue_.size() >= kMaxQueuedEvents) {
			droppedEvents_++;
			return;
		}
		queue_.push_back(std::move(m));
	}
	const uint64_t one = 1;
	[[maybe_unused]] ssize_t n = ::write(eventFd_.get(), &one, sizeof(one));
}

int Daemon::setup(std::string *error)
{
	// Signals arrive through the signalfd only: block them before any thread exists
	// so that every pipeline thread inherits the mask.
	sigset_t mask;
	sigemptyset(&mask);
	sigaddset(&mask, SIGTERM);
	sigaddset(&mask, SIGINT);
	sigaddset(&mask, SIGHUP);
	pthread_sigmask(SIG_BLOCK, &mask, nullptr);
	std::signal(SIGPIPE, SIG_IGN);

	signalFd_.reset(signalfd(-1, &mask, SFD_NONBLOCK | SFD_CLOEXEC));
	eventFd_.reset(eventfd(0, EFD_NONBLOCK | EFD_CLOEXEC));
	timerFd_.reset(timerfd_create(CLOCK_MONOTONIC, TFD_NONBLOCK | TFD_CLOEXEC));
	epoll_.reset(epoll_create1(EPOLL_CLOEXEC));
	if (!signalFd_.isValid() || !eventFd_.isValid() || !timerFd_.isValid() || !epoll_.isValid()) {
		*error = std::string("cannot create the event loop: ") + std::strerror(errno);
		return -errno;
	}

	// Housekeeping every 500 ms; the watchdog is fed at about half its interval,
	// checked four times per interval so that timer jitter cannot stretch a period.
	tick_ = std::chrono::duration_cast<std::chrono::microseconds>(kTick);
	watchdogInterval_ = std::chrono::microseconds(notifier_.watchdogUsec() / 2);
	if (watchdogInterval_.count() > 0 && watchdogInterval_ / 2 < tick_)
		tick_ = watchdogInterval_ / 2;
	const auto tick = tick_;
	itimerspec its{};
	its.it_interval.tv_sec = tick.count() / 1000000;
	its.it_interval.tv_nsec = (tick.count() % 1000000) * 1000;
	its.it_value = its.it_interval;
	timerfd_settime(timerFd_.get(), 0, &its, nullptr);

	std::string why;
	const std::optional<gid_t> group = lookupGroup(config_.socketGroup, &why);
	if (!config_.socketGroup.empty() && !group) {
		*error = why;
		return -EINVAL;
	}
	// The page is up before the control socket, so whoever sees the socket can use the page.
	if (config_.http.listen && setupWeb(error) < 0)
		return -EINVAL;
	ControlServer::Options opts;
	opts.socketPath = config_.socketPath;
	opts.group = group;
	opts.maxClients = size_t(config_.maxClients);
	opts.idleTimeout = std::chrono::seconds(config_.idleTimeoutSec);
	server_ = std::make_unique<ControlServer>(
		opts, [this](uint64_t client, const PeerInfo &peer, const protocol::Request &req) {
			return handle(client, peer, req);
		});
	int inherited = Notifier::listenFd(&why);
	if (inherited < 0 && inherited != -ENOENT) {
		*error = why;
		return inherited;
	}
	int ret = server_->listen(inherited >= 0 ? inherited : -1, error);
	if (ret < 0)
		return ret;
	if (inherited >= 0)
		logs::socket().info("listening on the socket systemd passed (fd {})", inherited);
	else
		logs::socket().info("listening on {}", config_.socketPath);

	if (addToEpoll(epoll_.get(), signalFd_.get(), kSignal) < 0 ||
	    addToEpoll(epoll_.get(), timerFd_.get(), kTimer) < 0 ||
	    addToEpoll(epoll_.get(), eventFd_.get(), kMessages) < 0 ||
	    addToEpoll(epoll_.get(), server_->fd(), kServer) < 0) {
		*error = std::string("epoll_ctl: ") + std::strerror(errno);
		return -errno;
	}
	return 0;
}

int Daemon::run()
{
	started_ = std::chrono::steady_clock::now();
	lastWatchdog_ = started_;
	std::string error;
	if (setup(&error) < 0) {
		logs::daemon().critical("{}", error);
		return 1;
	}
	// Its threads inherit the signal mask setup() set: made before it, they would
	// take a SIGTERM the signalfd never sees, and it would kill calibd.
	if (config_.detectionThreads > 0)
		detectionPool_ = std::make_shared<DetectionPool>(config_.detectionThreads);
	startRigs();
	for (const CameraConfig &c : config_.cameras)
		startCamera(c);
	publishCameras();
	notifier_.ready(summary());
	if (watchdogInterval_.count() > 0 && std::all_of(cameras_.begin(), cameras_.end(), [](const Camera &c) {
		    return c.pipeline->healthy();
	    }))
		notifier_.watchdog();
	logs::daemon().info("calibd {} running with {} camera(s)", CALIBD_VERSION, cameras_.size());

	loop();

	const auto t0 = std::chrono::steady_clock::now();
	notifier_.stopping();
	shutdownAll();
	const auto spent = std::chrono::steady_clock::now() - t0;
	logs::daemon().info("stopped in {} ms", std::chrono::duration_cast<std::chrono::milliseconds>(spent).count());
	return 0;
}

void Daemon::loop()
{
	while (!stopping_) {
		epoll_event evs[8];
		const int n = epoll_wait(epoll_.get(), evs, 8, -1);
		if (n < 0) {
			if (errno == EINTR)
				continue;
			logs::daemon().critical("epoll_wait: {}", std::strerror(errno));
			return;
		}
		for (int i = 0; i < n && !stopping_; ++i) {
			switch (evs[i].data.u32) {
			case kSignal: onSignal(); break;
			case kTimer: onTimer(); break;
			case kMessages: onMessages(); break;
			case kServer: server_->dispatch(); break;
			}
		}
	}
}

void Daemon::onSignal()
{
	signalfd_siginfo si{};
	while (::read(signalFd_.get(), &si, sizeof(si)) == ssize_t(sizeof(si))) {
		if (si.ssi_signo == SIGHUP) {
			reload();
		} else {
			logs::daemon().info("{}: stopping", strsignal(int(si.ssi_signo)));
			stopping_ = true;
		}
	}
}

void Daemon::onTimer()
{
	uint64_t expirations = 0;
	[[maybe_unused]] ssize_t n = ::read(timerFd_.get(), &expirations, sizeof(expirations));
	const auto now = std::chrono::steady_clock::now();
	server_->tick(now);
	reapWorkers(false);

	if (watchdogInterval_.count() > 0 && now - lastWatchdog_ + tick_ / 2 >= watchdogInterval_) {
		std::string sick;
		for (const Camera &c : cameras_)
			if (!c.pipeline->healthy())
				sick += (sick.empty() ? "" : ", ") + c.config.pipeline.name;
		if (sick.empty()) {
			notifier_.watchdog();
			lastWatchdog_ = now;
			watchdogWarned_ = false;
		} else if (!watchdogWarned_) {
			logs::daemon().error("not feeding the watchdog: pipeline(s) {} are stuck", sick);
			watchdogWarned_ = true;
		}
	}
	notifier_.status(summary());
}

void Daemon::onMessages()
{
	uint64_t count = 0;
	[[maybe_unused]] ssize_t n = ::read(eventFd_.get(), &count, sizeof(count));
	std::deque<Message> batch;
	uint64_t dropped = 0;
	{
		std::lock_guard lock(queueMutex_);
		batch.swap(queue_);
		std::swap(dropped, droppedEvents_);
	}
	if (dropped)
		logs::daemon().warn("{} pipeline events dropped (the loop fell behind)", dropped);
	for (Message &m : batch) {
		if (m.web) {
			onWebCall(m.web);
			continue;
		}
		if (m.client) {
			if (!answerWebCall(m.client, m.payload))
				server_->reply(m.client, std::move(m.payload));
			continue;
		}
		nlohmann::json &e = m.payload;
		const std::string event = e.value("event", "");
		if (event == protocol::event::kState || event == protocol::event::kViewAccepted ||
		    event == protocol::event::kCalibration)
			logs::daemon().debug("event {}", e.dump());
		server_->broadcast(e);
	}
}

// The rigs of the config, before the cameras that feed them. Their journals are
// read here; a rig's set of cameras changes only at a restart.
void Daemon::startRigs()
{
	for (const RigConfigEntry &entry : config_.rigs) {
		const std::vector<std::string> names = entry.rig.cameras;
		auto session = std::make_shared<RigSession>(
			entry.rig, [hub = rigHub_, names](size_t c) { return hub->calibrationOf(names.at(c)); },
			[this, hub = rigHub_, ref = names.front()](const RigStatus &st) {
				RigStatus withCameras = st;
				hub->addCameraStates(&withCameras);
				post(Message{ 0, protocol::rigEvent(withCameras, ref), nullptr });
			});
		std::string error;
		if (session->start(&error) < 0)
			logs::daemon().error("rig '{}': {}", entry.rig.name, error);
		logs::daemon().info("rig '{}': {} with {} instant(s) from the journal", entry.rig.name,
				    joinNames(names), session->instants().size());
		rigHub_->addRig(session);
		rigs_.push_back({ entry, std::move(session) });
	}
}

void Daemon::shutdownRigs()
{
	for (Rig &r : rigs_)
		r.session->shutdown();
	rigHub_->clearRigs();
	rigs_.clear();
}

void Daemon::startCamera(const CameraConfig &config)
{
	Camera cam;
	cam.config = config;
	const std::string name = config.pipeline.name;
	std::vector<std::string> rigCameras;
	for (const Rig &r : rigs_)
		rigCameras.insert(rigCameras.end(), r.config.rig.cameras.begin(), r.config.rig.cameras.end());
	PipelineConfig pc = config.pipeline;
	pc.onStillDetection = rigHub_->feedFor(name, rigCameras);
	pc.detectionPool = detectionPool_;
	cam.pipeline = std::make_shared<Pipeline>(pc, cameraSink(name));
	rigHub_->setCamera(name, cam.pipeline);
	std::string error;
	// A source that does not open is the pipeline's to log (it keeps retrying).
	cam.pipeline->start(config.pipeline.autoStart, &error);
	cameras_.push_back(std::move(cam));
}

void Daemon::stopCamera(Camera &cam)
{
	logs::CameraLog(logs::daemon(), cam.config.pipeline.name).info("stopping");
	cam.pipeline->shutdown();
	rigHub_->setCamera(cam.config.pipeline.name, nullptr);
}

void Daemon::shutdownAll()
{
	closeWeb();
	for (Camera &c : cameras_)
		c.pipeline->stopCapture();
	// Pipelines stop in parallel: each cancels its solve and joins its threads.
	std::vector<std::future<void>> stops;
	for (Camera &c : cameras_)
		stops.push_back(std::async(std::launch::async, [p = c.pipeline] { p->shutdown(); }));
	for (auto &f : stops)
		f.wait();
	reapWorkers(true);
	shutdownRigs();
	for (const Camera &c : cameras_)
		rigHub_->setCamera(c.config.pipeline.name, nullptr);
	cameras_.clear();
	detectionPool_.reset();
	server_.reset();
}

void Daemon::reapWorkers(bool all)
{
	for (auto it = workers_.begin(); it != workers_.end();) {
		if (all || it->wait_for(std::chrono::seconds(0)) == std::future_status::ready) {
			it->wait();
			it = workers_.erase(it);
		} else {
			++it;
		}
	}
}

void Daemon::reload()
{
	if (config_.path.empty()) {
		logs::daemon().warn("SIGHUP: cameras come from the command line; nothing to reload");
		return;
	}
	notifier_.reloading();
	DaemonConfig next;
	std::string error;
	if (loadConfigFile(config_.path, &next, &error) < 0) {
		logs::daemon().error("reload failed, keeping the running configuration:\n{}", error);
		notifier_.reloaded(summary());
		return;
	}
	applyConfig(std::move(next));
	notifier_.reloaded(summary());
}

void Daemon::applyConfig(DaemonConfig next)
{
	if (next.socketPath != config_.socketPath)
		logs::daemon().warn("reload: the socket path changes only on restart (keeping {})", config_.socketPath);
	const auto listenText = [](const HttpConfig &h) { return h.listen ? h.listen->text() : std::string("off"); };
	if (listenText(next.http) != listenText(config_.http) || next.http.fps != config_.http.fps ||
	    next.http.width != config_.http.width || next.http.maxStreams != config_.http.maxStreams)
		logs::daemon().warn("reload: the web page's settings change only on restart (keeping {})",
			            listenText(config_.http));
	std::string why;
	const std::optional<gid_t> group = lookupGroup(next.socketGroup, &why);
	if (!next.socketGroup.empty() && !group) {
		logs::daemon().error("reload failed, keeping the running configuration: {}", why);
		return;
	}
	server_->setGroup(group);
	server_->setLimits(size_t(next.maxClients), std::chrono::seconds(next.idleTimeoutSec));
	setLogLevels(next.logLevel, next.componentLogLevels);
	std::string rigsNow, rigsNext;
	for (const Rig &r : rigs_)
		rigsNow += r.config.fingerprint;
	for (const RigConfigEntry &r : next.rigs)
		rigsNext += r.fingerprint;
	if (rigsNow != rigsNext)
		logs::daemon().warn("reload: rigs change only on restart (keeping the running ones)");
	if (next.detectionThreads != config_.detectionThreads)
		logs::daemon().warn("reload: detection_threads changes only on restart (keeping {})",
			            config_.detectionThreads);

	std::vector<Camera> kept;
	for (Camera &c : cameras_) {
		const CameraConfig *n = next.camera(c.config.pipeline.name);
		if (n && n->fingerprint == c.config.fingerprint) {
			kept.push_back(std::move(c));
		} else {
			logs::daemon().info("reload: camera '{}' {}", c.config.pipeline.name, n ? "changed" : "removed");
			stopCamera(c);
		}
	}
	cameras_ = std::move(kept);
	std::vector<Camera> ordered;
	for (const CameraConfig &n : next.cameras) {
		auto it = std::find_if(cameras_.begin(), cameras_.end(),
				       [&](const Camera &c) { return c.config.pipeline.name == n.pipeline.name; });
		if (it != cameras_.end()) {
			ordered.push_back(std::move(*it));
			continue;
		}
		logs::daemon().info("reload: starting camera '{}'", n.pipeline.name);
		startCamera(n);
		ordered.push_back(std::move(cameras_.back()));
		cameras_.pop_back();
	}
	cameras_ = std::move(ordered);
	const std::string socketPath = config_.socketPath;
	const HttpConfig http = config_.http;
	const int detectionThreads = config_.detectionThreads;
	config_ = std::move(next);
	config_.socketPath = socketPath;
	config_.http = http;
	config_.detectionThreads = detectionThreads;
	publishCameras();
	logs::daemon().info("configuration reloaded: {}", summary());
}

std::string Daemon::summary() const
{
	std::string s = std::to_string(cameras_.size()) + (cameras_.size() == 1 ? " camera" : " cameras");
	for (size_t i = 0; i < cameras_.size(); ++i) {
		// Counts only: no view or calibration is copied, no pipeline lock is held for long.
		const Pipeline::Summary p = cameras_[i].pipeline->summary();
		s += (i ? ", " : ": ") + cameras_[i].config.pipeline.name + " " + pipelineStateName(p.state);
		s += " " + std::to_string(p.views) + " views";
		if (p.rms)
			s += " rms " + std::to_string(*p.rms).substr(0, 5);
		if (p.fromDisk)
			s += " (from disk)";
	}
	return s;
}

/* -------------------------------------------------------------------------- */
/* Commands: one handler each                                                  */

Daemon::Outcome Daemon::handle(uint64_t client, const PeerInfo &peer, const protocol::Request &req)
{
	// The one dispatch table: protocol::kCommands names each command and says
	// whether it acts on a camera; this binds its handler, entry for entry.
	static constexpr std::array<Binding, protocol::kCommands.size()> kHandlers = { {
		{ protocol::Command::Status, &Daemon::cmdStatus },
		{ protocol::Command::Start, &Daemon::cmdStart },
		{ protocol::Command::Stop, &Daemon::cmdStop },
		{ protocol::Command::Capture, &Daemon::cmdCapture },
		{ protocol::Command::Calibrate, &Daemon::cmdCalibrate },
		{ protocol::Command::Save, &Daemon::cmdSave },
		{ protocol::Command::Reset, &Daemon::cmdReset },
		{ protocol::Command::Views, &Daemon::cmdViews },
		{ protocol::Command::Discard, &Daemon::cmdDiscard },
		{ protocol::Command::Snapshot, &Daemon::cmdSnapshot },
		{ protocol::Command::Watch, &Daemon::cmdWatch },
		{ protocol::Command::Report, &Daemon::cmdReport },
		{ protocol::Command::Web, &Daemon::cmdWeb },
		{ protocol::Command::Rig, &Daemon::cmdRig },
		{ protocol::Command::Check, &Daemon::cmdCheck },
	} };
	static_assert(std::equal(kHandlers.begin(), kHandlers.end(), protocol::kCommands.begin(),
				 [](const Binding &b, const protocol::CommandSpec &c) { return b.command == c.command; }),
		      "every command of protocol::kCommands needs its handler, in the same order");

	logs::socket().debug("pid {} uid {}: {}", peer.pid, peer.uid, req.cmd);
	if (stopping_)
		return replyError(code::kShuttingDown, "calibd is stopping");
	const size_t index = size_t(req.command);
	if (index >= kHandlers.size())
		return replyError(code::kUnknownCommand, "command '" + req.cmd + "' is not handled by this daemon");
	Call call{ client, nullptr, req };
	if (protocol::commandSpec(req.command).needsCamera) {
		nlohmann::json error;
		call.camera = selectCamera(req, &error);
		if (!call.camera) {
			Outcome out;
			out.reply = std::move(error);
			return out;
		}
	}
	return (this->*kHandlers[index].handler)(call);
}

Daemon::Camera *Daemon::selectCamera(const protocol::Request &req, nlohmann::json *error)
{
	if (req.camera.empty()) {
		if (cameras_.size() == 1)
			return &cameras_[0];
		std::string names;
		for (const Camera &c : cameras_)
			names += (names.empty() ? "" : ", ") + c.config.pipeline.name;
		*error = errorReply(cameras_.empty() ? code::kNotReady : code::kBadRequest,
				    cameras_.empty() ? "no cameras are configured"
						     : "several cameras run here; name one with \"camera\" (" + names + ")");
		return nullptr;
	}
	for (Camera &c : cameras_)
		if (c.config.pipeline.name == req.camera)
			return &c;
	*error = errorReply(code::kUnknownCamera, "no camera named '" + req.camera.substr(0, 64) + "'");
	return nullptr;
}

Daemon::Outcome Daemon::cmdStatus(const Call &call)
{
	const protocol::Request &req = call.req;
	nlohmann::json cams = nlohmann::json::array();
	for (const Camera &c : cameras_) {
		if (!req.camera.empty() && c.config.pipeline.name != req.camera)
			continue;
		cams.push_back(protocol::toJson(c.pipeline->status()));
	}
	if (!req.camera.empty() && cams.empty())
		return replyError(code::kUnknownCamera, "no camera named '" + req.camera.substr(0, 64) + "'");
	protocol::DaemonStatus daemon;
	daemon.version = CALIBD_VERSION;
	daemon.pid = ::getpid();
	daemon.uptimeSec =
		std::chrono::duration_cast<std::chrono::seconds>(std::chrono::steady_clock::now() - started_).count();
	daemon.configPath = config_.path;
	daemon.clients = server_->clientCount();
	daemon.watchers = server_->watcherCount();
	daemon.control = server_->counters();
	if (detectionPool_)
		daemon.detection = detectionPool_->stats();
	else
		daemon.detection.cameras = cameras_.size(); // threads 0: a thread each
	nlohmann::json d = protocol::toJson(daemon);
	if (web_)
		d["http"] = protocol::toJson(web_->counters());
	nlohmann::json out = { { "cameras", cams }, { "daemon", std::move(d) } };
	if (!rigs_.empty())
		out["rigs"] = rigsStatus();
	return replyOk(std::move(out));
}

Daemon::Outcome Daemon::cmdStart(const Call &call)
{
	std::string error;
	if (call.camera->pipeline->startCapture(&error) < 0)
		return replyError(code::kNotReady, error);
	return replyOk({ { "state", pipelineStateName(call.camera->pipeline->state()) } });
}

Daemon::Outcome Daemon::cmdStop(const Call &call)
{
	call.camera->pipeline->stopCapture();
	return replyOk({ { "state", pipelineStateName(call.camera->pipeline->state()) } });
}

Daemon::Outcome Daemon::cmdCapture(const Call &call)
{
	call.camera->pipeline->requestCapture();
	return replyOk({ { "armed", true } });
}

Daemon::Outcome Daemon::cmdCalibrate(const Call &call)
{
	const protocol::Request &req = call.req;
	const auto wait = req.body.find("wait");
	if (wait != req.body.end() && !wait->is_boolean())
		return replyError(code::kBadRequest, "\"wait\" must be true or false");
	if (wait != req.body.end() && !wait->get<bool>()) {
		CalibrationError err;
		call.camera->pipeline->calibrateNow(false, &err);
		return replyOk({ { "queued", true } });
	}
	// The solve runs on the pipeline's solver thread; this worker only waits for it
	// so that the loop stays free. The reply comes back through the message queue.
	workers_.push_back(std::async(std::launch::async, [this, client = call.client, id = req.id,
							   p = call.camera->pipeline] {
		CalibrationError err;
		const std::optional<Calibration> calib = p->calibrateNow(true, &err);
		post(Message{ client, protocol::calibrateReply(calib, err, id), nullptr });
	}));
	Outcome out;
	out.deferred = true;
	return out;
}

Daemon::Outcome Daemon::cmdSave(const Call &call)
{
	Camera &cam = *call.camera;
	std::string path, written, error;
	Outcome bad;
	if (!pathArgument(call.req.body, &path, &bad))
		return bad;
	if (path.empty() && cam.config.pipeline.outputPath.empty())
		return replyError(code::kBadRequest, "camera '" + cam.config.pipeline.name +
							     "' has no output configured; give a \"path\"");
	const int ret = cam.pipeline->save(path, &written, &error);
	if (ret == -EINVAL || ret == -ENODATA)
		return replyError(code::kNotReady, error);
	if (ret < 0)
		return replyError(code::kIoError, error);
	return replyOk({ { "written", written } });
}

Daemon::Outcome Daemon::cmdReset(const Call &call)
{
	call.camera->pipeline->reset();
	return replyOk();
}

Daemon::Outcome Daemon::cmdViews(const Call &call)
{
	const protocol::Request &req = call.req;
	const auto corners = req.body.find("corners");
	if (corners != req.body.end() && !corners->is_boolean())
		return replyError(code::kBadRequest, "\"corners\" must be true or false");
	const bool withCorners = corners != req.body.end() && corners->get<bool>();
	const std::vector<View> views = call.camera->pipeline->views();
	const std::optional<Calibration> calib = call.camera->pipeline->calibration();
	return replyOk({ { "views", protocol::viewList(views, calib ? &*calib : nullptr, withCorners) } });
}

Daemon::Outcome Daemon::cmdDiscard(const Call &call)
{
	const protocol::Request &req = call.req;
	auto it = req.body.find("view");
	if (it == req.body.end())
		it = req.body.find("view_id");
	if (it == req.body.end() || !it->is_number_unsigned())
		return replyError(code::kBadRequest, "discard needs \"view\": the id of a view (see `views`)");
	const uint64_t id = it->get<uint64_t>();
	if (!call.camera->pipeline->discard(id))
		return replyError(code::kBadRequest, "camera '" + call.camera->config.pipeline.name + "' has no view " +
							     std::to_string(id));
	return replyOk({ { "discarded", id } });
}

namespace {

// A picture's reply: written by the daemon to "path" (atomically), or carried
// base64-encoded in "png".
ControlServer::Outcome pngReply(const std::string &path, const std::vector<uint8_t> &png)
{
	if (!path.empty()) {
		std::string error;
		if (writeFileAtomic(path, std::string_view(reinterpret_cast<const char *>(png.data()), png.size()),
				    &error) < 0)
			return replyError(code::kIoError, error);
		return replyOk({ { "written", path }, { "bytes", png.size() } });
	}
	return replyOk({ { "format", "png" },
			 { "bytes", png.size() },
			 { "png", protocol::base64Encode(png.data(), png.size()) } });
}

} // namespace

// Drawing and encoding a picture takes tens of milliseconds, writing it a
// disk's time: on a worker, so that the loop stays free; a few at a time. The
// reply comes back through the message queue.
Daemon::Outcome Daemon::deferPicture(const Call &call, std::function<std::optional<std::vector<uint8_t>>()> draw,
				     const char *notReady)
{
	std::string path;
	Outcome bad;
	if (!pathArgument(call.req.body, &path, &bad))
		return bad;
	if (workers_.size() >= kMaxWorkers)
		return replyError(code::kNotReady, "busy: too many pictures and solves in flight, try again");
	workers_.push_back(std::async(std::launch::async, [this, client = call.client, id = call.req.id,
							   draw = std::move(draw), path, notReady] {
		const auto png = draw();
		nlohmann::json reply = png ? pngReply(path, *png).reply : errorReply(code::kNotReady, notReady);
		protocol::stamp(&reply, id);
		post(Message{ client, std::move(reply), nullptr });
	}));
	Outcome out;
	out.deferred = true;
	return out;
}

Daemon::Outcome Daemon::cmdSnapshot(const Call &call)
{
	return deferPicture(call, [p = call.camera->pipeline] { return p->snapshotPng(); },
			    "no frame has been seen yet");
}

Daemon::Outcome Daemon::cmdReport(const Call &call)
{
	return deferPicture(call, [p = call.camera->pipeline] { return p->reportPng(); },
			    "nothing to report yet: no view and no calibration");
}

Daemon::Outcome Daemon::cmdWatch(const Call &call)
{
	const protocol::Request &req = call.req;
	nlohmann::json names = nlohmann::json::array();
	for (const Camera &c : cameras_)
		names.push_back(c.config.pipeline.name);
	if (!req.camera.empty() && std::find(names.begin(), names.end(), req.camera) == names.end())
		return replyError(code::kUnknownCamera, "no camera named '" + req.camera.substr(0, 64) + "'");
	Outcome out = replyOk({ { "watching", true }, { "cameras", names } });
	out.watch = true;
	out.watchCamera = req.camera;
	return out;
}

} // namespace calibd
