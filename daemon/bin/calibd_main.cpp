// calibd: camera-calibration daemon. This file only parses arguments and hands over.
#include <cstdio>
#include <string>

#include <CLI/CLI.hpp>

#include "board_print.h"
#include "calibration_check.h"
#include "calibd_version.h"
#include "config.h"
#include "daemon.h"
#include "logging.h"
#include "memory_policy.h"
#include "once.h"
#include "once_rig.h"

using namespace calibd;

namespace {

struct Args {
	bool once = false;
	bool json = false;
	bool checkConfig = false;
	std::string printBoardPattern;
	std::string paper = "a4";
	int dpi = 300;
	std::string config;
	std::string socket, stateDir, socketGroup, logLevel, http;
	bool printHttpDropIn = false;
	std::string rig;
	std::string check;     // --check FILE: the calibration to check
	int checkCamera = 0;   // --check-camera N: camN of a camchain
	CommandLineCamera camera;
};

// --once --rig NAME=URI,...: one camera per name, the other options as for one camera.
int runOnceRigMode(const Args &a)
{
	std::vector<std::pair<std::string, std::string>> cams;
	std::string error;
	if (!parseRigCameras(a.rig, &cams, &error)) {
		fprintf(stderr, "calibd: %s\n", error.c_str());
		return kExitUsage;
	}
	if (!a.camera.source.empty()) {
		fprintf(stderr, "calibd: give either --rig or --source, not both\n");
		return kExitUsage;
	}
	OnceRigRequest req;
	req.json = a.json;
	req.output = a.camera.output;
	req.checkPath = a.check;
	if (!a.check.empty() && !a.camera.output.empty()) {
		fprintf(stderr, "calibd: --check writes nothing: no --output\n");
		return kExitUsage;
	}
	for (const auto &[name, uri] : cams) {
		DaemonConfig config;
		CommandLineCamera c = a.camera;
		c.name = name;
		c.source = uri;
		c.output.clear();
		if (addCommandLineCamera(c, &config, &error) < 0) {
			fprintf(stderr, "calibd: %s: %s\n", name.c_str(), error.c_str());
			return kExitUsage;
		}
		req.cameras.push_back(config.cameras[0].pipeline);
	}
	return runOnceRig(std::move(req));
}

// --check FILE: the saved calibration, of which nothing else is to be written.
bool loadCheck(const Args &a, OnceRequest *req)
{
	if (!a.camera.output.empty() || !a.camera.kalibr.empty()) {
		fprintf(stderr, "calibd: --check writes nothing: no --output or --kalibr\n");
		return false;
	}
	std::string error;
	req->check = readCalibrationToCheck(a.check, a.checkCamera, &error);
	if (!req->check) {
		fprintf(stderr, "calibd: --check: %s\n", error.c_str());
		return false;
	}
	req->checkPath = a.check;
	return true;
}

int runOnceMode(const Args &a)
{
	if (!a.rig.empty())
		return runOnceRigMode(a);
	const CommandLineCamera &c = a.camera;
	if (c.source.empty() || c.pattern.empty()) {
		fprintf(stderr, "calibd: --once needs --source and --pattern\n");
		return kExitUsage;
	}
	std::string error;
	auto pattern = PatternSpec::parse(c.pattern, &error);
	if (!pattern) {
		fprintf(stderr, "calibd: %s\n", error.c_str());
		return kExitUsage;
	}
	OnceRequest req;
	req.json = a.json;
	if (!a.check.empty() && !loadCheck(a, &req))
		return kExitUsage;
	req.pipeline.name = c.name;
	req.pipeline.sourceUri = c.source;
	req.pipeline.pattern = *pattern;
	req.pipeline.outputPath = c.output;
	req.pipeline.kalibrPath = c.kalibr;
	if (!c.kalibr.empty() && c.output.empty()) {
		fprintf(stderr, "calibd: --kalibr is written with the intrinsics: give --output too\n");
		return kExitUsage;
	}
	req.pipeline.outputFormat = *parseOutputFormat(c.format);
	req.pipeline.gate.mode = c.gate == "none" ? GateOptions::Mode::None : GateOptions::Mode::Information;
	req.pipeline.gate.minCharucoCorners = c.minCharucoCorners;
	if (!applyLensModel(req.check ? lensKindName(req.check->model.kind) : c.model, &req.pipeline, &error)) {
		fprintf(stderr, "calibd: --model: %s\n", error.c_str());
		return kExitUsage;
	}
	if (!applyStopRule(c, &req.pipeline.stop, &error)) {
		fprintf(stderr, "calibd: %s\n", error.c_str());
		return kExitUsage;
	}
	return runOnce(std::move(req));
}

// --print-board: writes the board as an SVG or PNG page. A bad pattern, paper,
// dpi or file name is a usage error; a file that cannot be written a failure.
int printBoardMode(const Args &a)
{
	if (a.camera.output.empty()) {
		fprintf(stderr, "calibd: --print-board needs --output board.svg|board.png\n");
		return kExitUsage;
	}
	PrintOptions options;
	options.pattern = a.printBoardPattern;
	options.output = a.camera.output;
	options.paper = a.paper;
	options.dpi = a.dpi;
	std::string error;
	const int rc = printBoard(options, &error);
	if (rc == 0)
		return kExitOk;
	fprintf(stderr, "calibd: %s\n", error.c_str());
	return rc == kPrintBoardWriteFailed ? kExitFailure : kExitUsage;
}

// The daemon's configuration: the file, or one camera from the command line;
// --socket/--state-dir/--socket-group/--log-level override either.
int loadDaemonConfig(const Args &a, DaemonConfig *config)
{
	std::string error;
	const bool cameraOnCommandLine = !a.camera.source.empty();
	if (cameraOnCommandLine && !a.config.empty()) {
		fprintf(stderr, "calibd: give either --config or a camera (--source ...), not both\n");
		return kExitUsage;
	}
	if (!cameraOnCommandLine && loadConfigFile(a.config.empty() ? kDefaultConfigPath : a.config, config, &error) < 0) {
		fprintf(stderr, "calibd: %s\n", error.c_str());
		return kExitUsage;
	}
	if (!a.socket.empty())
		config->socketPath = a.socket;
	if (!a.stateDir.empty())
		config->stateDir = a.stateDir;
	if (!a.socketGroup.empty())
		config->socketGroup = a.socketGroup;
	if (!a.logLevel.empty())
		config->logLevel = a.logLevel;
	if (!a.http.empty()) {
		config->http.listen = parseHttpAddress(a.http, &error);
		if (!config->http.listen) {
			fprintf(stderr, "calibd: --http: %s\n", error.c_str());
			return kExitUsage;
		}
	}
	if (cameraOnCommandLine && addCommandLineCamera(a.camera, config, &error) < 0) {
		fprintf(stderr, "calibd: %s\n", error.c_str());
		return kExitUsage;
	}
	finalizeConfig(config);
	return kExitOk;
}

// The options that describe the camera (--source ... --name), for --once and
// for a daemon run without --config.
void addCameraOptions(CLI::App &app, CommandLineCamera *cam)
{
	CommandLineCamera &c = *cam;
	app.add_option("--source", c.source, "Source URI: replay:DIR|GLOB|VIDEO[?fps=N], v4l2:/dev/videoN[?...], libcamera:ID");
	app.add_option("--pattern", c.pattern,
		       "Board: chessboard:COLSxROWS:SQUARE_METRES (inner corners) or "
		       "charuco:COLSxROWS:SQUARE:MARKER:DICT[:legacy][:inverted] (squares)");
	app.add_option("--output", c.output, "Where to write the intrinsics YAML (or the --print-board page)");
	app.add_option("--kalibr", c.kalibr, "Also write the camera as Kalibr's camchain.yaml here (with --output)");
	app.add_option("--format", c.format, "Output layout: opencv (FileStorage) or ros (camera_info)")
		->check(CLI::IsMember({ "opencv", "ros" }));
	app.add_option("--gate", c.gate, "View gate: information (default) or none (every detected view)")
		->check(CLI::IsMember({ "information", "none" }));
	app.add_option("--min-charuco-corners", c.minCharucoCorners,
		       "ChArUco: fewest corners (not on one line) a view of part of the board must hold (default 12)")
		->check(CLI::Range(6, 10000));
	app.add_option("--model", c.model,
		       "Lens model: opencv5 (default; plumb_bob), opencv8 (rational_polynomial), fisheye (equidistant) "
		       "or auto (the one with the lowest held-out error, fewest parameters on a tie)");
	app.add_option("--target-uncertainty", c.targetUncertaintyPx,
		       "Done once the worst 1-sigma projection uncertainty is below PX and the image corners are covered "
		       "(default 0.1; 0: off)")
		->check(CLI::Range(0.0, 100.0));
	app.add_option("--max-views", c.maxViews,
		       "Done at this many views whatever the uncertainty (default 0: no budget); with "
		       "--target-uncertainty 0, a --once run keeps views to the end of the source")
		->check(CLI::Range(0, 1000000));
	app.add_option("--max-rms", c.maxRmsPx,
		       "Never done, and a warning, while the reprojection RMS is above PX (default 1; 0: off); the "
		       "warning names a lens model that fits")
		->check(CLI::Range(0.0, 1000.0));
	app.add_option("--name", c.name, "Camera name (ROS camera_name, status)");
}

} // namespace

int main(int argc, char **argv)
{
	keepFreedMemory();
	CLI::App app{ "calibd " CALIBD_VERSION " - camera calibration daemon" };
	app.set_version_flag("--version", CALIBD_VERSION);
	app.footer("Exit codes: 0 ok, 1 runtime failure, 2 usage or config error, 3 calibration impossible (--once), "
		   "4 the checked calibration has moved (--check).");

	Args a;
	app.add_flag("--once", a.once, "Run the pipeline once over a finite source, solve, write the YAML, exit");
	app.add_option("--rig", a.rig,
		       "With --once: cameras calibrated together, NAME=SOURCE,NAME=SOURCE... (the first is the reference; "
		       "recorded stills pair by file name); --output gets the rig's file, its camchain and camera_info "
		       "files beside it");
	app.add_option("--check", a.check,
		       "With --once: check a saved calibration (calibd's YAML or a Kalibr camchain; with --rig the rig's "
		       "camchain) against the source's views instead of calibrating; exit 0 holds, 4 moved, 3 undecided");
	app.add_option("--check-camera", a.checkCamera, "--check of a camchain: its camera N (cam<N>, default 0)");
	addCameraOptions(app, &a.camera);
	app.add_option("--print-board", a.printBoardPattern,
		       "Write a printable board (chessboard:... or charuco:COLSxROWS:SQUARE:MARKER:DICT[:legacy][:inverted]) "
		       "to --output (.svg or .png) and exit");
	app.add_option("--paper", a.paper, "--print-board page: a4 (default), a3 or letter");
	app.add_option("--dpi", a.dpi, "--print-board PNG resolution (72..1200, default 300)");
	app.add_flag("--json", a.json, "Print the result as one JSON object on stdout");

	app.add_option("--config", a.config, std::string("Daemon config file (default ") + kDefaultConfigPath + ")");
	app.add_flag("--check-config", a.checkConfig, "Validate the configuration and exit (0 valid, 2 invalid)");
	app.add_option("--socket", a.socket, "Control socket path (overrides the config)");
	app.add_option("--state-dir", a.stateDir, "State directory for view journals (overrides the config)");
	app.add_option("--socket-group", a.socketGroup, "Group allowed on the control socket (overrides the config)");
	app.add_option("--log-level", a.logLevel, "trace|debug|info|warn|error|critical|off (overrides the config)");
	app.add_option("--http", a.http,
		       "Serve the web page on ADDR (127.0.0.1:8080; other machines need the token) (overrides the config)");
	app.add_flag("--print-http-dropin", a.printHttpDropIn,
		     "Print the calibd.service drop-in that lets the configured web page through the unit's "
		     "address restrictions, and exit");

	try {
		app.parse(argc, argv);
	} catch (const CLI::ParseError &e) {
		const int rc = app.exit(e);
		return rc == 0 ? kExitOk : kExitUsage;
	}

	if (!a.printBoardPattern.empty())
		return printBoardMode(a);
	if (!a.check.empty() && !a.once) {
		fprintf(stderr, "calibd: --check goes with --once\n");
		return kExitUsage;
	}
	if (a.once)
		return runOnceMode(a);

	DaemonConfig config;
	if (const int rc = loadDaemonConfig(a, &config); rc != kExitOk)
		return rc;
	if (a.printHttpDropIn) {
		if (!config.http.listen) {
			fprintf(stderr, "calibd: the web page is off (no http.listen); the unit needs no drop-in\n");
			return kExitUsage;
		}
		fputs(httpUnitDropIn(*config.http.listen, localNetworks()).c_str(), stdout);
		return kExitOk;
	}
	if (a.checkConfig) {
		printf("%s: ok (%zu camera%s)\n", config.path.empty() ? "command line" : config.path.c_str(),
		       config.cameras.size(), config.cameras.size() == 1 ? "" : "s");
		return kExitOk;
	}
	if (!setupLogging(config.logLevel, config.componentLogLevels)) {
		fprintf(stderr, "calibd: unknown log level '%s'\n", config.logLevel.c_str());
		return kExitUsage;
	}
	Daemon daemon(std::move(config));
	return daemon.run();
}
