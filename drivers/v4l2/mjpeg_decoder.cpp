#include "mjpeg_decoder.h"

#include <cerrno>

#include <turbojpeg.h>

namespace calibd {

MjpegDecoder::MjpegDecoder() : handle_(tjInitDecompress()) {}

MjpegDecoder::~MjpegDecoder()
{
	if (handle_)
		tjDestroy(static_cast<tjhandle>(handle_));
}

void MjpegDecoder::resetHandle()
{
	// A handle that failed mid-stream can keep libjpeg's state; only corrupt frames pay for this.
	if (handle_)
		tjDestroy(static_cast<tjhandle>(handle_));
	handle_ = tjInitDecompress();
}

int MjpegDecoder::decodeToGrey(const uint8_t *data, size_t size, uint32_t width, uint32_t height, uint8_t *dst,
			       size_t dstStride)
{
	if (!handle_) {
		lastError_ = "libjpeg-turbo decoder could not be created";
		return -EINVAL;
	}
	// The smallest valid JPEG is well over 100 bytes; also guards the SOI check.
	if (!data || size < 128 || data[0] != 0xff || data[1] != 0xd8) {
		lastError_ = "not a JPEG frame (" + std::to_string(size) + " bytes)";
		return -EINVAL;
	}
	tjhandle h = static_cast<tjhandle>(handle_);
	int w = 0, hgt = 0, subsamp = 0, colorspace = 0;
	if (tjDecompressHeader3(h, data, static_cast<unsigned long>(size), &w, &hgt, &subsamp, &colorspace) != 0) {
		lastError_ = std::string("corrupt JPEG header: ") + tjGetErrorStr2(h);
		resetHandle();
		return -EINVAL;
	}
	if (w != static_cast<int>(width) || hgt != static_cast<int>(height)) {
		lastError_ = "JPEG is " + std::to_string(w) + "x" + std::to_string(hgt) + ", stream is " +
			     std::to_string(width) + "x" + std::to_string(height);
		return -EINVAL;
	}
	// TJFLAG_STOPONWARNING: a truncated or damaged frame is an error, not a grey smear.
	if (tjDecompress2(h, data, static_cast<unsigned long>(size), dst, w, static_cast<int>(dstStride), hgt,
			  TJPF_GRAY, TJFLAG_STOPONWARNING | TJFLAG_NOREALLOC) != 0) {
		lastError_ = std::string("corrupt JPEG data: ") + tjGetErrorStr2(h);
		resetHandle();
		return -EINVAL;
	}
	return 0;
}

} // namespace calibd
