#include "v4l2_controls.h"

#include <algorithm>
#include <cerrno>
#include <charconv>
#include <cstring>

#include "component_log.h"

namespace calibd {

namespace {

struct Lock {
	const char *key;
	uint32_t autoId;
	int32_t manualValue; // what the auto control is set to for manual operation
	uint32_t valueId;
};

constexpr Lock kLocks[] = {
	{ "focus", V4L2_CID_FOCUS_AUTO, 0, V4L2_CID_FOCUS_ABSOLUTE },
	{ "exposure", V4L2_CID_EXPOSURE_AUTO, V4L2_EXPOSURE_MANUAL, V4L2_CID_EXPOSURE_ABSOLUTE },
	{ "wb", V4L2_CID_AUTO_WHITE_BALANCE, 0, V4L2_CID_WHITE_BALANCE_TEMPERATURE },
	{ "gain", V4L2_CID_AUTOGAIN, 0, V4L2_CID_GAIN },
};

// Recorded in provenance wherever the device has them.
constexpr uint32_t kRecorded[] = {
	V4L2_CID_FOCUS_AUTO, V4L2_CID_FOCUS_ABSOLUTE, V4L2_CID_EXPOSURE_AUTO, V4L2_CID_EXPOSURE_ABSOLUTE,
	V4L2_CID_AUTO_WHITE_BALANCE, V4L2_CID_WHITE_BALANCE_TEMPERATURE, V4L2_CID_AUTOGAIN, V4L2_CID_GAIN,
};

const char *cidName(uint32_t id)
{
	switch (id) {
	case V4L2_CID_FOCUS_AUTO: return "focus_automatic_continuous";
	case V4L2_CID_FOCUS_ABSOLUTE: return "focus_absolute";
	case V4L2_CID_EXPOSURE_AUTO: return "auto_exposure";
	case V4L2_CID_EXPOSURE_ABSOLUTE: return "exposure_time_absolute";
	case V4L2_CID_AUTO_WHITE_BALANCE: return "white_balance_automatic";
	case V4L2_CID_WHITE_BALANCE_TEMPERATURE: return "white_balance_temperature";
	case V4L2_CID_AUTOGAIN: return "gain_automatic";
	case V4L2_CID_GAIN: return "gain";
	default: return "control";
	}
}

} // namespace

std::optional<int32_t> parseControlValue(const std::string &s)
{
	if (s == "true" || s == "on" || s == "yes")
		return 1;
	if (s == "false" || s == "off" || s == "no")
		return 0;
	int32_t v = 0;
	const auto [p, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
	if (s.empty() || ec != std::errc() || p != s.data() + s.size())
		return std::nullopt;
	return v;
}

std::vector<ControlStep> planControls(const std::map<std::string, std::string> &locks)
{
	std::vector<ControlStep> steps;
	if (!locks.count("focus"))
		steps.push_back({ V4L2_CID_FOCUS_AUTO, cidName(V4L2_CID_FOCUS_AUTO), "", "0" });
	for (const Lock &l : kLocks) {
		auto it = locks.find(l.key);
		if (it == locks.end())
			continue;
		steps.push_back({ l.autoId, cidName(l.autoId), it->first, std::to_string(l.manualValue) });
		steps.push_back({ l.valueId, cidName(l.valueId), it->first, it->second });
	}
	for (const auto &kv : locks) {
		const std::string &key = kv.first;
		if (std::any_of(std::begin(kLocks), std::end(kLocks), [&](const Lock &l) { return key == l.key; }))
			continue;
		steps.push_back({ 0, key, key, kv.second });
	}
	return steps;
}

std::map<std::string, std::string> applyV4l2Controls(const V4l2Device &device,
						     const std::map<std::string, std::string> &locks,
						     const std::string &who)
{
	std::vector<V4l2Control> controls;
	device.queryControls(&controls);
	auto byId = [&](uint32_t id) -> const V4l2Control * {
		for (const V4l2Control &c : controls)
			if (c.id == id)
				return &c;
		return nullptr;
	};
	auto byName = [&](const std::string &name) -> const V4l2Control * {
		for (const V4l2Control &c : controls)
			if (c.name == name)
				return &c;
		return nullptr;
	};

	std::vector<const V4l2Control *> touched;
	for (const ControlStep &s : planControls(locks)) {
		const V4l2Control *c = s.id ? byId(s.id) : byName(s.name);
		if (!c) {
			// Autofocus off is implicit; only a lock the user asked for deserves a warning.
			if (!s.key.empty())
				logs::v4l2().warn("{} has no control '{}'; '{}={}' not applied", who, s.name, s.key,
					          s.value);
			continue;
		}
		std::optional<int32_t> v = parseControlValue(s.value);
		if (!v) {
			logs::v4l2().warn("{}: '{}={}' is not an integer; not applied", who, s.key, s.value);
			continue;
		}
		if (c->flags & V4L2_CTRL_FLAG_READ_ONLY) {
			logs::v4l2().warn("{}: control '{}' is read-only; '{}={}' not applied", who, c->name, s.key,
				          s.value);
			continue;
		}
		if (c->type != V4L2_CTRL_TYPE_BUTTON && (*v < c->minimum || *v > c->maximum)) {
			const int32_t clamped = std::clamp(*v, c->minimum, c->maximum);
			logs::v4l2().warn("{}: {}={} is outside [{}, {}]; using {}", who, c->name, *v, c->minimum,
				          c->maximum, clamped);
			v = clamped;
		}
		if (int r = device.setControl(c->id, *v); r < 0) {
			logs::v4l2().warn("{}: setting {}={} failed: {}", who, c->name, *v, std::strerror(-r));
			continue;
		}
		if (c->type != V4L2_CTRL_TYPE_BUTTON)
			touched.push_back(c);
	}

	for (uint32_t id : kRecorded)
		if (const V4l2Control *c = byId(id); c && std::find(touched.begin(), touched.end(), c) == touched.end())
			touched.push_back(c);
	std::map<std::string, std::string> values;
	for (const V4l2Control *c : touched) {
		int32_t value = 0;
		if (c->flags & V4L2_CTRL_FLAG_WRITE_ONLY || device.getControl(c->id, &value) < 0)
			continue;
		values[c->name] = std::to_string(value);
	}
	return values;
}

} // namespace calibd
