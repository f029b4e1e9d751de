#pragma once

// The payloads of the control protocol (see protocol.h): every JSON object the
// daemon sends about cameras, views, calibrations, assessments and events is built
// here, from the pipeline's and core's typed values, so that a field is named in one
// place. `calibd --once --json` prints the same objects. A figure that is not finite
// is sent as null (JSON has no NaN).

#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "assessment.h"
#include "calibration_check.h"
#include "calibrator.h"
#include "calibration.h"
#include "coverage.h"
#include "cross_validation.h"
#include "detection_pool.h"
#include "pipeline_events.h"
#include "pipeline_status.h"
#include "rig_calibration.h"
#include "rig_check.h"
#include "rig_session.h"
#include "uncertainty.h"
#include "view.h"

namespace calibd::protocol {

// camera_matrix (3x3 rows), distortion [k1,k2,p1,p2,k3], rms, image_width,
// image_height, stddev by name (fx fy cx cy skew k1 k2 p1 p2 k3), per_view_rms
// [{view, rms}], views, corners_used, outliers_dropped, outlier_threshold_px (0:
// no corner was judged), dropped_views (names), unposed_views (names: views the
// start could not pose, left out of the solve), pattern, solver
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
// worst, worst_at}, predicted_diff_px {mean, worst} (null without the halves'
// covariances), held_out_rms_px {even_under_odd, odd_under_even}, fit_rms_px
// {even, odd}.
nlohmann::json toJson(const CrossValidation &cv);

// One entry of the `views` reply: id, frame, sequence, reason, gain, held_out,
// frames, accepted_unix_ms, image_size [w,h], corners (a count), rms and
// corners_dropped (a count) when `calib` used it, dropped: true when `calib` left
// it out whole and, with `withCorners`, points [[x,y], ...].
nlohmann::json toJson(const View &view, const Calibration *calib, bool withCorners);
// The `views` reply's list.
nlohmann::json viewList(const std::vector<View> &views, const Calibration *calib, bool withCorners);

// A camera's frame counters: the "frames" of status, of the frames event and of
// `--once --json`: {delivered, skipped, processed, detected, kept}.
nlohmann::json toJson(const FrameCounts &frames);

// The figures an operator reads off `calibctl status`, flat in the camera object:
// coverage {x, y, size, skew, regions [[0..1]], tilt_deg}, uncertainty, missing and,
// while not done, guidance (the sentence).
void addOperatorView(const Assessment &assessment, nlohmann::json *camera);

// One camera of the status reply.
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
	// The detection threads: the shared pool's figures, or threads 0 and the
	// cameras alone when each camera has a thread of its own.
	DetectionPoolStats detection;
};
nlohmann::json toJson(const DaemonStatus &daemon);
// "detection" of the daemon's status: {threads, cameras, dedicated, busy, steps, wait_ms_total}.
nlohmann::json toJson(const DetectionPoolStats &pool);

// The reply to a waited-for `calibrate`: ok with "calibration", or not_ready with
// the message and "error": {"reason": the CalibrationError code}.
nlohmann::json calibrateReply(const std::optional<Calibration> &calib, const CalibrationError &error,
			      const nlohmann::json &id = nullptr);

// The event message of one pipeline event (names in protocol::event), with "camera".
nlohmann::json toJson(const PipelineEvent &event, const std::string &camera);

// The web page's server counters: "http" of the daemon's status.
struct HttpCounters {
	std::string listen;
	uint64_t requests = 0;
	uint64_t refused = 0;
	uint64_t bad = 0;
	uint64_t streams = 0;
	uint64_t streamsEnded = 0;
};
nlohmann::json toJson(const HttpCounters &http);

// The reply to `web`: the page's address (with the token) and where it listens.
nlohmann::json webReply(const std::string &url, const std::string &listen);

// A rig's calibration: {reference, rms, instants {count, seen_by_all, unpaired {name: n}},
// cameras [{name, model, fx, fy, cx, cy, distortion, rms, rt_cam_ref {R, t},
// sigma_rotation_deg, sigma_translation_mm}], baseline_m (per camera: |t| of rt_cam_ref)},
// outliers_dropped, outlier_threshold_px, unposed_views [{camera, view}].
struct RigResult {
	const RigCalibration *rig = nullptr;
	std::vector<std::string> names;
	size_t instants = 0;       // instants with at least one view
	size_t instantsSeenByAll = 0;
	std::vector<uint64_t> unpaired; // per camera: views no other camera's view paired with
	std::string written;       // "" when nothing was written
};
nlohmann::json toJson(const RigResult &result);

// A live rig (RigSession): `rig` status's "rig", the status reply's "rigs" and the
// rig event's: {name, state, message, instants, duplicates, rms, distance_m,
// worst_sigma_px, target_px, guidance, saved, persist_error, cameras: [{name,
// offered, unpaired, posed, rt_cam_ref {R, t}, baseline_m, sigma_rotation_deg,
// sigma_translation_mm, projection_sigma_px, rms, image_size [w, h], kept_outlines_px
// [[[x, y], ...] per kept instant the camera saw], target_outline_px [4 x [x, y]]
// (where the target is all in view)}], target (null, or {camera, region, tilt_deg
// {about_x, about_y}, distance_m, rt_ref_board {R, t}, sigma_px, predicted_sigma_px})}.
nlohmann::json toJson(const RigStatus &status);
// The kept instants (`rig` views): [{id, t_ns, views: [{camera, frame, corners}]}],
// each view with its "points" when `corners`.
nlohmann::json toJson(const std::vector<RigInstant> &instants, const std::vector<std::string> &names, bool corners);
// The rig event ("camera": the rig's reference camera).
nlohmann::json rigEvent(const RigStatus &status, const std::string &referenceCamera);

// The result `calibd --once --json` prints: the calibration's object with the run's
// frames, decisions, timings, output, assessment and the held-out check.
struct OnceResult {
	const Calibration *calibration = nullptr;
	const CameraStatus *status = nullptr;
	const CrossValidation *heldOut = nullptr;
	std::string written; // "" when nothing was written
};
nlohmann::json toJson(const OnceResult &result);

// The check of a saved calibration (`saved`, read from `path`) against new
// views: verdict, reason, each view's RMS, the views' own model and the
// difference in its predicted sigmas (check_payloads.cpp).
nlohmann::json toJson(const CalibrationCheck &check, const CameraModel &saved, const std::string &path);
// A rig's check: its verdict, and per camera its own and its pose's in the rig.
nlohmann::json toJson(const RigCheck &check, const std::vector<std::string> &names, const std::string &path);

} // namespace calibd::protocol
