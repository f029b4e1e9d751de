// calibctl: drives calibd over its control socket.
//
// Exit codes: 0 success; 1 the daemon answered with an error; 2 usage;
// 3 no daemon (cannot connect), no reply, or a broken reply.
#include <climits>
#include <cstdio>
#include <cstdlib>
#include <iostream>
#include <string>
#include <utility>
#include <vector>

#include <CLI/CLI.hpp>

#include "atomic_file.h"
#include "calibd_version.h"
#include "client.h"
#include "protocol.h"
#include "render.h"

using namespace calibd;
using json = nlohmann::json;

namespace {

enum Exit { kOk = 0, kErrorReply = 1, kUsage = 2, kNoDaemon = 3, kMoved = 4, kUndecided = 5 };

struct Options {
	std::string socket = protocol::kDefaultSocketPath;
	std::string camera;
	std::string rig; // --rig: the command acts on this rig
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

int simple(const Options &o, protocol::Command cmd, json args, void (*render)(const json &, std::ostream &))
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

// `check [PATH]`: the verdict, and an exit code a fleet's script can test
// (0 holds, 4 moved, 5 undecided).
// (`--rig NAME check [PATH]`: the rig's, each camera's and its pose's verdicts.)
int check(Options o, const std::string &path, const std::string &rig = {})
{
	o.timeoutSec = std::max(o.timeoutSec, 120.0); // two solves over the kept views
	Client client;
	json req = protocol::makeRequest(rig.empty() ? protocol::Command::Check : protocol::Command::Rig);
	if (!rig.empty()) {
		req.update({ { "rig", rig }, { "action", "check" } });
		o.camera.clear(); // a rig's command names no camera
	}
	if (!path.empty())
		req["path"] = absolute(path);
	json reply;
	const int rc = roundTrip(o, client, req, &reply);
	if (rc != kOk)
		return rc;
	if (o.json) {
		std::cout << reply.dump() << "\n";
	} else {
		std::cout << reply.value("check", "") << ": " << reply.value("verdict", "") << "\n";
		if (reply.contains("reason"))
			std::cout << "  " << reply.value("reason", "") << "\n";
		for (const json &c : reply.value("cameras", json::array())) {
			std::cout << "  " << c.value("name", "") << ": " << c.value("verdict", "") << "; "
				  << c.value("reason", "") << "\n";
			if (c.contains("pose"))
				std::cout << "  " << c.value("name", "") << " in the rig: " << c["pose"].value("verdict", "")
					  << "; " << c["pose"].value("reason", "") << "\n";
		}
	}
	const std::string verdict = reply.value("verdict", "");
	return verdict == "holds" ? kOk : verdict == "moved" ? kMoved : kUndecided;
}

int watch(const Options &o, long count, double seconds)
{
	Client client;
	json reply;
	const int rc = roundTrip(o, client, protocol::makeRequest(protocol::Command::Watch), &reply);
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

// snapshot and report: a PNG the daemon sends (written here, atomically, so a
// reader never sees half a picture) or writes itself (--daemon-writes).
// (`--rig NAME report`: `rigArgs` name the rig and the action.)
int picture(const Options &o, protocol::Command command, const std::string &file, bool daemonWrites,
	    const json &rigArgs = nullptr)
{
	const char *what = protocol::commandSpec(command).name;
	Client client;
	json req = protocol::makeRequest(rigArgs.is_null() ? command : protocol::Command::Rig);
	if (!rigArgs.is_null())
		req.update(rigArgs);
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
			return fail(std::string("the ") + what + " reply carries no image", kNoDaemon);
		std::string error;
		if (writeFileAtomic(file, std::string_view(reinterpret_cast<const char *>(bytes->data()), bytes->size()),
				    &error) < 0)
			return fail(error, kErrorReply);
		reply.erase("png");
		reply["written"] = absolute(file);
	}
	if (o.json)
		std::cout << reply.dump() << "\n";
	else
		std::cout << what << " written to " << reply.value("written", file) << " ("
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

// `web`: the URL alone, so that `xdg-open "$(calibctl web)"` works.
void renderWebUrl(const json &reply, std::ostream &out)
{
	out << reply.value("url", std::string()) << "\n";
}

void renderCalibrateReply(const json &reply, std::ostream &out)
{
	if (reply.contains("calibration"))
		renderCalibration(reply["calibration"], out, "");
	else
		renderOk(reply, out);
}

// The command-line arguments of the commands that take any.
struct Arguments {
	bool noWait = false;
	std::string savePath;
	bool corners = false;
	uint64_t viewId = 0;
	std::string snapFile = "snapshot.png";
	std::string reportFile = "report.png";
	bool daemonWrites = false;
	long count = 0;
	double seconds = 0;
	std::string rigName;            // `rig NAME [ACTION]`
	std::string rigAction = "status";
};

void addArguments(protocol::Command command, CLI::App *sub, Arguments *a)
{
	using protocol::Command;
	switch (command) {
	case Command::Calibrate:
		sub->add_flag("--no-wait", a->noWait, "Queue the solve and return at once");
		break;
	case Command::Save:
		sub->add_option("path", a->savePath, "Where the daemon writes the YAML (absolute, or relative to here)");
		break;
	case Command::Check:
		sub->add_option("path", a->savePath,
				"The calibration to check: calibd's YAML or a Kalibr camchain (default: the camera's output)");
		break;
	case Command::Views:
		sub->add_flag("--corners", a->corners, "Include the corner coordinates (with --json)");
		break;
	case Command::Discard:
		sub->add_option("id", a->viewId, "View id (see `calibctl views`)")->required();
		break;
	case Command::Snapshot:
		sub->add_option("file", a->snapFile, "Output PNG (default snapshot.png)");
		sub->add_flag("--daemon-writes", a->daemonWrites,
			      "Let the daemon write the file (path as the daemon sees it)");
		break;
	case Command::Report:
		sub->add_option("file", a->reportFile, "Output PNG (default report.png)");
		sub->add_flag("--daemon-writes", a->daemonWrites,
			      "Let the daemon write the file (path as the daemon sees it)");
		break;
	case Command::Watch:
		sub->add_option("--count,-n", a->count, "Stop after this many events");
		sub->add_option("--seconds", a->seconds, "Stop after this many seconds");
		break;
	case Command::Rig:
		sub->add_option("name", a->rigName, "Rig name (see `calibctl status`)")->required();
		sub->add_option("action", a->rigAction, "status (default), views, reset, check")
			->check(CLI::IsMember({ "status", "views", "reset", "check" }));
		break;
	case Command::Status:
	case Command::Start:
	case Command::Stop:
	case Command::Capture:
	case Command::Reset:
	case Command::Web:
		break;
	}
}

// `calibctl --rig NAME status|views|discard ID|save [PATH]|reset|check|report [FILE]`, and
// `calibctl rig NAME [ACTION]`.
int runRig(protocol::Command command, const Options &o, const Arguments &a)
{
	using protocol::Command;
	json args = { { "rig", o.rig } };
	switch (command) {
	case Command::Status:
	case Command::Views:
	case Command::Reset:
		args["action"] = protocol::commandSpec(command).name;
		if (command == Command::Views && a.corners)
			args["corners"] = true;
		break;
	case Command::Discard:
		args["action"] = "discard";
		args["instant"] = a.viewId;
		break;
	case Command::Save:
		args["action"] = "save";
		if (!a.savePath.empty())
			args["path"] = absolute(a.savePath);
		break;
	case Command::Rig:
		if (a.rigAction == "check")
			return check(o, {}, a.rigName);
		args = { { "rig", a.rigName }, { "action", a.rigAction } };
		break;
	case Command::Check:
		return check(o, a.savePath, o.rig);
	case Command::Report: {
		Options plain = o;
		plain.camera.clear(); // a rig's command names no camera
		return picture(plain, command, a.reportFile, a.daemonWrites, { { "rig", o.rig }, { "action", "report" } });
	}
	default:
		return fail(std::string("--rig takes status, views, discard, save, reset, check or report, not ") +
				    protocol::commandSpec(command).name,
			    kUsage);
	}
	Options plain = o;
	plain.camera.clear();
	return simple(plain, Command::Rig, args, renderRigReply);
}

int run(protocol::Command command, Options o, const Arguments &a)
{
	using protocol::Command;
	if (!o.rig.empty() || command == Command::Rig)
		return runRig(command, o, a);
	switch (command) {
	case Command::Status:
		return simple(o, command, json::object(), renderStatus);
	case Command::Calibrate:
		if (!a.noWait && o.timeoutSec < 300)
			o.timeoutSec = std::max(o.timeoutSec, 120.0); // a full solve can take a while
		return simple(o, command, a.noWait ? json{ { "wait", false } } : json::object(), renderCalibrateReply);
	case Command::Save:
		return simple(o, command, a.savePath.empty() ? json::object() : json{ { "path", absolute(a.savePath) } },
			      renderOk);
	case Command::Views:
		return simple(o, command, a.corners ? json{ { "corners", true } } : json::object(), renderViews);
	case Command::Discard:
		return simple(o, command, json{ { "view", a.viewId } }, renderOk);
	case Command::Snapshot:
		return picture(o, command, a.snapFile, a.daemonWrites);
	case Command::Report:
		return picture(o, command, a.reportFile, a.daemonWrites);
	case Command::Watch:
		return watch(o, a.count, a.seconds);
	case Command::Web:
		return simple(o, command, json::object(), renderWebUrl);
	case Command::Check:
		return check(o, a.savePath);
	case Command::Rig:
		return runRig(command, o, a);
	case Command::Start:
	case Command::Stop:
	case Command::Capture:
	case Command::Reset:
		return simple(o, command, json::object(), renderOk);
	}
	return kUsage;
}

} // namespace

int main(int argc, char **argv)
{
	CLI::App app{ "calibctl " CALIBD_VERSION " - control a running calibd" };
	app.set_version_flag("--version", CALIBD_VERSION);
	app.footer("Exit codes: 0 ok, 1 the daemon refused (error reply), 2 usage, 3 no daemon or no reply; "
		   "check: 4 moved, 5 undecided.");
	app.require_subcommand(1);
	app.fallthrough();

	Options o;
	if (const char *env = std::getenv("CALIBD_SOCKET"))
		o.socket = env;
	app.add_option("--socket,-s", o.socket, "Control socket (default /run/calibd/control.sock, or $CALIBD_SOCKET)");
	app.add_option("--camera,-c", o.camera, "Camera name (needed when calibd runs several)");
	app.add_option("--rig,-r", o.rig,
		       "Act on this rig: status, views, discard ID (an instant), save [PATH], reset, check [CAMCHAIN], "
		       "report [FILE] (the rig from above as a PNG)");
	app.add_flag("--json,-j", o.json, "Print the daemon's replies as JSON, one per line");
	app.add_option("--timeout", o.timeoutSec, "Seconds to wait for a reply")->check(CLI::PositiveNumber);

	// One subcommand per protocol command, with the protocol's help.
	Arguments args;
	std::vector<std::pair<protocol::Command, CLI::App *>> subs;
	for (const protocol::CommandSpec &c : protocol::kCommands) {
		CLI::App *sub = app.add_subcommand(c.name, c.help);
		addArguments(c.command, sub, &args);
		subs.emplace_back(c.command, sub);
	}

	try {
		app.parse(argc, argv);
	} catch (const CLI::ParseError &e) {
		const int rc = app.exit(e);
		return rc == 0 ? kOk : kUsage;
	}
	for (const auto &[command, sub] : subs)
		if (sub->parsed())
			return run(command, o, args);
	return kUsage;
}
