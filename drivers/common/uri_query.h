#pragma once

#include <string>
#include <utility>
#include <vector>

namespace calibd {

// Decodes %XX escapes; anything else (a lone '%') is kept as it is.
std::string percentDecode(const std::string &s);

// Splits a source URI's query ("width=1280&height=720") into percent-decoded
// key/value pairs, in order; empty items ("a=1&&b=2") are skipped. Returns
// false and names the offending item in *error when one is not key=value.
bool parseUriQuery(const std::string &query, std::vector<std::pair<std::string, std::string>> *items,
		   std::string *error);

// Splits a source URI's part after the scheme ("/dev/video0?width=1280") at its
// first '?' into the path and the parsed query items (parseUriQuery()).
bool splitUri(const std::string &rest, std::string *path, std::vector<std::pair<std::string, std::string>> *items,
	      std::string *error);

} // namespace calibd
