// calibctl: drives calibd over its control socket.
//
// Exit codes: 0 success; 1 the daemon answered with an error; 2 usage;
// 3 no daemon (cannot connect), no reply, or a broken reply.
#include <climits>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <iostream>
#include <string>

#include <CLI/CLI.hpp>

#include "calibd_version.h"
#include "client.h"
#include "protocol.h"
#include "render.h"

using namespace calibd;
using json = nlohmann::json;

namespace {

enum Exit { kOk = 0, kErrorReply = 1, kUsage = 2, kNoDaemon = 3 };

struct Options {
	std::string socket = protocol::kDefaultSocketPath;
	std::string camera;
	bool json = false;
	double timeoutSec = 30.0;
};

std::string absolute(const std::string &path)
{
	if (path.empty() || path[0] == '/')
		return path;
	char cwd[PATH_MAX];
	if (!getcwd(cwd, sizeof(cwd)))
		return path;
	return std::string(cwd) + "/" + path;
}

int fail(const std::string &message, int code)
{
	std::cerr << "calibctl: " << message << "\n";
	return code;
}

// Sends one request, waits for its reply. Prints errors; returns an exit code.
int roundTrip(const Options &o, Client &client, json request, json *reply)
{
	std::string error;
	if (client.connect(o.socket, &error) < 0)
		return fail(error, kNoDaemon);
	if (!o.camera.empty())
		request["camera"] = o.camera;
	if (client.send(request, &error) < 0)
		return fail(error, kNoDaemon);
	auto r = client.receive(std::chrono::milliseconds(long(o.timeoutSec * 1000)), &error);
	if (!r)
		return fail(error, kNoDaemon);
	*reply = std::move(*r);
	if (!reply->contains("ok") || !(*reply)["ok"].is_boolean())
		return fail("the daemon's reply has no \"ok\"", kNoDaemon);
	if (!(*reply)["ok"].get<bool>()) {
		if (o.json) {
			std::cout << reply->dump() << "\n";
		} else {
			const json &e = reply->value("error", json::object());
			std::cerr << "calibctl: " << e.value("code", std::string("error")) << ": "
				  << e.value("message", std::string("(no message)")) << "\n";
		}
		return kErrorReply;
	}
	return kOk;
}

int simple(const Options &o, const std::string &cmd, json args, void (*render)(const json &, std::ostream &))
{
	Client client;
	json req = protocol::makeRequest(cmd);
	req.update(args);
	json reply;
	const int rc = roundTrip(o, client, req, &reply);
	if (rc != kOk)
		return rc;
	if (o.json)
		std::cout << reply.dump() << "\n";
	else if (render)
		render(reply, std::cout);
	return kOk;
}

int watch(const Options &o, long count, double seconds)
{
	Client client;
	json reply;
	const int rc = roundTrip(o, client, protocol::makeRequest("watch"), &reply);
	if (rc != kOk)
		return rc;
	if (o.json)
		std::cout << reply.dump() << std::endl;
	else
		std::cout << "watching " << reply.value("cameras", json::array()).dump() << " (Ctrl-C to stop)"
			  << std::endl;
	const auto end = std::chrono::steady_clock::now() + std::chrono::milliseconds(long(seconds * 1000));
	for (long n = 0; count <= 0 || n < count; ++n) {
		std::chrono::milliseconds wait(-1);
		if (seconds > 0) {
			wait = std::chrono::duration_cast<std::chrono::milliseconds>(end - std::chrono::steady_clock::now());
			if (wait.count() <= 0)
				return kOk;
		}
		std::string error;
		auto e = client.receive(wait, &error);
		if (!e) {
			if (seconds > 0 && client.timedOut())
				return kOk;
			return fail(error, kNoDaemon);
		}
		if (o.json)
			std::cout << e->dump() << std::endl;
		else
			renderEvent(*e, std::cout);
	}
	return kOk;
}

int snapshot(const Options &o, const std::string &file, bool daemonWrites)
{
	Client client;
	json req = protocol::makeRequest("snapshot");
	if (daemonWrites)
		req["path"] = absolute(file);
	json reply;
	const int rc = roundTrip(o, client, req, &reply);
	if (rc != kOk)
		return rc;
	if (!daemonWrites) {
		const auto png = reply.value("png", std::string());
		auto bytes = protocol::base64Decode(png);
		if (!bytes || bytes->empty())
			return fail("the snapshot reply carries no image", kNoDaemon);
		std::ofstream f(file, std::ios::binary | std::ios::trunc);
		f.write(reinterpret_cast<const char *>(bytes->data()), std::streamsize(bytes->size()));
		f.close();
		if (!f)
			return fail("cannot write " + file, kErrorReply);
		reply.erase("png");
		reply["written"] = absolute(file);
	}
	if (o.json)
		std::cout << reply.dump() << "\n";
	else
		std::cout << "snapshot written to " << reply.value("written", file) << " ("
			  << reply.value("bytes", json(0)).dump() << " bytes)\n";
	return kOk;
}

void renderOk(const json &reply, std::ostream &out)
{
	json rest = reply;
	for (const char *k : { "v", "ok", "id" })
		rest.erase(k);
	if (rest.empty()) {
		out << "ok\n";
		return;
	}
	for (const auto &[k, v] : rest.items())
		out << k << ": " << (v.is_string() ? v.get<std::string>() : v.dump()) << "\n";
}

void renderCalibrateReply(const json &reply, std::ostream &out)
{
	if (reply.contains("calibration"))
		renderCalibration(reply["calibration"], out, "");
	else
		renderOk(reply, out);
}

} // namespace

int main(int argc, char **argv)
{
	CLI::App app{ "calibctl " CALIBD_VERSION " - control a running calibd" };
	app.set_version_flag("--version", CALIBD_VERSION);
	app.footer("Exit codes: 0 ok, 1 the daemon refused (error reply), 2 usage, 3 no daemon or no reply.");
	app.require_subcommand(1);
	app.fallthrough();

	Options o;
	if (const char *env = std::getenv("CALIBD_SOCKET"))
		o.socket = env;
	app.add_option("--socket,-s", o.socket, "Control socket (default /run/calibd/control.sock, or $CALIBD_SOCKET)");
	app.add_option("--camera,-c", o.camera, "Camera name (needed when calibd runs several)");
	app.add_flag("--json,-j", o.json, "Print the daemon's replies as JSON, one per line");
	app.add_option("--timeout", o.timeoutSec, "Seconds to wait for a reply")->check(CLI::PositiveNumber);

	auto *status = app.add_subcommand("status", "State, counters, coverage and calibration of the cameras");
	auto *start = app.add_subcommand("start", "Start capturing");
	auto *stop = app.add_subcommand("stop", "Stop capturing (views and calibration stay)");
	auto *capture = app.add_subcommand("capture", "Accept the next good board detection regardless of gain");
	auto *calibrate = app.add_subcommand("calibrate", "Solve now and show the result");
	bool noWait = false;
	calibrate->add_flag("--no-wait", noWait, "Queue the solve and return at once");
	auto *save = app.add_subcommand("save", "Write the calibration (to the configured output, or PATH)");
	std::string savePath;
	save->add_option("path", savePath, "Where the daemon writes the YAML (absolute, or relative to here)");
	auto *reset = app.add_subcommand("reset", "Drop all views and the calibration");
	auto *views = app.add_subcommand("views", "List the kept views");
	bool corners = false;
	views->add_flag("--corners", corners, "Include the corner coordinates (with --json)");
	auto *discard = app.add_subcommand("discard", "Drop one view");
	uint64_t viewId = 0;
	discard->add_option("id", viewId, "View id (see `calibctl views`)")->required();
	auto *snap = app.add_subcommand("snapshot", "Save a PNG of the latest frame with corners and coverage");
	std::string snapFile = "snapshot.png";
	bool daemonWrites = false;
	snap->add_option("file", snapFile, "Output PNG (default snapshot.png)");
	snap->add_flag("--daemon-writes", daemonWrites, "Let the daemon write the file (path as the daemon sees it)");
	auto *watchCmd = app.add_subcommand("watch", "Follow live progress: frames, accepted views, calibrations");
	long count = 0;
	double seconds = 0;
	watchCmd->add_option("--count,-n", count, "Stop after this many events");
	watchCmd->add_option("--seconds", seconds, "Stop after this many seconds");

	try {
		app.parse(argc, argv);
	} catch (const CLI::ParseError &e) {
		const int rc = app.exit(e);
		return rc == 0 ? kOk : kUsage;
	}

	if (status->parsed())
		return simple(o, "status", json::object(), renderStatus);
	if (start->parsed())
		return simple(o, "start", json::object(), renderOk);
	if (stop->parsed())
		return simple(o, "stop", json::object(), renderOk);
	if (capture->parsed())
		return simple(o, "capture", json::object(), renderOk);
	if (calibrate->parsed()) {
		if (!noWait && o.timeoutSec < 300)
			o.timeoutSec = std::max(o.timeoutSec, 120.0); // a full solve can take a while
		return simple(o, "calibrate", noWait ? json{ { "wait", false } } : json::object(), renderCalibrateReply);
	}
	if (save->parsed())
		return simple(o, "save", savePath.empty() ? json::object() : json{ { "path", absolute(savePath) } },
			      renderOk);
	if (reset->parsed())
		return simple(o, "reset", json::object(), renderOk);
	if (views->parsed())
		return simple(o, "views", corners ? json{ { "corners", true } } : json::object(), renderViews);
	if (discard->parsed())
		return simple(o, "discard", json{ { "view", viewId } }, renderOk);
	if (snap->parsed())
		return snapshot(o, snapFile, daemonWrites);
	if (watchCmd->parsed())
		return watch(o, count, seconds);
	return kUsage;
}
