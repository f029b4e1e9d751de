// The daemon's side of the web page: starting it, and running the page's requests
// on the loop through the same dispatch as the control socket's.
#include "daemon.h"

#include <unistd.h>

#include "component_log.h"
#include "web_token.h"

namespace calibd {

namespace {

// Web calls get client ids of their own, apart from the control server's.
constexpr uint64_t kWebClientBase = uint64_t(1) << 62;

} // namespace

int Daemon::setupWeb(std::string *error)
{
	const HttpConfig &h = config_.http;
	if (config_.stateDir.empty()) {
		*error = "the web page needs a state_dir to keep its token in";
		return -EINVAL;
	}
	if (const int ret = WebToken::loadOrCreate(config_.stateDir, &webToken_, error); ret < 0)
		return ret;
	LiveStream::Options lo;
	lo.fps = h.fps;
	lo.maxWidth = h.width;
	live_ = std::make_unique<LiveStream>(lo);
	WebServer::Options wo;
	wo.address = *h.listen;
	wo.token = webToken_;
	wo.maxStreams = h.maxStreams;
	web_ = std::make_unique<WebServer>(wo, *live_, [this](nlohmann::json request, std::chrono::milliseconds timeout) {
		return webCall(std::move(request), timeout);
	});
	if (const int ret = web_->start(error); ret < 0)
		return ret;
	nextWebClient_ = kWebClientBase;
	logs::web().info("web page on http://{}/{}", h.listen->text(),
		         h.listen->loopback() ? "" : " (other machines need the token: calibctl web)");
	return 0;
}

void Daemon::publishCameras()
{
	if (!web_)
		return;
	std::vector<std::pair<std::string, std::shared_ptr<Pipeline>>> live;
	std::vector<WebServer::CameraFiles> files;
	for (const Camera &c : cameras_) {
		live.emplace_back(c.config.pipeline.name, c.pipeline);
		files.push_back({ c.config.pipeline.name, c.config.pipeline.outputPath });
	}
	live_->setCameras(live);
	web_->setCameras(std::move(files));
}

nlohmann::json Daemon::webCall(nlohmann::json request, std::chrono::milliseconds timeout)
{
	auto call = std::make_shared<WebCall>();
	call->request = std::move(request);
	std::future<nlohmann::json> reply = call->reply.get_future();
	{
		std::lock_guard lock(queueMutex_);
		if (webClosed_)
			return protocol::errorReply(protocol::code::kShuttingDown, "calibd is stopping");
		queue_.push_back(Message{ 0, {}, call });
	}
	const uint64_t one = 1;
	[[maybe_unused]] ssize_t n = ::write(eventFd_.get(), &one, sizeof(one));
	if (reply.wait_for(timeout) != std::future_status::ready)
		return protocol::errorReply("timeout", "calibd did not answer in time");
	return reply.get();
}

void Daemon::onWebCall(const std::shared_ptr<WebCall> &call)
{
	// The very path a control socket line takes: parse and check, then dispatch.
	protocol::Request req;
	nlohmann::json bad;
	std::string line = protocol::encodeLine(call->request);
	line.pop_back();
	if (!protocol::parseRequest(line, &req, &bad)) {
		call->reply.set_value(std::move(bad));
		return;
	}
	const uint64_t client = nextWebClient_++;
	Outcome out = handle(client, PeerInfo{}, req);
	if (out.watch) {
		call->reply.set_value(protocol::errorReply(protocol::code::kBadRequest, "the page does not watch"));
		return;
	}
	if (out.deferred) {
		webPending_[client] = call;
		return;
	}
	protocol::stamp(&out.reply, req.id);
	call->reply.set_value(std::move(out.reply));
}

bool Daemon::answerWebCall(uint64_t client, nlohmann::json reply)
{
	auto it = webPending_.find(client);
	if (it == webPending_.end())
		return false;
	protocol::stamp(&reply);
	it->second->reply.set_value(std::move(reply));
	webPending_.erase(it);
	return true;
}

void Daemon::closeWeb()
{
	std::deque<Message> queued;
	{
		std::lock_guard lock(queueMutex_);
		webClosed_ = true;
		for (auto it = queue_.begin(); it != queue_.end();) {
			if (it->web) {
				queued.push_back(std::move(*it));
				it = queue_.erase(it);
			} else {
				++it;
			}
		}
	}
	const nlohmann::json stopping = protocol::errorReply(protocol::code::kShuttingDown, "calibd is stopping");
	for (Message &m : queued)
		m.web->reply.set_value(stopping);
	for (auto &[client, call] : webPending_)
		call->reply.set_value(stopping);
	webPending_.clear();
	// The streams end first (they wait on frames), then the server joins its threads.
	if (live_)
		live_->stop();
	web_.reset();
	live_.reset();
}

std::string Daemon::webUrl() const
{
	if (!config_.http.listen)
		return {};
	HttpAddress a = *config_.http.listen;
	if (a.wildcard()) {
		// Any address of ours will do; the first that is not loopback, of the same family.
		for (const InterfaceNetwork &n : localNetworks())
			if (!isLoopbackPeer(n.address) && (n.address.find(':') != std::string::npos) == a.ipv6 &&
			    n.address.rfind("fe80", 0) != 0) {
				a.host = n.address;
				break;
			}
	}
	return "http://" + a.text() + "/?token=" + webToken_;
}

Daemon::Outcome Daemon::cmdWeb(const Call &)
{
	if (!web_) {
		ControlServer::Outcome out;
		out.reply = protocol::errorReply(protocol::code::kNotReady,
						 "the web page is off: set http.listen in the config or run with --http");
		return out;
	}
	ControlServer::Outcome out;
	out.reply = protocol::webReply(webUrl(), config_.http.listen->text());
	return out;
}

} // namespace calibd
