#pragma once

#include <cstddef>
#include <cstdint>
#include <string>

namespace calibd {

// Decodes (M)JPEG frames straight to 8-bit grey with libjpeg-turbo into a buffer
// the caller preallocated. One decoder per capture thread (not thread-safe).
class MjpegDecoder {
public:
	MjpegDecoder();
	MjpegDecoder(const MjpegDecoder &) = delete;
	MjpegDecoder &operator=(const MjpegDecoder &) = delete;
	~MjpegDecoder();

	bool isValid() const { return handle_ != nullptr; }

	// Decodes `size` bytes into dst (width x height, row stride dstStride). The
	// JPEG must have exactly that size. Returns 0, or -EINVAL for a corrupt or
	// mismatched frame (message in lastError()).
	int decodeToGrey(const uint8_t *data, size_t size, uint32_t width, uint32_t height, uint8_t *dst,
			 size_t dstStride);

	const std::string &lastError() const { return lastError_; }

private:
	void resetHandle();

	void *handle_ = nullptr; // tjhandle
	std::string lastError_;
};

} // namespace calibd
