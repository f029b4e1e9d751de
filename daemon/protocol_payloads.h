#pragma once

// The payloads of the control protocol (see protocol.h): every JSON object the
// daemon sends about cameras, views, calibrations and assessments is built here, so
// that a field is named in one place. `calibd --once --json` prints the same
// objects. A figure that is not finite is sent as null (JSON has no NaN).

#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "assessment.h"
#include "calibrator.h"
#include "calibration.h"
#include "coverage.h"
#include "cross_validation.h"
#include "uncertainty.h"
#include "view.h"

namespace calibd::protocol {

// camera_matrix (3x3 rows), distortion [k1,k2,p1,p2,k3], rms, image_width,
// image_height, stddev by name (fx fy cx cy skew k1 k2 p1 p2 k3), per_view_rms
// [{view, rms}], views, corners_used, outliers_dropped, outlier_threshold_px (0:
// no corner was judged), dropped_views (names), pattern, solver
// {iterations, termination, converged, usable, warm_start, time_ms, initial_cost,
// final_cost}.
nlohmann::json toJson(const Calibration &calib);

// {valid} and, when valid, worst_px, mean_px, worst_at [x,y], distance_m,
// grid [cols,rows], rotation_aligned, values (rows arrays of cols numbers: the
// 1-sigma uncertainty at each grid point, px; null where undefined).
nlohmann::json toJson(const ProjectionUncertainty &u);

// {views, grid: {cols, rows, counts}, occupied, corners_covered, missing_corners,
//  progress: {x, y, size, skew}, tilt_deg: {about_x: [lo,hi], about_y: [lo,hi]} | null}
nlohmann::json toJson(const Coverage &coverage);

// null when not valid; else {region, target_px [x,y], tilt_deg {about_x, about_y},
// distance_m, predicted_worst_px, gain, text, outline_px [[x,y] x 4]: the board's
// outer corners at the suggested pose, top-left first, clockwise; absent when
// not computable}.
nlohmann::json toJson(const Guidance &guidance);

// {done, stop_reason (null while not done), missing, warnings, views,
//  focal_rel_sigma, uncertainty, coverage, guidance}
nlohmann::json toJson(const Assessment &assessment);

// {valid} and error when not valid; else views {even, odd}, model_diff_px {mean,
// worst, worst_at}, held_out_rms_px {even_under_odd, odd_under_even}, fit_rms_px
// {even, odd}.
nlohmann::json toJson(const CrossValidation &cv);

// One entry of the `views` reply: id, frame, sequence, reason, gain, held_out,
// frames, accepted_unix_ms, image_size [w,h], corners (a count), rms and
// corners_dropped (a count) when `calib` used it, dropped: true when `calib` left
// it out whole and, with `withCorners`, points [[x,y], ...].
nlohmann::json toJson(const View &view, const Calibration *calib, bool withCorners);
// The `views` reply's list.
nlohmann::json viewList(const std::vector<View> &views, const Calibration *calib, bool withCorners);

// A camera's frame counters: the "frames" of status and of the frames event.
struct FrameCounts {
	uint64_t total = 0;     // delivered by the source
	uint64_t skipped = 0;   // not looked at (a newer frame replaced it)
	uint64_t processed = 0; // looked at by the detector
	uint64_t detected = 0;  // with a board found
	uint64_t accepted = 0;  // views kept
};
nlohmann::json toJson(const FrameCounts &frames);

// The figures an operator reads off `calibctl status`, flat in the camera object:
// coverage {x, y, size, skew, regions [[0..1]], tilt_deg}, uncertainty, missing and,
// while not done, guidance (the sentence).
void addOperatorView(const Assessment &assessment, nlohmann::json *camera);

// The last frame the detector looked at: "last_frame" of a camera's status.
struct LastFrame {
	uint64_t sequence = 0;
	bool found = false;       // the board was found
	std::string decision;     // the gate's reason (a name of gateReasonNames(), or "done", "averaged")
};

// One camera of the status reply: what the pipeline reports, gathered under its
// locks and turned into JSON outside them.
struct CameraStatus {
	std::string name;
	std::string source;            // the source URI
	std::string pattern;
	std::string output;
	FrameCounts frames;
	std::optional<std::map<std::string, uint64_t>> sourceCounters; // none while no source is open
	std::string state;
	std::string stateMessage;
	size_t views = 0;
	bool fromDisk = false;              // views and calibration come from the state directory
	std::optional<std::string> identity; // the camera's stable identity, once known
	std::map<std::string, uint64_t> decisions; // gate decisions by reason
	double detectMedianMs = 0.0;
	double solveMedianMs = 0.0;
	double solveLastMs = 0.0;
	std::optional<Calibration> calibration;
	bool done = false;
	std::optional<Assessment> assessment;
	std::optional<CalibrationError> calibrationError; // the last solve's failure
	std::string persistError;      // journal or output write errors, "" when none
	std::optional<LastFrame> lastFrame; // none before the first frame (then null)
};
nlohmann::json toJson(const CameraStatus &camera);

// The daemon's own part of the status reply.
struct DaemonStatus {
	std::string version;
	int64_t pid = 0;
	int64_t uptimeSec = 0;
	std::string configPath;
	size_t clients = 0;
	size_t watchers = 0;
	std::map<std::string, uint64_t> control; // the control server's counters
};
nlohmann::json toJson(const DaemonStatus &daemon);

// The reply to a waited-for `calibrate`: ok with "calibration", or not_ready with
// the message and "error": {"reason": the CalibrationError code}.
nlohmann::json calibrateReply(const std::optional<Calibration> &calib, const CalibrationError &error,
			      const nlohmann::json &id = nullptr);

// Events, one builder each (names in protocol::event). The pipeline's sink adds
// "camera".
nlohmann::json stateEvent(const std::string &state, const std::string &message);
nlohmann::json sourceEvent(const std::string &kind, const std::string &message); // kind "stall" or "error"
nlohmann::json viewAcceptedEvent(const View &view, size_t viewsKept);
nlohmann::json viewAveragedEvent(uint64_t viewId, int frames);
nlohmann::json framesEvent(const FrameCounts &frames);
nlohmann::json calibrationEvent(const Calibration &calib);
nlohmann::json assessmentEvent(const Assessment &assessment);
nlohmann::json guidanceEvent(const Guidance &guidance);
nlohmann::json savedEvent(const std::string &path);

} // namespace calibd::protocol
