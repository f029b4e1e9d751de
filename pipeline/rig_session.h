#pragma once

// A rig calibrated live: the cameras of one rig (each its own Pipeline) offer
// every still, sharp detection of the board; frames of different cameras taken
// within the sync tolerance are one instant (StreamPairer); an instant is kept
// when it is no duplicate of a kept one in every camera that saw it; after each
// kept instant the rig is solved jointly (calibrateRig), started from each
// camera's own calibration. Kept instants are journaled (one JSON line each,
// appended and synced before the instant counts) and reloaded at start: a
// restart or kill -9 loses none. Everything that touches the disk or solves runs
// on the session's own thread; the public methods only queue or copy.
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <functional>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "calibration.h"
#include "detection.h"
#include "instant_pairing.h"
#include "pattern.h"
#include "pipeline_status.h"
#include "rig_calibration.h"
#include "view.h"

namespace calibd {

// When collecting instants is done. The rig's uncertainty is read as pixels (as
// mrcal does): for each camera, its pose's 1-sigma rotation and translation
// moved into the projection of a point the reference sees at `distanceM`,
// fx * sqrt(sigma_rot^2 + (sigma_t / d)^2). The default 0.2 px is twice the
// single camera's target: the rig's error adds to each camera's own.
struct RigStopOptions {
	double targetPx = 0.2;
	double distanceM = 0.0; // 0: the median depth of the boards seen
	int minInstants = 6;    // never done with fewer (the covariance of few instants is optimistic)
	int maxInstants = 200;  // the budget: done at this many whatever the uncertainty
	bool isValid(std::string *why) const;
};

struct RigConfig {
	std::string name;
	std::vector<std::string> cameras;  // the first is the reference
	int64_t syncToleranceNs = 8000000; // frames closer than this are one instant
	std::string outputPath;            // the rig's OpenCV file ("" = none); its camchain and ROS files beside it
	std::string stateDir;              // where the journal goes ("" = none)
	PatternSpec pattern;
	double duplicatePx = 3.0;          // an instant whose every view is this close to a kept one's is a duplicate
	RigStopOptions stop;
	bool saveWhenDone = true;
};

// One kept instant: a view per camera that saw the board (none where it did not).
struct RigInstant {
	uint64_t id = 0;
	int64_t timestampNs = 0;
	std::vector<std::optional<View>> views;
};

struct RigCameraStatus {
	std::string name;
	uint64_t offered = 0;  // still detections offered
	uint64_t unpaired = 0; // of them, taken by no instant
	bool posed = false;    // the joint solve placed it
	RtCamBoard rtCamRef;
	PoseSigma sigma;
	double projectionSigmaPx = 0.0; // see RigStopOptions
	double rms = 0.0;
	double baselineM = 0.0;
	cv::Size imageSize; // the camera's image, the frame of the pixels below
	// RigTarget's board outline in this camera's pixels (the board's outer corners:
	// top-left, top-right, bottom-right, bottom-left); empty where it is not all in view.
	std::vector<cv::Point2d> targetOutline;
	// The overlap coverage: each kept instant's board in this camera (the convex
	// outline of the corners it saw), one polygon per instant it saw.
	std::vector<std::vector<cv::Point2d>> keptOutlines;
	// The camera's own pipeline (RigHub::addCameraStates fills them; the session
	// knows no pipeline): nullopt where none runs the camera.
	std::optional<PipelineState> pipelineState;
	std::string pipelineMessage;
};

// Where the rig's next instant helps most (rig_guidance.h): a board pose in the
// reference camera that the reference and the camera whose pose is least
// certain both see whole, at a place and tilt of HypotheticalView's kind.
struct RigTarget {
	bool valid = false;
	std::string region;         // of the reference's picture: "top-left corner", "centre", ...
	double tiltAboutXDeg = 0.0; // as Guidance's: positive, bottom edge away
	double tiltAboutYDeg = 0.0; // positive: left edge away
	double distanceM = 0.0;     // depth of the board's centre in the reference
	size_t camera = 0;          // the camera it is chosen for (its pose the least certain)
	RtCamBoard rtRefBoard;      // the board in the reference's coordinates
	double sigmaPx = 0.0;       // that camera's projection sigma now (RigCameraStatus's)
	double predictedSigmaPx = 0.0; // and with the instant added; 0 when not predicted
};

struct RigStatus {
	enum class State { Waiting, Collecting, Done, Failed };
	std::string name;
	State state = State::Waiting;
	std::string message;  // why waiting or failed; what is missing while collecting
	size_t instants = 0;  // kept
	uint64_t duplicates = 0;
	std::vector<RigCameraStatus> cameras;
	std::optional<double> rms;
	double distanceM = 0.0;   // where projectionSigmaPx is taken
	double worstSigmaPx = 0.0;
	double targetPx = 0.0;
	std::string guidance;     // for the operator
	RigTarget target;         // the instant the guidance asks for (valid while collecting)
	std::string saved;        // last file written
	std::string persistError; // the journal's last error ("" = none)
	// The cameras the rig cannot take instants from now, and why ("right is
	// reconnecting: ..."); "" when every camera captures. RigHub::addCameraStates.
	std::string attention;
};
const char *rigStateName(RigStatus::State s); // "waiting", "collecting", "done", "failed"

class RigSession {
public:
	// Camera c's own latest calibration (called from the session's thread).
	using CalibrationOf = std::function<std::optional<Calibration>(size_t camera)>;
	// Called from the session's thread after each change; must not block.
	using Sink = std::function<void(const RigStatus &)>;

	RigSession(RigConfig config, CalibrationOf calibrationOf, Sink sink);
	RigSession(const RigSession &) = delete;
	RigSession &operator=(const RigSession &) = delete;
	~RigSession();

	// Loads the journal, starts the thread. Returns 0 or -errno with *error.
	int start(std::string *error);
	void shutdown();

	// A still, sharp detection of camera `camera` (any thread; queued).
	void offer(size_t camera, const Detection &det);
	// The sources ended: pairs what is pending, solves, and returns when done.
	void finish();

	RigStatus status() const;
	std::vector<RigInstant> instants() const;
	std::optional<RigCalibration> calibration() const;
	bool discard(uint64_t id);
	void reset();
	// Writes the rig's files (to `path`, or the configured output); -ENODATA
	// without a calibration, -errno when a file cannot be written.
	int save(const std::string &path, std::string *written, std::string *error);
	// The rig from above with its figures as a PNG (drawRigReport); nullopt
	// before the first joint solve.
	std::optional<std::vector<uint8_t>> reportPng() const;

	const RigConfig &config() const { return config_; }

private:
	struct Offer {
		size_t camera;
		Detection det;
	};
	void run();
	void takeOffers(std::deque<Offer> *offers);
	void consider(const StreamPairer::Group &group);
	bool duplicate(const RigInstant &in) const;
	void keep(RigInstant in);
	void solve();
	void publish();
	void rewriteJournal();
	std::string journalPath() const;

	const RigConfig config_;
	const CalibrationOf calibrationOf_;
	const Sink sink_;

	// Session thread only.
	StreamPairer pairer_;
	// The detections the pairer may still take: token bufferedBase_ + i at [i].
	std::deque<Detection> buffered_;
	uint64_t bufferedBase_ = 0;
	static constexpr size_t kBuffered = 512; // frames the pairer's horizon can hold, with room
	uint64_t nextToken_ = 0;

	mutable std::mutex mutex_; // the state below; never held during I/O or a solve
	std::condition_variable wake_;
	std::deque<Offer> queue_;
	bool stop_ = false;
	uint64_t flushDone_ = 0, flushAsked_ = 0;
	bool rewrite_ = false;
	std::vector<RigInstant> kept_;
	uint64_t nextId_ = 1;
	uint64_t generation_ = 0; // bumped by discard/reset: a solve of older instants is dropped
	std::shared_ptr<const RigCalibration> rig_;
	std::vector<uint64_t> rigInstants_; // the ids of the instants rig_ was solved on, in its order
	RigStatus status_;
	std::condition_variable finished_;
	std::thread thread_;
};

} // namespace calibd
