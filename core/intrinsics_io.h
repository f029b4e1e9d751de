#pragma once

#include <optional>
#include <string>

#include "calibration.h"

namespace calibd {

enum class OutputFormat { OpenCv, Ros };

std::optional<OutputFormat> parseOutputFormat(const std::string &s);

// Renders a calibration as text. OpenCv: a FileStorage document (%YAML:1.0,
// image_width, image_height, camera_matrix and distortion_coefficients as
// !!opencv-matrix, avg_reprojection_error) plus standard deviations, per-view
// errors, the views, pattern, date, version and solver summary. Ros: the
// camera_info layout camera_calibration_parsers reads.
std::string renderIntrinsics(const Calibration &calib, OutputFormat format, const std::string &cameraName);

// Renders and writes atomically (see writeFileAtomic). Returns 0 or -errno, message in *error.
int writeIntrinsics(const std::string &path, const Calibration &calib, OutputFormat format,
		    const std::string &cameraName, std::string *error);

// Reads back K, distortion, size, RMS (and what else is there) from either layout.
std::optional<Calibration> readIntrinsics(const std::string &path, std::string *error);
std::optional<Calibration> parseIntrinsics(const std::string &text, std::string *error);

} // namespace calibd
