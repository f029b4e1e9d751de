#include "web_server.h"

#include <arpa/inet.h>
#include <cerrno>
#include <cstring>
#include <fstream>
#include <mutex>
#include <sstream>
#include <system_error>
#include <thread>

#include <civetweb.h>

#include "component_log.h"
#include "protocol.h"
#include "web_assets.h"
#include "web_token.h"

namespace calibd {

namespace {

constexpr const char *kBoundary = "calibdframe";
constexpr size_t kMaxBody = protocol::kMaxLineBytes;
constexpr size_t kMaxYamlBytes = 1u << 20;
constexpr auto kCommandTimeout = std::chrono::seconds(10);
constexpr auto kCalibrateTimeout = std::chrono::seconds(150);

// The commands the page may send; `status` and `views` are read with GET.
bool pageCommand(const std::string &cmd)
{
	for (const char *c : { "start", "stop", "capture", "calibrate", "save", "reset", "discard" })
		if (cmd == c)
			return true;
	return false;
}

const char *reason(int status)
{
	switch (status) {
	case 200: return "OK";
	case 400: return "Bad Request";
	case 401: return "Unauthorized";
	case 403: return "Forbidden";
	case 404: return "Not Found";
	case 405: return "Method Not Allowed";
	case 409: return "Conflict";
	case 413: return "Payload Too Large";
	case 415: return "Unsupported Media Type";
	case 500: return "Internal Server Error";
	case 503: return "Service Unavailable";
	case 504: return "Gateway Timeout";
	default: return "Error";
	}
}

std::string queryVar(const char *query, const char *name)
{
	if (!query)
		return {};
	char value[256];
	const int n = mg_get_var(query, std::strlen(query), name, value, sizeof(value));
	return n > 0 ? std::string(value, size_t(n)) : std::string();
}

bool isIpLiteral(const std::string &host)
{
	unsigned char buf[16];
	return inet_pton(AF_INET, host.c_str(), buf) == 1 || inet_pton(AF_INET6, host.c_str(), buf) == 1;
}

std::once_flag gCivetInit;

} // namespace

struct WebServer::Request {
	std::string method, uri, query, remote, host, cookie, authorization, contentType;
	long long contentLength = -1;
};

WebServer::WebServer(Options options, LiveStream &live, Dispatch dispatch)
	: options_(std::move(options)), live_(live), dispatch_(std::move(dispatch))
{
}

WebServer::~WebServer()
{
	stop();
}

int WebServer::start(std::string *error)
{
	std::call_once(gCivetInit, [] { mg_init_library(0); });
	const std::string listen = options_.address.civetListen();
	const std::string threads = std::to_string(options_.maxStreams + 16);
	const std::string timeout = std::to_string(options_.sendTimeout.count());
	const char *opts[] = { "listening_ports", listen.c_str(), "num_threads", threads.c_str(),
			       "request_timeout_ms", timeout.c_str(), "enable_keep_alive", "no",
			       "listen_backlog", "64",
			       "additional_header", "X-Content-Type-Options: nosniff", nullptr };
	mg_callbacks callbacks{};
	callbacks.log_message = [](const mg_connection *, const char *message) {
		logs::web().debug("{}", message);
		return 1;
	};
	char text[256] = {};
	unsigned code = 0;
	mg_error_data err{ &code, text, sizeof(text) };
	mg_init_data init{ &callbacks, this, opts };
	context_ = mg_start2(&init, &err);
	if (!context_) {
		*error = "web page: cannot listen on " + listen + ": " + (text[0] ? text : "civetweb failed to start");
		return -EADDRNOTAVAIL;
	}
	mg_set_request_handler(context_, "/", &WebServer::onRequest, this);
	mg_server_port ports[4] = {};
	if (mg_get_server_ports(context_, 4, ports) > 0)
		port_ = ports[0].port;
	return 0;
}

void WebServer::stop()
{
	stopping_ = true;
	if (context_) {
		mg_stop(context_);
		context_ = nullptr;
	}
}

void WebServer::setCameras(std::vector<CameraFiles> cameras)
{
	std::lock_guard lock(mutex_);
	cameras_ = std::move(cameras);
}

WebServer::Counters WebServer::counters() const
{
	std::lock_guard lock(mutex_);
	Counters c = counters_;
	c.listen = options_.address.text();
	c.streams = uint64_t(streams_.load());
	return c;
}

int WebServer::statusFor(const nlohmann::json &reply)
{
	if (reply.value("ok", false))
		return 200;
	const auto e = reply.find("error");
	const std::string code = e != reply.end() && e->is_object() ? e->value("code", "") : "";
	if (code == protocol::code::kUnknownCamera || code == protocol::code::kUnknownRig)
		return 404;
	if (code == protocol::code::kNotReady)
		return 409;
	if (code == protocol::code::kShuttingDown)
		return 503;
	if (code == "timeout")
		return 504;
	if (code == protocol::code::kIoError || code == protocol::code::kInternal)
		return 500;
	return 400;
}

bool WebServer::hostAllowed(const char *host)
{
	if (!host)
		return true; // HTTP/1.0 without Host
	std::string h(host);
	if (!h.empty() && h[0] == '[') {
		const size_t close = h.find(']');
		if (close == std::string::npos)
			return false;
		h = h.substr(1, close - 1);
	} else if (const size_t colon = h.rfind(':'); colon != std::string::npos) {
		h = h.substr(0, colon);
	}
	return h == "localhost" || isIpLiteral(h);
}

int WebServer::handleGuarded(mg_connection *conn)
{
	try {
		return handle(conn);
	} catch (const std::exception &e) {
		// Nothing a browser sends may take the daemon down.
		logs::web().warn("request failed: {}", e.what());
		return fail(conn, 500, "internal error");
	}
}

int WebServer::onRequest(mg_connection *conn, void *self)
{
	// civetweb's workers run on a small stack of its own choosing (Debian's
	// build): an instrumented build overflowed it parsing a command. The
	// request is handled on a thread of the default size while the worker waits.
	auto *server = static_cast<WebServer *>(self);
	int status = 500;
	try {
		std::thread handler([&] { status = server->handleGuarded(conn); });
		handler.join();
	} catch (const std::system_error &e) {
		logs::web().warn("no thread for a request: {}", e.what());
		return server->fail(conn, 503, "busy");
	}
	return status;
}

int WebServer::handle(mg_connection *conn)
{
	const mg_request_info *info = mg_get_request_info(conn);
	Request r;
	r.method = info->request_method ? info->request_method : "";
	r.uri = info->local_uri ? info->local_uri : "";
	r.query = info->query_string ? info->query_string : "";
	r.remote = info->remote_addr;
	r.contentLength = info->content_length;
	const auto header = [conn](const char *name) {
		const char *v = mg_get_header(conn, name);
		return v ? std::string(v) : std::string();
	};
	r.host = header("Host");
	r.cookie = header("Cookie");
	r.authorization = header("Authorization");
	r.contentType = header("Content-Type");
	{
		std::lock_guard lock(mutex_);
		counters_.requests++;
	}
	if (!allowed(conn, r))
		return 401;
	if (r.uri.rfind("/api/", 0) == 0)
		return serveApi(conn, r, r.uri.substr(5));
	return serveAsset(conn, r);
}

bool WebServer::allowed(mg_connection *conn, const Request &r)
{
	const auto refuse = [&](int status, const std::string &message) {
		{
			std::lock_guard lock(mutex_);
			counters_.refused++;
		}
		reply(conn, status, "text/plain; charset=utf-8", message + "\n");
		return false;
	};
	if (r.method != "GET" && r.method != "HEAD" && r.method != "POST")
		return refuse(405, "only GET and POST are served here");
	if (isLoopbackPeer(r.remote)) {
		if (!hostAllowed(mg_get_header(conn, "Host")))
			return refuse(403, "name this server by its IP address or localhost");
		return true;
	}
	const std::string given = WebToken::fromRequest(r.query.c_str(), r.cookie.c_str(), r.authorization.c_str());
	if (!WebToken::matches(options_.token, given))
		return refuse(401, "a token is required from another machine: run `calibctl web` where calibd runs "
				   "and open the URL it prints");
	return true;
}

int WebServer::serveAsset(mg_connection *conn, const Request &r)
{
	if (r.method == "POST")
		return fail(conn, 405, "POST goes to /api/command");
	const WebAsset *asset = findWebAsset(r.uri == "/" ? "/index.html" : r.uri);
	if (!asset)
		return fail(conn, 404, "no such page");
	std::string headers = "Cache-Control: no-cache\r\n";
	// A token in the URL becomes a cookie, so that the page's own requests carry it.
	const std::string token = queryVar(r.query.c_str(), "token");
	if (!token.empty() && WebToken::matches(options_.token, token))
		headers += std::string("Set-Cookie: ") + WebToken::kCookie + "=" + token +
			   "; Path=/; HttpOnly; SameSite=Strict\r\n";
	return reply(conn, 200, asset->type, std::string(reinterpret_cast<const char *>(asset->data), asset->size),
		     headers);
}

int WebServer::serveApi(mg_connection *conn, const Request &r, const std::string &route)
{
	if (route == "command")
		return serveCommand(conn, r);
	if (r.method == "POST")
		return fail(conn, 405, "only /api/command takes POST");
	const std::string camera = queryVar(r.query.c_str(), "camera");
	if (route == "status") {
		nlohmann::json req = protocol::makeRequest(protocol::Command::Status);
		if (!camera.empty())
			req["camera"] = camera;
		return replyJson(conn, dispatch_(std::move(req), kCommandTimeout));
	}
	if (route == "views") {
		nlohmann::json req = protocol::makeRequest(protocol::Command::Views, camera);
		req["corners"] = true;
		return replyJson(conn, dispatch_(std::move(req), kCommandTimeout));
	}
	if (route == "live")
		return serveStream(conn, r);
	if (route == "frame")
		return serveFrame(conn, r);
	if (route == "calibration.yaml")
		return serveYaml(conn, r);
	if (route == "report.png") {
		const std::string rig = queryVar(r.query.c_str(), "rig");
		if (rig.empty())
			return servePicture(conn, protocol::makeRequest("report", camera));
		nlohmann::json req = protocol::makeRequest(protocol::Command::Rig);
		req["rig"] = rig;
		req["action"] = "report";
		return servePicture(conn, std::move(req));
	}
	if (route == "snapshot.png")
		return servePicture(conn, protocol::makeRequest("snapshot", camera));
	return fail(conn, 404, "no such API");
}

int WebServer::serveCommand(mg_connection *conn, const Request &r)
{
	if (r.method != "POST")
		return fail(conn, 405, "commands are sent with POST");
	if (r.contentType.rfind("application/json", 0) != 0)
		return fail(conn, 415, "a command is a JSON object (Content-Type: application/json)");
	if (r.contentLength < 0 || size_t(r.contentLength) > kMaxBody)
		return fail(conn, 413, "a command is at most 64 KiB, with a Content-Length");
	std::string body(size_t(r.contentLength), '\0');
	size_t got = 0;
	while (got < body.size()) {
		const int n = mg_read(conn, body.data() + got, body.size() - got);
		if (n <= 0)
			return fail(conn, 400, "the request body ended early");
		got += size_t(n);
	}
	nlohmann::json req = nlohmann::json::parse(body, nullptr, false);
	if (!req.is_object() || !req.contains("cmd") || !req["cmd"].is_string())
		return fail(conn, 400, "a command is a JSON object with \"cmd\"");
	const std::string cmd = req["cmd"].get<std::string>();
	if (!pageCommand(cmd))
		return fail(conn, 400, "'" + cmd.substr(0, 32) + "' is not a command of the page");
	if (cmd == "save" && req.contains("path"))
		return fail(conn, 400, "the page saves to the configured output only");
	protocol::stamp(&req);
	const bool waits = cmd == "calibrate" && req.value("wait", true) == true;
	return replyJson(conn, dispatch_(std::move(req), waits ? kCalibrateTimeout : kCommandTimeout));
}

int WebServer::serveStream(mg_connection *conn, const Request &r)
{
	const std::string camera = queryVar(r.query.c_str(), "camera");
	if (!live_.hasCamera(camera))
		return fail(conn, 404, "no camera named '" + camera + "'");
	if (++streams_ > options_.maxStreams) {
		--streams_;
		return fail(conn, 503, "too many live streams");
	}
	const std::string head = std::string("HTTP/1.1 200 OK\r\nContent-Type: multipart/x-mixed-replace; boundary=") +
				 kBoundary +
				 "\r\nCache-Control: no-store\r\nConnection: close\r\nX-Content-Type-Options: nosniff\r\n\r\n";
	mg_write(conn, head.data(), head.size());
	uint64_t last = 0;
	while (!stopping_) {
		LiveStream::FramePtr f = live_.next(camera, last, std::chrono::seconds(2));
		if (!f) {
			if (!live_.hasCamera(camera))
				break;
			continue;
		}
		last = f->sequence;
		char head[256];
		const int n = std::snprintf(head, sizeof(head),
					    "--%s\r\nContent-Type: image/jpeg\r\nContent-Length: %zu\r\n"
					    "X-Frame-Sequence: %llu\r\nX-Frame-Timestamp-Ns: %lld\r\nX-Frame-Encoded-Ns: %lld\r\n\r\n",
					    kBoundary, f->jpeg.size(), static_cast<unsigned long long>(f->sequence),
					    static_cast<long long>(f->timestampNs), static_cast<long long>(f->encodedNs));
		// A client that stopped reading fails here after the send timeout, or
		// takes longer than it to be given one frame: civetweb's sends go on
		// while the kernel takes a few bytes at a time, so a stalled reader
		// would otherwise hold on for several timeouts.
		const auto started = std::chrono::steady_clock::now();
		if (mg_write(conn, head, size_t(n)) <= 0 || mg_write(conn, f->jpeg.data(), f->jpeg.size()) <= 0 ||
		    mg_write(conn, "\r\n", 2) <= 0 || std::chrono::steady_clock::now() - started > options_.sendTimeout)
			break;
	}
	--streams_;
	std::lock_guard lock(mutex_);
	counters_.streamsEnded++;
	return 200;
}

int WebServer::serveFrame(mg_connection *conn, const Request &r)
{
	const std::string camera = queryVar(r.query.c_str(), "camera");
	if (!live_.hasCamera(camera))
		return fail(conn, 404, "no camera named '" + camera + "'");
	const std::string after = queryVar(r.query.c_str(), "after");
	const uint64_t afterSeq = after.empty() ? 0 : std::strtoull(after.c_str(), nullptr, 10);
	LiveStream::FramePtr f = live_.next(camera, afterSeq, std::chrono::seconds(2));
	if (!f)
		return fail(conn, 503, "no frame yet");
	return reply(conn, 200, "image/jpeg", f->jpeg,
		     "Cache-Control: no-store\r\nX-Frame-Sequence: " + std::to_string(f->sequence) +
			     "\r\nX-Frame-Timestamp-Ns: " + std::to_string(f->timestampNs) + "\r\n");
}

// The report (a camera's or a rig's) or the snapshot, drawn by the daemon's own
// command `req` (on one of its workers), served as a PNG.
int WebServer::servePicture(mg_connection *conn, nlohmann::json req)
{
	const nlohmann::json rep = dispatch_(std::move(req), kCommandTimeout);
	if (!rep.is_object() || !rep.value("ok", false) || !rep.contains("png") || !rep["png"].is_string()) {
		const nlohmann::json error = rep.is_object() ? rep.value("error", nlohmann::json::object())
							     : nlohmann::json::object();
		const std::string code = error.is_object() ? error.value("code", "") : "";
		const bool unknown = code == protocol::code::kUnknownCamera || code == protocol::code::kUnknownRig;
		return fail(conn, unknown ? 404 : 503,
			    error.is_object() ? error.value("message", "no picture") : "no picture");
	}
	const auto png = protocol::base64Decode(rep["png"].get_ref<const std::string &>());
	if (!png)
		return fail(conn, 500, "the picture did not decode");
	return reply(conn, 200, "image/png", std::string(png->begin(), png->end()), "Cache-Control: no-store\r\n");
}

int WebServer::serveYaml(mg_connection *conn, const Request &r)
{
	const std::string camera = queryVar(r.query.c_str(), "camera");
	std::string path;
	{
		std::lock_guard lock(mutex_);
		for (const CameraFiles &c : cameras_)
			if (c.name == camera)
				path = c.outputPath.empty() ? "-" : c.outputPath;
	}
	if (path.empty())
		return fail(conn, 404, "no camera named '" + camera + "'");
	std::ifstream f(path, std::ios::binary);
	if (path == "-" || !f)
		return fail(conn, 404, "no calibration has been saved for '" + camera + "'");
	std::string text(kMaxYamlBytes + 1, '\0');
	f.read(text.data(), std::streamsize(text.size()));
	text.resize(size_t(f.gcount()));
	if (text.size() > kMaxYamlBytes)
		return fail(conn, 500, "the saved calibration is larger than 1 MiB");
	return reply(conn, 200, "application/x-yaml", text,
		     "Cache-Control: no-store\r\nContent-Disposition: attachment; filename=\"" + camera + ".yaml\"\r\n");
}

int WebServer::reply(mg_connection *conn, int status, const std::string &type, const std::string &body,
		     const std::string &extraHeaders)
{
	const std::string head = "HTTP/1.1 " + std::to_string(status) + " " + reason(status) +
				 "\r\nContent-Type: " + type + "\r\nContent-Length: " + std::to_string(body.size()) +
				 "\r\nConnection: close\r\nX-Content-Type-Options: nosniff\r\n" + extraHeaders + "\r\n";
	mg_write(conn, head.data(), head.size());
	const mg_request_info *info = mg_get_request_info(conn);
	if (!(info && info->request_method && std::strcmp(info->request_method, "HEAD") == 0))
		mg_write(conn, body.data(), body.size());
	return status;
}

int WebServer::replyJson(mg_connection *conn, const nlohmann::json &reply)
{
	const int status = statusFor(reply);
	if (status >= 400 && status < 500) {
		std::lock_guard lock(mutex_);
		counters_.bad++;
	}
	return this->reply(conn, status, "application/json",
			   reply.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace));
}

int WebServer::fail(mg_connection *conn, int status, const std::string &message)
{
	if (status < 500) {
		std::lock_guard lock(mutex_);
		counters_.bad++;
	}
	nlohmann::json body = protocol::errorReply(status == 404 ? protocol::code::kUnknownCommand
								: protocol::code::kBadRequest,
						   message);
	body["http_status"] = status;
	return reply(conn, status, "application/json", body.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace));
}

} // namespace calibd
