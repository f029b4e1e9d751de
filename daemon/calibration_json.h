#pragma once

#include <nlohmann/json.hpp>

#include "calibration.h"

namespace calibd {

// The JSON form of a calibration used by `calibd --once --json`, `status` and events:
// camera_matrix (3x3 rows), distortion [k1,k2,p1,p2,k3], rms, image size, stddev by
// name (fx fy cx cy k1 k2 p1 p2 k3, plus skew when it was freed), per-view RMS,
// views, solver summary.
nlohmann::json calibrationToJson(const Calibration &calib);

} // namespace calibd
