#pragma once

// The calibration pipeline of one camera, as a library (calibd_pipeline): core
// and drivers wired into threads, with no sockets and no systemd. `calibd --once`
// and the daemon both run it. Its parts are in pipeline/ (see README.md there).
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <opencv2/core/mat.hpp>

#include "assessment.h"
#include "calibrator.h"
#include "board_tracker.h"
#include "detector.h"
#include "frame_source.h"
#include "intrinsics_io.h"
#include "pipeline_events.h"
#include "pipeline_status.h"
#include "pose_gate.h"
#include "view.h"

namespace calibd {

class DetectionPool;

// Everything one camera's pipeline needs. Filled from the config file or the command line.
struct PipelineConfig {
	std::string name = "camera";        // operator-facing camera name
	std::string sourceUri;              // replay:..., v4l2:..., libcamera:...
	// When set, makes the source instead of sourceUri (which then only names
	// it): a source that is not a driver, such as a test's virtual camera.
	// Called on the thread that opens, at every open; nullptr fails the open
	// with the reason in *error.
	std::function<std::unique_ptr<FrameSource>(std::string *error)> sourceFactory;
	PatternSpec pattern;
	std::string outputPath;             // where the intrinsics YAML goes ("" = nowhere)
	OutputFormat outputFormat = OutputFormat::OpenCv;
	// Kalibr's camchain.yaml of this camera, written with the intrinsics ("" = none;
	// camchain_io.h: an opencv5 camera's k3 is dropped and its cost logged).
	std::string kalibrPath;
	DetectorOptions detector;
	// Following the board from frame to frame on a video (BoardTracker): the
	// detection worker tries it before the search, on the frames after one
	// where the board was found.
	TrackerOptions tracking;
	GateOptions gate;
	StopOptions stop;                   // when collecting views is done
	CalibratorOptions calibrator;
	// model: auto — fit the candidate lens models on the views (on the solver
	// thread: at every solve until a rule has chosen, from 4 views on by
	// leave-one-out, from 8 by the even/odd halves; then at full solves) and
	// solve with the one model_selection.h keeps; calibrator.lens is used until
	// there are enough views to choose. Without it, a bad full solve (failed,
	// or above stop.max_rms_px) names a model that fits the views, if one does.
	bool autoModel = false;
	std::string stateDir;               // "" = no persistence (one-shot runs)
	bool autoStart = true;              // start capturing when the daemon starts
	bool saveWhenDone = true;           // write outputPath when the stopping rule is met
	std::map<std::string, std::string> controls; // device control locks (name -> value)
	// One-shot run (calibd --once): no retry when the source cannot be opened, no
	// reconnection, the pipeline finishes when the source ends.
	bool oneShot = false;
	// Every this many solves, solve from the closed form instead of warm-starting,
	// so the incremental estimate cannot drift.
	int fullSolveEvery = 8;
	// Called (on the detection thread) with every detection of the board that is
	// inside the image, sharp and, on a video, still (the gate's quality
	// checks, whatever the gate then decides and whether collecting is done): a
	// rig pairs them with its other cameras'. Must not block.
	std::function<void(const Detection &)> onStillDetection;
	// The detection threads this camera shares with others (detection_pool.h);
	// null: the pipeline makes a pool of one thread of its own. A lossless source
	// (stills, an unpaced replay) is given a thread of its own in a shared pool.
	std::shared_ptr<DetectionPool> detectionPool;
};

// One camera: source -> latest-frame slot -> detector -> gate -> view store ->
// solver -> results. Owns its threads. All public methods are thread-safe.
// Events (pipeline_events.h) are delivered to the sink from the pipeline's threads;
// the sink must not block (the daemon queues them for its loop).
class Pipeline {
public:
	using State = PipelineState;
	using EventSink = calibd::EventSink;

	Pipeline(PipelineConfig config, EventSink sink);
	Pipeline(const Pipeline &) = delete;
	Pipeline &operator=(const Pipeline &) = delete;
	~Pipeline();

	// Loads the journal (if stateDir is set), then opens the source and starts
	// capture unless `capture` is false. Returns 0 or -errno (message in *error);
	// a source that cannot be opened leaves the pipeline Failed and retrying.
	int start(bool capture, std::string *error);
	void stopCapture();            // the operator's `stop`
	int startCapture(std::string *error); // the operator's `start`
	void shutdown();               // stops everything, joins threads; idempotent

	// Blocks until a finite source has ended and the last solve has finished.
	void waitFinished();

	void requestCapture();         // accept the next good detection regardless of gain
	// Solves now on the solver thread; blocks until that solve is done when wait is true.
	std::optional<Calibration> calibrateNow(bool wait, CalibrationError *error);
	// Writes the current calibration (to `path`, or the configured output). Refuses
	// (returns -EINVAL, says why) when there is no usable calibration.
	int save(const std::string &path, std::string *written, std::string *error);
	void reset();
	bool discard(uint64_t viewId);

	// What a one-line summary needs, without copying views or calibration.
	struct Summary {
		State state = State::Idle;
		std::string stateMessage; // why reconnecting or failed, as in status()
		size_t views = 0;
		std::optional<double> rms; // of the latest calibration
		bool fromDisk = false;     // shown from the state directory; the source has not opened
	};

	State state() const;
	Summary summary() const;
	std::vector<View> views() const;
	// The views as they are now: an immutable snapshot, no copy.
	std::shared_ptr<const std::vector<View>> viewsSnapshot() const;
	std::optional<Calibration> calibration() const;
	std::optional<CalibrationError> lastError() const;
	CameraStatus status() const;            // a camera of `status`
	// The assessment of the latest calibration (stop rule, uncertainty, coverage,
	// guidance); null before the first calibration.
	std::shared_ptr<const Assessment> assessment() const;
	bool done() const;                      // the stop rule was met
	// PNG of the latest frame as liveImage() draws it, full size.
	std::optional<std::vector<uint8_t>> snapshotPng() const;
	// The latest processed frame as BGR, downscaled to at most `maxWidth` pixels
	// wide (<= 0: full size), with its detection, the gate's decision, the
	// accepted corners' coverage and the guidance (drawLivePicture() in
	// core/pictures.h, drawn now, not by the worker); nullopt before the
	// first frame. `frameSeq` (if given) receives the frame's sequence number, so
	// a client streaming the picture can tell a new frame from the last one;
	// `frameTimestampNs` (if given) its capture time (CLOCK_MONOTONIC).
	std::optional<cv::Mat> liveImage(int maxWidth, uint64_t *frameSeq = nullptr,
					 int64_t *frameTimestampNs = nullptr) const;

	// PNG of the report (drawReport() in core/pictures.h): coverage and
	// uncertainty heat maps, residuals, progress and the calibration's figures;
	// nullopt while the image size is unknown (no view, no calibration).
	std::optional<std::vector<uint8_t>> reportPng() const;

	const PipelineConfig &config() const { return config_; }
	PipelineCounters counters() const;
	// Median detection time so far, ms.
	double detectMedianMs() const;
	double lastSolveMs() const;

	// True while the pipeline is making progress or deliberately idle (for the watchdog).
	bool healthy() const;

private:
	struct Impl;
	PipelineConfig config_; // before impl_, which refers to it
	std::unique_ptr<Impl> impl_;
};

} // namespace calibd
