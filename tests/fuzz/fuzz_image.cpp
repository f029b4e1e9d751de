// The image decode paths: what the replay driver reads from files (cv::imdecode to
// grey) and the MJPEG decoder of the V4L2 driver, on arbitrary bytes.
#include <cstdint>
#include <vector>

#include <opencv2/imgcodecs.hpp>

#ifdef CALIBD_FUZZ_MJPEG
#include "mjpeg_decoder.h"
#endif

extern "C" int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
	if (size < 2)
		return 0;
	try {
		const cv::Mat buf(1, static_cast<int>(size), CV_8UC1, const_cast<uint8_t *>(data));
		cv::Mat grey = cv::imdecode(buf, cv::IMREAD_GRAYSCALE);
		if (!grey.empty() && grey.type() != CV_8UC1)
			__builtin_trap();
	} catch (const cv::Exception &) {
		// OpenCV reports some corrupt files by exception; the driver catches it too.
	}
#ifdef CALIBD_FUZZ_MJPEG
	static calibd::MjpegDecoder decoder;
	// Fixed sizes the driver would have negotiated; the decoder must refuse mismatches.
	static std::vector<uint8_t> out(640 * 480);
	(void)decoder.decodeToGrey(data, size, 640, 480, out.data(), 640);
#endif
	return 0;
}
