#pragma once

#include <map>
#include <optional>
#include <string>
#include <vector>

#include "detection_pool.h"
#include "pipeline.h"
#include "rig_session.h"
#include "web_address.h"

namespace calibd {

// One camera from the config file (or the command line).
struct CameraConfig {
	PipelineConfig pipeline;
	// Canonical text of everything that configures this camera: two cameras with
	// the same fingerprint need no restart on reload.
	std::string fingerprint;
};

// The web page (`http:`): off unless `listen` is set (or --http).
struct HttpConfig {
	std::optional<HttpAddress> listen; // where the page listens; nullopt = off
	int fps = 5;                       // live picture frames per second
	int width = 640;                   // live picture width, px
	int maxStreams = 32;               // live streams at once
};

// One rig (`rigs:`): cameras of `cameras:` that see one board at once, calibrated
// together (RigSession). Each camera is still calibrated alone too.
struct RigConfigEntry {
	RigConfig rig;
	std::string fingerprint;
};

// The daemon's configuration: /etc/calibd/calibd.yaml by default. See
// config/calibd.yaml for every key with its meaning.
struct DaemonConfig {
	std::string path;                                  // file it came from ("" = command line)
	std::string socketPath = "/run/calibd/control.sock";
	std::string socketGroup;                           // may use the socket besides root and our uid
	std::string stateDir = "/var/lib/calibd";
	std::string logLevel = "info";                     // trace|debug|info|warn|error|critical|off (log.level)
	std::map<std::string, std::string> componentLogLevels; // log.<component>: its own level
	int maxClients = 32;                               // control connections at once
	int idleTimeoutSec = 60;                           // idle control connections are closed (watchers exempt)
	// The cameras' shared detection threads (DetectionPool); 0: a thread per camera.
	int detectionThreads = DetectionPool::defaultThreads();
	HttpConfig http;
	std::vector<CameraConfig> cameras;
	std::vector<RigConfigEntry> rigs;

	const CameraConfig *camera(const std::string &name) const;
};

inline constexpr const char *kDefaultConfigPath = "/etc/calibd/calibd.yaml";

// Parses and validates a config document. `fileName` is used in messages, which
// name the file, the line and the key ("calibd.yaml:12: cameras[0].gate.mode: ...");
// all problems found are reported, one per line. Returns 0 or -EINVAL.
int parseConfig(const std::string &text, const std::string &fileName, DaemonConfig *config, std::string *error);
// Reads `path` and parses it. Returns 0, -errno (unreadable) or -EINVAL (invalid).
int loadConfigFile(const std::string &path, DaemonConfig *config, std::string *error);

// One camera given on the command line (calibd --source ... --pattern ...).
// A camera's name: letters, digits, '-', '_', '.', not starting with '.'; at most 64.
bool validCameraName(const std::string &name);

struct CommandLineCamera {
	std::string name = "camera";
	std::string source;
	std::string pattern;
	std::string output;
	std::string kalibr; // Kalibr's camchain.yaml, written with --output
	std::string format = "opencv";
	std::string gate = "information";
	std::string model = "opencv5";
	int minCharucoCorners = GateOptions{}.minCharucoCorners; // gate.min_charuco_corners
	double targetUncertaintyPx = StopOptions{}.targetUncertaintyPx; // stop.target_uncertainty_px
	int maxViews = StopOptions{}.maxViews;                           // stop.max_views
	double maxRmsPx = StopOptions{}.maxRmsPx;                        // stop.max_rms_px
};
// Builds the camera from command-line values into config->cameras; returns 0 or -EINVAL.
// The lens model a camera is fitted with ("opencv5", "opencv8", "fisheye", or
// their ROS distortion_model names) into p->calibrator.lens; "auto" sets
// p->autoModel (the pipeline chooses by held-out error).
// False with the reason when the name is not a model.
bool applyLensModel(const std::string &name, PipelineConfig *p, std::string *why);

// The command line's stop rule (--target-uncertainty, --max-views) into
// *stop; false with the reason when the rule it makes is not valid.
bool applyStopRule(const CommandLineCamera &cam, StopOptions *stop, std::string *why);

int addCommandLineCamera(const CommandLineCamera &cam, DaemonConfig *config, std::string *error);

// Fills in what depends on other settings (per-camera state dir, relative outputs)
// and recomputes fingerprints. parseConfig and addCommandLineCamera call it.
void finalizeConfig(DaemonConfig *config);

} // namespace calibd
