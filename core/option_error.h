#pragma once

// The one form of an options error: "<key>: <what is wrong>", the key spelled as the
// config file spells it, with its section ("solver.max_iterations: must be between 1
// and 10000"). The config puts the camera's path and the file's line before it; a
// command-line flag's error names the flag instead of its key.
#include <string>
#include <string_view>

namespace calibd {

// Fills *error (when given) with "key: message"; returns false, for `return optionError(...)`.
inline bool optionError(std::string *error, std::string_view key, std::string_view message)
{
	if (error)
		*error = std::string(key) + ": " + std::string(message);
	return false;
}

// Splits an options error into its key and its message (the whole text as the
// message when it has no key).
inline void splitOptionError(const std::string &error, std::string *key, std::string *message)
{
	const size_t colon = error.find(": ");
	const bool keyed = colon != std::string::npos && error.find(' ') >= colon;
	*key = keyed ? error.substr(0, colon) : std::string();
	*message = keyed ? error.substr(colon + 2) : error;
}

// The error of an options check nested in a section's ("max_motion_px" of the gate's
// quality options) with the section before its key ("gate.max_motion_px"); returns false.
inline bool inSection(std::string *error, std::string_view section, const std::string &nested)
{
	std::string key, message;
	splitOptionError(nested, &key, &message);
	return optionError(error, key.empty() ? std::string(section) : std::string(section) + "." + key, message);
}

} // namespace calibd
