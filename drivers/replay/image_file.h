#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include <opencv2/core/mat.hpp>

namespace calibd {

// Recorded images are decoded by OpenCV, but only in the formats a camera
// recording comes in: JPEG, PNG, BMP, TIFF, PNM (PGM/PPM) and WebP, told by
// their signatures. OpenCV would otherwise hand bytes to whichever codec claims
// them, among them DICOM (GDCM), whose reader asserts -- aborts the process -- on
// a malformed file; a directory of images must not be able to do that.

// "jpeg", "png", "bmp", "tiff", "pnm" or "webp"; nullptr for anything else.
const char *imageFormatOf(const uint8_t *data, size_t size);

// Decodes to 8-bit grey. An empty Mat, and why in *error, for a format not in
// the list above or bytes that do not decode. Never throws.
cv::Mat decodeGreyImage(const uint8_t *data, size_t size, std::string *error);

// Reads and decodes a file (at most maxBytes of it). Never throws. `scratch`,
// when given, holds the file's bytes and is reused from call to call (no
// allocation, no page faults per frame once it has grown to the largest file).
cv::Mat readGreyImage(const std::string &path, std::string *error, size_t maxBytes = size_t(512) << 20,
		      std::vector<uint8_t> *scratch = nullptr);

} // namespace calibd
