#include "v4l2_format.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>

#include <opencv2/imgproc.hpp>

namespace calibd {

std::string fourccToString(uint32_t fourcc)
{
	std::string s;
	for (int i = 0; i < 4; ++i) {
		const char c = static_cast<char>((fourcc >> (8 * i)) & 0xff);
		s += std::isprint(static_cast<unsigned char>(c)) ? c : '?';
	}
	while (!s.empty() && s.back() == ' ')
		s.pop_back();
	return s;
}

uint32_t fourccFromString(const std::string &name)
{
	std::string n;
	for (char c : name)
		n += static_cast<char>(std::toupper(static_cast<unsigned char>(c)));
	if (n == "GREY" || n == "GRAY" || n == "Y8" || n == "Y800")
		return kFourccGrey;
	if (n == "YUYV" || n == "YUY2")
		return kFourccYuyv;
	if (n == "NV12")
		return kFourccNv12;
	if (n == "MJPG" || n == "MJPEG")
		return kFourccMjpeg;
	if (n == "JPEG")
		return kFourccJpeg;
	return 0;
}

bool isSupportedFourcc(uint32_t fourcc)
{
	return pixelFormatFor(fourcc).has_value();
}

std::optional<PixelFormat> pixelFormatFor(uint32_t fourcc)
{
	switch (fourcc) {
	case kFourccGrey:
		return PixelFormat::Grey;
	case kFourccYuyv:
		return PixelFormat::YUYV;
	case kFourccNv12:
		return PixelFormat::NV12;
	case kFourccMjpeg:
	case kFourccJpeg:
		return PixelFormat::MJPEG;
	default:
		return std::nullopt;
	}
}

bool FrameSizeDesc::contains(uint32_t w, uint32_t h) const
{
	if (w < minWidth || w > maxWidth || h < minHeight || h > maxHeight)
		return false;
	const uint32_t sw = std::max<uint32_t>(stepWidth, 1);
	const uint32_t sh = std::max<uint32_t>(stepHeight, 1);
	return (w - minWidth) % sw == 0 && (h - minHeight) % sh == 0;
}

namespace {

std::string formatFps(double fps)
{
	char buf[32];
	if (std::fabs(fps - std::round(fps)) < 1e-3)
		std::snprintf(buf, sizeof(buf), "%.0f", fps);
	else
		std::snprintf(buf, sizeof(buf), "%.2f", fps);
	return buf;
}

bool fpsMatches(double a, double b)
{
	return std::fabs(a - b) <= 0.01 * std::max(a, b);
}

// Largest size of `d` within the bounds (0 = unbounded); false when none fits.
bool largestWithin(const FrameSizeDesc &d, uint32_t boundW, uint32_t boundH, uint32_t *w, uint32_t *h)
{
	uint32_t cw = d.maxWidth, ch = d.maxHeight;
	if (boundW && cw > boundW) {
		if (boundW < d.minWidth)
			return false;
		const uint32_t sw = std::max<uint32_t>(d.stepWidth, 1);
		cw = d.minWidth + (boundW - d.minWidth) / sw * sw;
	}
	if (boundH && ch > boundH) {
		if (boundH < d.minHeight)
			return false;
		const uint32_t sh = std::max<uint32_t>(d.stepHeight, 1);
		ch = d.minHeight + (boundH - d.minHeight) / sh * sh;
	}
	if (cw == 0 || ch == 0)
		return false;
	*w = cw;
	*h = ch;
	return true;
}

} // namespace

namespace {

std::string describeSizes(const std::vector<FrameSizeDesc> &sizes)
{
	std::string out;
	for (const FrameSizeDesc &s : sizes) {
		out += out.empty() ? "" : ",";
		if (s.isDiscrete())
			out += std::to_string(s.maxWidth) + "x" + std::to_string(s.maxHeight);
		else
			out += std::to_string(s.minWidth) + "x" + std::to_string(s.minHeight) + "-" +
			       std::to_string(s.maxWidth) + "x" + std::to_string(s.maxHeight);
		if (!s.fps.empty()) {
			out += "@";
			for (size_t i = 0; i < s.fps.size(); ++i)
				out.append(i ? "/" : "").append(formatFps(s.fps[i]));
		}
	}
	return out;
}

} // namespace

std::string describeOffered(const std::vector<FormatDesc> &offered)
{
	// Formats we convert, grouped when their sizes are the same; the rest by name only.
	std::vector<std::pair<std::string, std::string>> groups; // names, sizes
	std::string others;
	for (const FormatDesc &f : offered) {
		if (!isSupportedFourcc(f.fourcc)) {
			others.append(others.empty() ? "" : ",").append(fourccToString(f.fourcc));
			continue;
		}
		const std::string sizes = describeSizes(f.sizes);
		auto it = std::find_if(groups.begin(), groups.end(), [&](const auto &g) { return g.second == sizes; });
		if (it == groups.end())
			groups.emplace_back(fourccToString(f.fourcc), sizes);
		else
			it->first.append("/").append(fourccToString(f.fourcc));
	}
	std::string out;
	for (const auto &[names, sizes] : groups)
		out += (out.empty() ? "" : "; ") + names + (sizes.empty() ? "" : " " + sizes);
	if (!others.empty())
		out += (out.empty() ? "" : "; ") + std::string("not convertible: ") + others;
	return out.empty() ? "nothing" : out;
}

namespace {

// What was asked for, for messages: "YUYV 1280x720 @30fps", "any format".
std::string describeRequest(const FormatRequest &req)
{
	std::string asked;
	if (req.fourcc)
		asked += fourccToString(req.fourcc);
	if (req.width || req.height)
		asked.append(asked.empty() ? "" : " ").append(req.width ? std::to_string(req.width) : "*").append("x")
			.append(req.height ? std::to_string(req.height) : "*");
	if (req.fps > 0)
		asked.append(asked.empty() ? "@" : " @").append(formatFps(req.fps)).append("fps");
	return asked.empty() ? "any format" : asked;
}

// The offered formats that may serve the request, in preference order; empty
// with the reason in *why when none can.
std::vector<const FormatDesc *> candidateFormats(const std::vector<FormatDesc> &offered, const FormatRequest &req,
						 std::string *why)
{
	std::vector<const FormatDesc *> candidates;
	if (req.fourcc) {
		if (!isSupportedFourcc(req.fourcc)) {
			*why = "format " + fourccToString(req.fourcc) +
			       " cannot be converted to grey (supported: GREY, YUYV, NV12, MJPEG)";
			return {};
		}
		for (const FormatDesc &f : offered)
			if (f.fourcc == req.fourcc)
				candidates.push_back(&f);
		const std::string asked = describeRequest(req);
		*why = "asked for " + asked + ": format " + fourccToString(req.fourcc) + " not offered";
		return candidates;
	}
	for (uint32_t pref : { kFourccGrey, kFourccYuyv, kFourccNv12, kFourccMjpeg, kFourccJpeg })
		for (const FormatDesc &f : offered)
			if (f.fourcc == pref)
				candidates.push_back(&f);
	*why = "no format this driver can convert to grey (GREY, YUYV, NV12, MJPEG)";
	return candidates;
}

// The size and rate that frame-size entry `s` gives the request; false when
// it cannot serve it.
bool choiceFromSize(const FrameSizeDesc &s, const FormatRequest &req, bool exact, FormatChoice *c)
{
	if (exact) {
		if (!s.contains(req.width, req.height))
			return false;
		c->width = req.width;
		c->height = req.height;
	} else if (!largestWithin(s, req.width, req.height, &c->width, &c->height)) {
		return false;
	}
	if (req.fps > 0) {
		if (!s.fps.empty() &&
		    std::none_of(s.fps.begin(), s.fps.end(), [&](double r) { return fpsMatches(r, req.fps); }))
			return false;
		c->fps = req.fps;
	} else if (!s.fps.empty()) {
		c->fps = *std::max_element(s.fps.begin(), s.fps.end());
	}
	return true;
}

} // namespace

std::optional<FormatChoice> selectFormat(const std::vector<FormatDesc> &offered, const FormatRequest &req,
					 std::string *error, uint32_t currentWidth, uint32_t currentHeight)
{
	auto fail = [&](const std::string &what) -> std::optional<FormatChoice> {
		if (error)
			*error = what + "; device offers: " + describeOffered(offered);
		return std::nullopt;
	};
	std::string why;
	const std::vector<const FormatDesc *> candidates = candidateFormats(offered, req, &why);
	if (candidates.empty())
		return fail(why);

	const bool exact = req.width && req.height;
	std::optional<FormatChoice> bestRaw, bestCompressed;
	auto consider = [](std::optional<FormatChoice> &best, const FormatChoice &c) {
		const uint64_t area = uint64_t(c.width) * c.height;
		if (!best || area > uint64_t(best->width) * best->height ||
		    (area == uint64_t(best->width) * best->height && c.fps > best->fps))
			best = c;
	};
	for (const FormatDesc *f : candidates) {
		const bool compressed = f->fourcc == kFourccMjpeg || f->fourcc == kFourccJpeg;
		auto &best = compressed ? bestCompressed : bestRaw;
		if (f->sizes.empty()) {
			// Nothing enumerated: only what was asked for, or the current size.
			FormatChoice c{ f->fourcc, exact ? req.width : currentWidth,
					exact ? req.height : currentHeight, req.fps };
			if (c.width && c.height)
				consider(best, c);
			continue;
		}
		for (const FrameSizeDesc &s : f->sizes) {
			FormatChoice c{ f->fourcc, 0, 0, 0.0 };
			if (choiceFromSize(s, req, exact, &c))
				consider(best, c);
		}
		// With an exact request the first format in preference order that offers it wins.
		if (exact && best)
			return best;
	}
	if (bestRaw)
		return bestRaw;
	if (bestCompressed)
		return bestCompressed;
	const std::string asked = describeRequest(req);
	return fail("asked for " + asked + ": no offered format has that size/rate");
}

void yuyvToGrey(const uint8_t *src, size_t srcStride, uint32_t width, uint32_t height, uint8_t *dst)
{
	// OpenCV's vectorised Y extraction; writes into dst (no allocation: dst matches).
	const cv::Mat in(static_cast<int>(height), static_cast<int>(width), CV_8UC2, const_cast<uint8_t *>(src),
			 srcStride);
	cv::Mat out(static_cast<int>(height), static_cast<int>(width), CV_8UC1, dst, width);
	cv::cvtColor(in, out, cv::COLOR_YUV2GRAY_YUYV);
}

size_t minimumFrameBytes(uint32_t fourcc, uint32_t bytesPerLine, uint32_t height)
{
	switch (fourcc) {
	case kFourccGrey:
	case kFourccYuyv:
		return size_t(bytesPerLine) * height;
	case kFourccNv12:
		return size_t(bytesPerLine) * height * 3 / 2;
	default:
		return 0;
	}
}

} // namespace calibd
