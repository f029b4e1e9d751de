#include "v4l2_options.h"

#include "uri_query.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <charconv>
#include <cstdlib>

namespace calibd {

namespace {

bool parseUnsigned(const std::string &s, uint32_t max, uint32_t *out)
{
	uint32_t v = 0;
	const auto [p, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
	if (ec != std::errc() || p != s.data() + s.size() || v > max)
		return false;
	*out = v;
	return true;
}

bool parsePositiveDouble(const std::string &s, double max, double *out)
{
	if (s.empty())
		return false;
	char *end = nullptr;
	const double v = std::strtod(s.c_str(), &end);
	if (end != s.c_str() + s.size() || !(v > 0.0) || !(v <= max))
		return false;
	*out = v;
	return true;
}

} // namespace

unsigned defaultBufferCount(double fps)
{
	if (!(fps > 0.0))
		return 8;
	const double frames = std::ceil(fps * kBufferedSeconds - 1e-9);
	return unsigned(std::clamp(frames, 4.0, 8.0));
}

std::string normalizeControlName(const std::string &name)
{
	std::string out;
	bool pendingSep = false;
	for (char c : name) {
		const unsigned char u = static_cast<unsigned char>(c);
		if (std::isalnum(u)) {
			if (pendingSep && !out.empty())
				out += '_';
			pendingSep = false;
			out += static_cast<char>(std::tolower(u));
		} else {
			pendingSep = true;
		}
	}
	return out;
}

std::optional<V4l2Options> V4l2Options::parse(const std::string &rest, std::string *error)
{
	auto fail = [&](const std::string &why) -> std::optional<V4l2Options> {
		if (error)
			*error = "v4l2 source '" + rest + "': " + why;
		return std::nullopt;
	};

	V4l2Options o;
	std::vector<std::pair<std::string, std::string>> items;
	std::string why;
	const bool parsed = splitUri(rest, &o.device, &items, &why);
	o.device = percentDecode(o.device);
	if (o.device.rfind("//", 0) == 0) // "v4l2:///dev/video0"
		o.device = o.device.substr(2);
	if (!o.device.empty() && o.device[0] != '/')
		return fail("device must be an absolute path like /dev/video0");
	if (!parsed)
		return fail(why);
	for (const auto &[key, value] : items) {
		if (key == "width") {
			if (!parseUnsigned(value, 16384, &o.format.width) || !o.format.width)
				return fail("width '" + value + "' is not a size in 1..16384");
		} else if (key == "height") {
			if (!parseUnsigned(value, 16384, &o.format.height) || !o.format.height)
				return fail("height '" + value + "' is not a size in 1..16384");
		} else if (key == "fps") {
			if (!parsePositiveDouble(value, 1000.0, &o.format.fps))
				return fail("fps '" + value + "' is not a rate in (0, 1000]");
		} else if (key == "format") {
			o.format.fourcc = fourccFromString(value);
			if (!o.format.fourcc)
				return fail("format '" + value + "' is unknown (GREY, YUYV, NV12, MJPEG)");
		} else if (key == "buffers") {
			uint32_t n = 0;
			if (!parseUnsigned(value, 32, &n) || n < 4)
				return fail("buffers '" + value + "' is not a count in 4..32");
			o.buffers = n;
		} else if (key == "stall_ms") {
			uint32_t n = 0;
			if (!parseUnsigned(value, 600000, &n) || n < 10)
				return fail("stall_ms '" + value + "' is not in 10..600000");
			o.stallMs = n;
		} else if (key == "bus") {
			if (value.empty())
				return fail("bus is empty");
			o.busInfo = value;
		} else if (key == "match") {
			if (value == "identity")
				o.matchIdentity = true;
			else if (value == "path")
				o.matchIdentity = false;
			else
				return fail("match '" + value + "' is neither 'identity' nor 'path'");
		} else {
			const std::string name = normalizeControlName(key);
			if (name.empty())
				return fail("query key '" + key + "' is not a control name");
			o.controls[name] = value;
		}
	}
	if (o.device.empty() && o.busInfo.empty())
		return fail("no device (want e.g. /dev/video0 or ?bus=<bus info>)");
	return o;
}

} // namespace calibd
