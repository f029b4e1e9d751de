// The image decode paths: what the replay driver reads from files
// (decodeGreyImage: a signature check, then cv::imdecode to grey) and the MJPEG
// decoder of the V4L2 driver, on arbitrary bytes.
#include <cstdint>
#include <string>
#include <vector>

#include "image_file.h"

#ifdef CALIBD_FUZZ_MJPEG
#include "mjpeg_decoder.h"
#endif

extern "C" int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
	if (size < 2)
		return 0;
	std::string error;
	const cv::Mat grey = calibd::decodeGreyImage(data, size, &error);
	if (!grey.empty() && grey.type() != CV_8UC1)
		__builtin_trap();
	if (grey.empty() && error.empty())
		__builtin_trap();
#ifdef CALIBD_FUZZ_MJPEG
	static calibd::MjpegDecoder decoder;
	// Fixed sizes the driver would have negotiated; the decoder must refuse mismatches.
	static std::vector<uint8_t> out(640 * 480);
	(void)decoder.decodeToGrey(data, size, 640, 480, out.data(), 640);
#endif
	return 0;
}
