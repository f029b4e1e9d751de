#pragma once

#include <map>
#include <optional>
#include <string>
#include <vector>

#include "v4l2_device.h"

namespace calibd {

// One control write the locks turn into (the auto control first, then its value).
struct ControlStep {
	uint32_t id = 0;       // V4L2_CID_*, or 0 when named
	std::string name;      // normalized device control name when id == 0, else for messages
	std::string key;       // the key the user gave
	std::string value;     // as given
};

// Turns control locks into ordered writes: autofocus off always; "focus" =>
// FOCUS_AUTO 0 + FOCUS_ABSOLUTE; "exposure" => EXPOSURE_AUTO manual +
// EXPOSURE_ABSOLUTE; "wb" => AUTO_WHITE_BALANCE 0 + WHITE_BALANCE_TEMPERATURE;
// "gain" => AUTOGAIN 0 + GAIN; other keys name device controls.
std::vector<ControlStep> planControls(const std::map<std::string, std::string> &locks);

// Parses a control value: integers, "true/false/on/off/yes/no".
std::optional<int32_t> parseControlValue(const std::string &s);

// Applies the locks where the device has the controls (QUERYCTRL), warns where it
// cannot, and returns the final values read back (normalized name -> value) of the
// controls set plus focus/exposure/white balance where present.
std::map<std::string, std::string> applyV4l2Controls(const V4l2Device &device,
						     const std::map<std::string, std::string> &locks,
						     const std::string &who);

} // namespace calibd
