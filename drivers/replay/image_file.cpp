#include "image_file.h"

#include <cstring>
#include <fstream>
#include <vector>

#include <opencv2/imgcodecs.hpp>

namespace calibd {

const char *imageFormatOf(const uint8_t *data, size_t size)
{
	auto starts = [&](const char *magic, size_t n, size_t at = 0) {
		return size >= at + n && std::memcmp(data + at, magic, n) == 0;
	};
	if (starts("\xFF\xD8\xFF", 3))
		return "jpeg";
	if (starts("\x89PNG\r\n\x1A\n", 8))
		return "png";
	if (starts("BM", 2) && size >= 26)
		return "bmp";
	if (starts("II*\0", 4) || starts("MM\0*", 4))
		return "tiff";
	// P1..P6 (PBM/PGM/PPM), then whitespace.
	if (size >= 3 && data[0] == 'P' && data[1] >= '1' && data[1] <= '6' &&
	    (data[2] == ' ' || data[2] == '\n' || data[2] == '\r' || data[2] == '\t'))
		return "pnm";
	if (starts("RIFF", 4) && starts("WEBP", 4, 8))
		return "webp";
	return nullptr;
}

cv::Mat decodeGreyImage(const uint8_t *data, size_t size, std::string *error)
{
	if (!data || size == 0) {
		*error = "empty file";
		return {};
	}
	if (size > static_cast<size_t>(INT32_MAX)) {
		*error = "file too large";
		return {};
	}
	const char *format = imageFormatOf(data, size);
	if (!format) {
		*error = "not a JPEG, PNG, BMP, TIFF, PNM or WebP image";
		return {};
	}
	cv::Mat grey;
	try {
		const cv::Mat buf(1, static_cast<int>(size), CV_8UC1, const_cast<uint8_t *>(data));
		grey = cv::imdecode(buf, cv::IMREAD_GRAYSCALE);
	} catch (const cv::Exception &) {
		grey.release();
	}
	if (grey.empty() || grey.type() != CV_8UC1) {
		*error = std::string("corrupt ") + format + " image";
		return {};
	}
	return grey;
}

cv::Mat readGreyImage(const std::string &path, std::string *error, size_t maxBytes, std::vector<uint8_t> *scratch)
{
	std::ifstream in(path, std::ios::binary | std::ios::ate);
	if (!in) {
		*error = std::string("cannot open it: ") + std::strerror(errno);
		return {};
	}
	const std::streamoff end = in.tellg();
	if (end < 0) {
		*error = "cannot read it";
		return {};
	}
	if (static_cast<uint64_t>(end) > maxBytes) {
		*error = "larger than " + std::to_string(maxBytes >> 20) + " MiB";
		return {};
	}
	std::vector<uint8_t> own;
	std::vector<uint8_t> &bytes = scratch ? *scratch : own;
	const auto size = static_cast<size_t>(end);
	if (bytes.size() < size)
		bytes.resize(size);
	in.seekg(0);
	if (size > 0 && !in.read(reinterpret_cast<char *>(bytes.data()), end)) {
		*error = "cannot read it";
		return {};
	}
	return decodeGreyImage(bytes.data(), size, error);
}

} // namespace calibd
