#include <fstream>
#include <map>
#include <unistd.h>

#include <gtest/gtest.h>

#include "config.h"

using namespace calibd;

namespace {

const char *kGood = R"(socket: /tmp/calibd-test.sock
socket_group: ""
state_dir: /var/lib/calibd-test
log_level: debug
max_clients: 8
idle_timeout_s: 5
cameras:
  - name: left
    source: "replay:/data/left?fps=30"
    pattern: "chessboard:9x6:0.025"
    output: left.yaml
    format: ros
    autostart: false
    gate: { mode: none, average_frames: 5, min_gain_of_best: 0.2 }
    stop: { save_when_done: false, max_rms_px: 0.8 }
    detector: { method: sb, adaptive_threshold: false, max_search_width: 0, time_budget_ms: 80 }
    solver: { fix_k3: true, min_views: 5, full_solve_every: 4 }
    controls: { exposure_time_absolute: 200, auto_exposure: "1" }
  - name: right
    source: "v4l2:/dev/video2"
    pattern: "chessboard:7x5:0.03"
    output: /srv/right.yaml
)";

int parse(const std::string &text, DaemonConfig *c, std::string *err)
{
	return parseConfig(text, "calibd.yaml", c, err);
}

// Replaces the first occurrence of `from` in kGood.
std::string edit(const std::string &from, const std::string &to)
{
	std::string s = kGood;
	const auto pos = s.find(from);
	EXPECT_NE(pos, std::string::npos) << from;
	if (pos != std::string::npos)
		s.replace(pos, from.size(), to);
	return s;
}

} // namespace

TEST(Config, ParsesEveryKey)
{
	DaemonConfig c;
	std::string err;
	ASSERT_EQ(parse(kGood, &c, &err), 0) << err;
	EXPECT_EQ(c.socketPath, "/tmp/calibd-test.sock");
	EXPECT_EQ(c.stateDir, "/var/lib/calibd-test");
	EXPECT_EQ(c.logLevel, "debug");
	EXPECT_EQ(c.maxClients, 8);
	EXPECT_EQ(c.idleTimeoutSec, 5);
	ASSERT_EQ(c.cameras.size(), 2u);
	const PipelineConfig &l = c.cameras[0].pipeline;
	EXPECT_EQ(l.name, "left");
	EXPECT_EQ(l.sourceUri, "replay:/data/left?fps=30");
	EXPECT_EQ(l.pattern.cols, 9);
	EXPECT_EQ(l.pattern.rows, 6);
	EXPECT_DOUBLE_EQ(l.pattern.squareSize, 0.025);
	EXPECT_EQ(l.outputPath, "/var/lib/calibd-test/left.yaml"); // relative: under state_dir
	EXPECT_EQ(l.outputFormat, OutputFormat::Ros);
	EXPECT_FALSE(l.autoStart);
	EXPECT_FALSE(l.saveWhenDone);
	EXPECT_DOUBLE_EQ(l.stop.maxRmsPx, 0.8);
	EXPECT_DOUBLE_EQ(c.cameras[1].pipeline.stop.maxRmsPx, StopOptions{}.maxRmsPx);
	EXPECT_EQ(l.gate.mode, GateOptions::Mode::None);
	EXPECT_EQ(l.gate.average.maxFrames, 5);
	EXPECT_DOUBLE_EQ(l.gate.minGainOfBest, 0.2);
	EXPECT_EQ(l.detector.method, DetectorOptions::Method::SectorBased);
	EXPECT_EQ(l.detector.maxSearchWidth, 0);
	EXPECT_FALSE(l.detector.adaptiveThreshold);
	EXPECT_DOUBLE_EQ(l.detector.timeBudgetMs, 80.0);
	EXPECT_TRUE(l.calibrator.fixK3);
	EXPECT_EQ(l.calibrator.minViews, 5);
	EXPECT_EQ(l.fullSolveEvery, 4);
	EXPECT_EQ(l.stateDir, "/var/lib/calibd-test");
	ASSERT_EQ(l.controls.size(), 2u);
	EXPECT_EQ(l.controls.at("exposure_time_absolute"), "200");
	const PipelineConfig &r = c.cameras[1].pipeline;
	EXPECT_EQ(r.outputPath, "/srv/right.yaml");
	EXPECT_EQ(r.outputFormat, OutputFormat::OpenCv);
	EXPECT_TRUE(r.autoStart);
	EXPECT_EQ(r.gate.mode, GateOptions::Mode::Information);
	EXPECT_EQ(r.gate.average.maxFrames, GateOptions{}.average.maxFrames);
}

TEST(Config, UnknownKeyNamesFileLineAndKey)
{
	DaemonConfig c;
	std::string err;
	EXPECT_EQ(parse(edit("    gate: { mode: none, average_frames: 5, min_gain_of_best: 0.2 }", "    gate: { mode: none, colour: red }"), &c, &err), -EINVAL);
	EXPECT_NE(err.find("calibd.yaml:14:"), std::string::npos) << err;
	EXPECT_NE(err.find("cameras[0].gate.colour"), std::string::npos) << err;
	EXPECT_NE(err.find("unknown key"), std::string::npos) << err;
	EXPECT_EQ(parse(edit("max_rms_px: 0.8", "max_rms_px: -1"), &c, &err), -EINVAL);
	EXPECT_NE(err.find("cameras[0].stop.max_rms_px"), std::string::npos) << err;

	EXPECT_EQ(parse(edit("log_level: debug", "log_level: debug\nsokcet: /x"), &c, &err), -EINVAL);
	EXPECT_NE(err.find("calibd.yaml:5: sokcet: unknown key"), std::string::npos) << err;
}

TEST(Config, DetectionThreadsDefaultToTheCoresAndAreChecked)
{
	DaemonConfig c;
	std::string err;
	ASSERT_EQ(parse(kGood, &c, &err), 0) << err;
	EXPECT_EQ(c.detectionThreads, DetectionPool::defaultThreads());
	ASSERT_EQ(parse(edit("idle_timeout_s: 5", "idle_timeout_s: 5\ndetection_threads: 0"), &c, &err), 0) << err;
	EXPECT_EQ(c.detectionThreads, 0); // a thread per camera
	ASSERT_EQ(parse(edit("idle_timeout_s: 5", "idle_timeout_s: 5\ndetection_threads: 3"), &c, &err), 0) << err;
	EXPECT_EQ(c.detectionThreads, 3);
	for (const char *bad : { "-1", "65", "two", "[2]" }) {
		EXPECT_EQ(parse(edit("idle_timeout_s: 5", std::string("idle_timeout_s: 5\ndetection_threads: ") + bad), &c,
				&err),
			  -EINVAL)
			<< bad;
		EXPECT_NE(err.find("calibd.yaml:7: detection_threads: must be"), std::string::npos) << err;
	}
}

TEST(Config, BadValuesAreErrorsWithTheirLine)
{
	struct Case {
		const char *from, *to, *line, *key;
	};
	const Case cases[] = {
		{ "format: ros", "format: png", "calibd.yaml:12:", "cameras[0].format" },
		{ "gate: { mode: none,", "gate: { mode: maybe,", "calibd.yaml:14:", "cameras[0].gate.mode" },
		{ "average_frames: 5", "average_frames: 0", "calibd.yaml:14:", "cameras[0].gate.average_frames" },
		{ "average_frames: 5", "average_frames: many", "calibd.yaml:14:", "cameras[0].gate.average_frames" },
		{ "min_gain_of_best: 0.2", "min_gain_of_best: 1.5", "calibd.yaml:14:", "cameras[0].gate.min_gain_of_best" },
		{ "min_gain_of_best: 0.2", "min_gain_of_best: 0.2, min_charuco_corners: 5", "calibd.yaml:14:",
		  "cameras[0].gate.min_charuco_corners" },
		{ "max_clients: 8", "max_clients: lots", "calibd.yaml:5:", "max_clients" },
		{ "max_clients: 8", "max_clients: 0", "calibd.yaml:5:", "max_clients" },
		{ "autostart: false", "autostart: perhaps", "calibd.yaml:13:", "cameras[0].autostart" },
		{ "\"chessboard:7x5:0.03\"", "\"chessboard:7y5:0.03\"", "calibd.yaml:21:", "cameras[1].pattern" },
		{ "time_budget_ms: 80", "time_budget_ms: -3", "calibd.yaml:16:", "cameras[0].detector.time_budget_ms" },
		// A check across keys (StopOptions::isValid) names the key, once, on its line.
		{ "max_rms_px: 0.8", "max_rms_px: 0.8, max_views: 2", "calibd.yaml:15:",
		  "cameras[0].stop.max_views: must not be below stop.min_views" },
		{ "adaptive_threshold: false", "adaptive_threshold: sometimes", "calibd.yaml:16:",
		  "cameras[0].detector.adaptive_threshold" },
		{ "log_level: debug", "log_level: chatty", "calibd.yaml:4:", "log_level" },
		{ "socket: /tmp/calibd-test.sock", "socket: relative.sock", "calibd.yaml:1:", "socket" },
		{ "name: right", "name: left", "calibd.yaml:19:", "cameras[1].name" },
		{ "name: right", "name: \"bad name/\"", "calibd.yaml:19:", "cameras[1].name" },
		{ "output: /srv/right.yaml", "output: /var/lib/calibd-test/left.yaml", "calibd.yaml:22:", "cameras[1].output" },
		{ "controls: { exposure_time_absolute: 200", "controls: { exposure_time_absolute: [1, 2]", "calibd.yaml:18:",
		  "cameras[0].controls.exposure_time_absolute" },
	};
	for (const Case &k : cases) {
		DaemonConfig c;
		c.socketPath = "/untouched";
		std::string err;
		EXPECT_EQ(parse(edit(k.from, k.to), &c, &err), -EINVAL) << k.to;
		EXPECT_NE(err.find(std::string(k.line) + " " + k.key), std::string::npos) << k.to << " -> " << err;
		EXPECT_EQ(c.socketPath, "/untouched") << "a failed parse must leave the config alone";
	}
}

// `log:` gives the default level and a level per component; `log_level` is the
// older spelling of log.level.
TEST(Config, LogLevelsPerComponent)
{
	DaemonConfig c;
	std::string err;
	ASSERT_EQ(parse(edit("log_level: debug", "log:\n  level: warn\n  v4l2: debug\n  pipeline: error"), &c, &err), 0)
		<< err;
	EXPECT_EQ(c.logLevel, "warn");
	const std::map<std::string, std::string> want = { { "v4l2", "debug" }, { "pipeline", "error" } };
	EXPECT_EQ(c.componentLogLevels, want);

	ASSERT_EQ(parse(edit("log_level: debug", "log: { socket: trace, web: off }"), &c, &err), 0) << err;
	EXPECT_EQ(c.logLevel, "info");
	EXPECT_EQ(c.componentLogLevels.size(), 2u);

	ASSERT_EQ(parse(edit("log_level: debug", "log_level: warn\nlog: { replay: debug }"), &c, &err), 0) << err;
	EXPECT_EQ(c.logLevel, "warn");
	EXPECT_EQ(c.componentLogLevels.at("replay"), "debug");

	ASSERT_EQ(parse(kGood, &c, &err), 0) << err;
	EXPECT_TRUE(c.componentLogLevels.empty());
}

TEST(Config, BadLogSectionsNameFileAndLine)
{
	struct Case {
		const char *to, *where, *what;
	};
	const Case cases[] = {
		{ "log:\n  level: info\n  usb: debug", "calibd.yaml:6: log.usb", "unknown component" },
		{ "log:\n  v4l2: chatty", "calibd.yaml:5: log.v4l2", "unknown level 'chatty'" },
		{ "log:\n  level: loud", "calibd.yaml:5: log.level", "unknown level 'loud'" },
		{ "log:\n  v4l2: [debug]", "calibd.yaml:5: log.v4l2", "must be a level" },
		{ "log: debug", "calibd.yaml:4: log", "must be a mapping" },
		{ "log_level: info\nlog: { level: debug }", "calibd.yaml:5: log.level", "log_level gives the level already" },
	};
	for (const Case &k : cases) {
		DaemonConfig c;
		std::string err;
		EXPECT_EQ(parse(edit("log_level: debug", k.to), &c, &err), -EINVAL) << k.to;
		EXPECT_NE(err.find(std::string(k.where) + ": " + k.what), std::string::npos) << k.to << " -> " << err;
	}
	DaemonConfig c;
	std::string err;
	EXPECT_EQ(parse(edit("log_level: debug", "log:\n  usb: debug"), &c, &err), -EINVAL);
	EXPECT_NE(err.find("known here: level, v4l2, libcamera, replay, pipeline, daemon, web, socket"),
		  std::string::npos)
		<< err;
}

TEST(Config, MissingRequiredKeysAndSyntaxErrors)
{
	DaemonConfig c;
	std::string err;
	EXPECT_EQ(parse(edit("    source: \"v4l2:/dev/video2\"\n", ""), &c, &err), -EINVAL);
	EXPECT_NE(err.find("cameras[1]: \"source\" is required"), std::string::npos) << err;

	EXPECT_EQ(parse("cameras: []\n", &c, &err), -EINVAL);
	EXPECT_NE(err.find("cameras"), std::string::npos) << err;

	EXPECT_EQ(parse("socket: [unclosed\n", &c, &err), -EINVAL);
	EXPECT_EQ(err.rfind("calibd.yaml:", 0), 0u) << err;

	EXPECT_EQ(parse("", &c, &err), -EINVAL);
	EXPECT_NE(err.find("calibd.yaml"), std::string::npos);
	EXPECT_EQ(parse("- just\n- a list\n", &c, &err), -EINVAL);
	EXPECT_NE(err.find("calibd.yaml"), std::string::npos);
}

TEST(Config, SeveralProblemsAreAllReported)
{
	DaemonConfig c;
	std::string err;
	std::string text = edit("format: ros", "format: png");
	text.replace(text.find("mode: none"), 10, "mode: maybe");
	EXPECT_EQ(parse(text, &c, &err), -EINVAL);
	EXPECT_NE(err.find("cameras[0].format"), std::string::npos) << err;
	EXPECT_NE(err.find("cameras[0].gate.mode"), std::string::npos) << err;
}

TEST(Config, FingerprintsSeparateChangedFromUnchangedCameras)
{
	DaemonConfig a, b, c;
	std::string err;
	ASSERT_EQ(parse(kGood, &a, &err), 0);
	ASSERT_EQ(parse(edit("source: \"v4l2:/dev/video2\"", "source: \"v4l2:/dev/video3\""), &b, &err), 0);
	EXPECT_EQ(a.cameras[0].fingerprint, b.cameras[0].fingerprint);
	EXPECT_NE(a.cameras[1].fingerprint, b.cameras[1].fingerprint);
	// A change outside the camera's section that affects it (state_dir) changes it too.
	ASSERT_EQ(parse(edit("state_dir: /var/lib/calibd-test", "state_dir: /var/lib/other"), &c, &err), 0);
	EXPECT_NE(a.cameras[0].fingerprint, c.cameras[0].fingerprint);
}

TEST(Config, LoadFileReportsUnreadableFiles)
{
	DaemonConfig c;
	std::string err;
	EXPECT_LT(loadConfigFile("/nonexistent/calibd.yaml", &c, &err), 0);
	EXPECT_NE(err.find("/nonexistent/calibd.yaml"), std::string::npos);

	char path[] = "/tmp/calibd-config-XXXXXX";
	const int fd = mkstemp(path);
	ASSERT_GE(fd, 0);
	close(fd);
	std::ofstream(path) << kGood;
	EXPECT_EQ(loadConfigFile(path, &c, &err), 0) << err;
	EXPECT_EQ(c.path, path);
	unlink(path);
}

TEST(Config, CommandLineCamera)
{
	DaemonConfig c;
	c.stateDir = "/tmp/state";
	std::string err;
	CommandLineCamera cl;
	cl.source = "replay:/data?fps=30";
	cl.pattern = "chessboard:9x6:0.025";
	cl.output = "out.yaml";
	ASSERT_EQ(addCommandLineCamera(cl, &c, &err), 0) << err;
	ASSERT_EQ(c.cameras.size(), 1u);
	EXPECT_EQ(c.cameras[0].pipeline.name, "camera");
	EXPECT_EQ(c.cameras[0].pipeline.outputPath, "/tmp/state/out.yaml");
	EXPECT_EQ(c.cameras[0].pipeline.stateDir, "/tmp/state");

	cl.pattern = "chessboard:nope";
	DaemonConfig d;
	EXPECT_EQ(addCommandLineCamera(cl, &d, &err), -EINVAL);
	EXPECT_NE(err.find("pattern"), std::string::npos) << err;
	cl.pattern = "chessboard:9x6:0.025";
	cl.source.clear();
	EXPECT_EQ(addCommandLineCamera(cl, &d, &err), -EINVAL);
}

// kalibr: Kalibr's camchain of the camera, resolved under state_dir as output
// is; it is written with the intrinsics, so it needs an output (config and
// command line alike).
TEST(Config, KalibrCamchainPath)
{
	DaemonConfig c;
	std::string err;
	ASSERT_EQ(parse(kGood, &c, &err), 0) << err;
	EXPECT_EQ(c.cameras[0].pipeline.kalibrPath, "");
	ASSERT_EQ(parse(edit("    output: left.yaml", "    output: left.yaml\n    kalibr: left-camchain.yaml"), &c, &err), 0)
		<< err;
	EXPECT_EQ(c.cameras[0].pipeline.kalibrPath, "/var/lib/calibd-test/left-camchain.yaml");
	ASSERT_EQ(parse(edit("    output: /srv/right.yaml", "    output: /srv/right.yaml\n    kalibr: /srv/chain.yaml"), &c, &err), 0)
		<< err;
	EXPECT_EQ(c.cameras[1].pipeline.kalibrPath, "/srv/chain.yaml");
	EXPECT_EQ(parse(edit("    output: left.yaml", "    kalibr: left-camchain.yaml"), &c, &err), -EINVAL);
	EXPECT_NE(err.find("cameras[0].kalibr"), std::string::npos) << err;
	EXPECT_NE(err.find("\"output\""), std::string::npos) << err;

	CommandLineCamera cl;
	cl.source = "replay:/data?fps=30";
	cl.pattern = "chessboard:9x6:0.025";
	cl.kalibr = "chain.yaml";
	DaemonConfig d;
	EXPECT_EQ(addCommandLineCamera(cl, &d, &err), -EINVAL);
	EXPECT_NE(err.find("--output"), std::string::npos) << err;
	cl.output = "out.yaml";
	DaemonConfig e;
	e.stateDir = "/tmp/state";
	ASSERT_EQ(addCommandLineCamera(cl, &e, &err), 0) << err;
	EXPECT_EQ(e.cameras[0].pipeline.kalibrPath, "/tmp/state/chain.yaml");
}

TEST(Config, ShippedExampleIsValid)
{
	DaemonConfig c;
	std::string err;
	ASSERT_EQ(loadConfigFile(CALIBD_SOURCE_DIR "/config/calibd.yaml", &c, &err), 0) << err;
	EXPECT_EQ(c.socketPath, "/run/calibd/control.sock");
	EXPECT_FALSE(c.cameras.empty());
}

// ChArUco boards calibrate (partial views): the config and the command line
// take them, and the gate's minimum of corners per partial view is a key.
TEST(Config, CharucoPatternIsAccepted)
{
	DaemonConfig c;
	std::string err;
	const std::string charuco = "pattern: \"charuco:5x7:0.03:0.022:DICT_4X4_50\"";
	ASSERT_EQ(parse(edit("pattern: \"chessboard:7x5:0.03\"", charuco), &c, &err), 0) << err;
	ASSERT_GE(c.cameras.size(), 2u);
	EXPECT_TRUE(c.cameras[1].pipeline.pattern.isCharuco());
	EXPECT_EQ(c.cameras[1].pipeline.gate.minCharucoCorners, 12);
}

namespace {

CommandLineCamera commandLineCamera(const std::string &pattern)
{
	CommandLineCamera cl;
	cl.source = "replay:/data?fps=30";
	cl.pattern = pattern;
	return cl;
}

} // namespace

TEST(Config, CharucoPatternOnTheCommandLineIsAccepted)
{
	DaemonConfig c;
	std::string err;
	CommandLineCamera cl = commandLineCamera("charuco:5x7:0.03:0.022:DICT_4X4_50");
	cl.minCharucoCorners = 6;
	EXPECT_EQ(addCommandLineCamera(cl, &c, &err), 0) << err;
	ASSERT_EQ(c.cameras.size(), 1u);
	EXPECT_TRUE(c.cameras[0].pipeline.pattern.isCharuco());
	EXPECT_EQ(c.cameras[0].pipeline.gate.minCharucoCorners, 6);
	DaemonConfig bad;
	cl.minCharucoCorners = 5;
	EXPECT_EQ(addCommandLineCamera(cl, &bad, &err), -EINVAL);
	EXPECT_NE(err.find("--min-charuco-corners"), std::string::npos) << err;
}

// --target-uncertainty and --max-views give a command-line camera its stop rule.
TEST(Config, StopRuleOnTheCommandLine)
{
	CommandLineCamera cl = commandLineCamera("chessboard:9x6:0.025");
	cl.targetUncertaintyPx = 0.05;
	cl.maxViews = 30;
	DaemonConfig c, bad;
	std::string err;
	ASSERT_EQ(addCommandLineCamera(cl, &c, &err), 0) << err;
	EXPECT_EQ(c.cameras[0].pipeline.stop.targetUncertaintyPx, 0.05);
	EXPECT_EQ(c.cameras[0].pipeline.stop.maxViews, 30);
	cl.targetUncertaintyPx = 0.0;
	cl.maxViews = 0;
	EXPECT_EQ(addCommandLineCamera(cl, &bad, &err), -EINVAL);
	EXPECT_NE(err.find("--target-uncertainty"), std::string::npos) << err;
}

// model: picks the lens model, and leaves the detector's grid check as it is
// (it follows the bend of a fisheye); a bad name is an error with its file and line.
TEST(Config, LensModel)
{
	DaemonConfig c;
	std::string err;
	ASSERT_EQ(parse(kGood, &c, &err), 0) << err;
	EXPECT_EQ(c.cameras[0].pipeline.calibrator.lens, LensKind::OpenCv5); // the default
	ASSERT_EQ(parse(edit("    output: left.yaml", "    model: opencv8\n    output: left.yaml"), &c, &err), 0) << err;
	EXPECT_EQ(c.cameras[0].pipeline.calibrator.lens, LensKind::OpenCv8);
	EXPECT_DOUBLE_EQ(c.cameras[0].pipeline.detector.maxGridResidual, DetectorOptions{}.maxGridResidual);
	ASSERT_EQ(parse(edit("    output: left.yaml", "    model: fisheye\n    output: left.yaml"), &c, &err), 0) << err;
	EXPECT_EQ(c.cameras[0].pipeline.calibrator.lens, LensKind::Fisheye);
	EXPECT_DOUBLE_EQ(c.cameras[0].pipeline.detector.maxGridResidual, DetectorOptions{}.maxGridResidual);
	ASSERT_EQ(parse(edit("time_budget_ms: 80 }", "time_budget_ms: 80, max_grid_residual: 0.3 }\n    model: equidistant"),
			&c, &err),
		  0)
		<< err;
	EXPECT_EQ(c.cameras[0].pipeline.calibrator.lens, LensKind::Fisheye);
	EXPECT_DOUBLE_EQ(c.cameras[0].pipeline.detector.maxGridResidual, 0.3);
	EXPECT_TRUE(c.cameras[0].pipeline.tracking.enabled); // the default
	ASSERT_EQ(parse(edit("time_budget_ms: 80 }", "time_budget_ms: 80, tracking: false }"), &c, &err), 0) << err;
	EXPECT_FALSE(c.cameras[0].pipeline.tracking.enabled);

	ASSERT_EQ(parse(edit("    output: left.yaml", "    model: auto\n    output: left.yaml"), &c, &err), 0) << err;
	EXPECT_TRUE(c.cameras[0].pipeline.autoModel);
	EXPECT_FALSE(c.cameras[1].pipeline.autoModel);

	EXPECT_EQ(parse(edit("    output: left.yaml", "    model: pinhole\n    output: left.yaml"), &c, &err), -EINVAL);
	EXPECT_NE(err.find("calibd.yaml:11: cameras[0].model: unknown lens model 'pinhole' (expected auto, opencv5, opencv8, "
			   "fisheye, ds (double_sphere) or eucm"),
		  std::string::npos)
		<< err;
	ASSERT_EQ(parse(edit("    output: left.yaml", "    model: ds\n    output: left.yaml"), &c, &err), 0) << err;
	EXPECT_EQ(c.cameras[0].pipeline.calibrator.lens, LensKind::DoubleSphere);
	ASSERT_EQ(parse(edit("    output: left.yaml", "    model: eucm\n    output: left.yaml"), &c, &err), 0) << err;
	EXPECT_EQ(c.cameras[0].pipeline.calibrator.lens, LensKind::Eucm);
	ASSERT_EQ(parse(edit("    output: left.yaml", "    model: double_sphere\n    output: left.yaml"), &c, &err), 0)
		<< err;
	EXPECT_EQ(c.cameras[0].pipeline.calibrator.lens, LensKind::DoubleSphere);
	EXPECT_EQ(parse(edit("time_budget_ms: 80 }", "time_budget_ms: 80, max_grid_residual: 0.9 }"), &c, &err), -EINVAL);
	EXPECT_NE(err.find("calibd.yaml:16: cameras[0].detector.max_grid_residual"), std::string::npos) << err;

	CommandLineCamera cl;
	cl.source = "replay:/data?fps=30";
	cl.pattern = "chessboard:9x6:0.025";
	cl.model = "fisheye";
	DaemonConfig d;
	ASSERT_EQ(addCommandLineCamera(cl, &d, &err), 0) << err;
	EXPECT_EQ(d.cameras[0].pipeline.calibrator.lens, LensKind::Fisheye);
	cl.model = "fish";
	DaemonConfig e;
	EXPECT_EQ(addCommandLineCamera(cl, &e, &err), -EINVAL);
	EXPECT_NE(err.find("--model: unknown lens model 'fish'"), std::string::npos) << err;
}
