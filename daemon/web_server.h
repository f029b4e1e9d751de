#pragma once

#include <atomic>
#include <chrono>
#include <cstdint>
#include <functional>
#include <map>
#include <mutex>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "live_stream.h"
#include "protocol_payloads.h"
#include "web_address.h"

struct mg_context;
struct mg_connection;

namespace calibd {

// The web page's HTTP server (civetweb, on a fixed pool of worker threads of its
// own): the page itself (compiled in, web/), the live picture (LiveStream) as
// MJPEG or single JPEG frames, status and views as JSON, the calibration YAML, and
// the operator's commands — handed to the daemon's loop through `Dispatch`, the
// same dispatch the control socket uses. Nothing here touches a pipeline except
// through LiveStream; no lock is held while a socket is written.
//
// Who may use it: any client on this machine's loopback; any other only with the
// token (?token=, the calibd_token cookie the page then sets, or a Bearer header).
// A loopback client must name the server by an IP address or localhost (a page
// on another site cannot rebind its name to us), and a command must be a POST of
// JSON (a cross-site form cannot send that).
//
// Routes:  GET  /  /app.js  /style.css        the page
//          GET  /api/status                    the `status` reply
//          GET  /api/views?camera=NAME         the `views` reply, with corners
//          GET  /api/live?camera=NAME          multipart/x-mixed-replace JPEG stream
//          GET  /api/frame?camera=NAME         the newest JPEG
//          GET  /api/calibration.yaml?camera=NAME   the saved YAML
//          POST /api/command  {"cmd": ..., "camera": ..., args}  start, stop,
//               capture, calibrate, save (to the configured output only), reset, discard
class WebServer {
public:
	struct Options {
		HttpAddress address;
		std::string token;                 // required from non-loopback clients
		int maxStreams = 32;               // live streams at once; more get 503
		std::chrono::milliseconds sendTimeout{ 5000 }; // a client that reads nothing this long is dropped
	};
	// Runs one protocol request on the daemon's loop and returns its reply (an
	// error reply on timeout). Called on the server's threads.
	using Dispatch = std::function<nlohmann::json(nlohmann::json request, std::chrono::milliseconds timeout)>;
	struct CameraFiles {
		std::string name;
		std::string outputPath; // the saved YAML ("" = none configured)
	};
	// requests; refused: no or wrong token, foreign Host, wrong method; bad: other
	// 4xx answers; streams open now; streams ended.
	using Counters = protocol::HttpCounters;

	WebServer(Options options, LiveStream &live, Dispatch dispatch);
	WebServer(const WebServer &) = delete;
	WebServer &operator=(const WebServer &) = delete;
	~WebServer(); // stop()

	int start(std::string *error); // 0 or -errno (e.g. the address is in use)
	void stop();                   // closes every connection, joins the threads
	void setCameras(std::vector<CameraFiles> cameras);
	int port() const { return port_; } // the port bound (for port 0 in tests)
	Counters counters() const;

	// The HTTP status for a protocol reply: 200 when ok, 4xx/5xx by its error code.
	static int statusFor(const nlohmann::json &reply);
	// True when a Host header names the server by IP address or localhost.
	static bool hostAllowed(const char *host);

private:
	struct Request;
	static int onRequest(mg_connection *conn, void *self);
	int handleGuarded(mg_connection *conn); // handle(), exceptions answered with 500
	int handle(mg_connection *conn);
	bool allowed(mg_connection *conn, const Request &r);
	int serveAsset(mg_connection *conn, const Request &r);
	int serveApi(mg_connection *conn, const Request &r, const std::string &route);
	int serveCommand(mg_connection *conn, const Request &r);
	int serveStream(mg_connection *conn, const Request &r);
	int serveFrame(mg_connection *conn, const Request &r);
	int servePicture(mg_connection *conn, nlohmann::json req);
	int serveYaml(mg_connection *conn, const Request &r);
	int reply(mg_connection *conn, int status, const std::string &type, const std::string &body,
		  const std::string &extraHeaders = {});
	int replyJson(mg_connection *conn, const nlohmann::json &reply);
	int fail(mg_connection *conn, int status, const std::string &message);

	const Options options_;
	LiveStream &live_;
	Dispatch dispatch_;
	mg_context *context_ = nullptr;
	int port_ = 0;

	mutable std::mutex mutex_; // cameras_ and counters_
	std::vector<CameraFiles> cameras_;
	Counters counters_;
	std::atomic<int> streams_{ 0 };
	std::atomic<bool> stopping_{ false };
};

} // namespace calibd
