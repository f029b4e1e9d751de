#include "uri_query.h"

#include <cctype>
#include <cstdlib>

namespace calibd {

std::string percentDecode(const std::string &s)
{
	std::string out;
	for (size_t i = 0; i < s.size(); ++i) {
		if (s[i] == '%' && i + 2 < s.size() && std::isxdigit(static_cast<unsigned char>(s[i + 1])) &&
		    std::isxdigit(static_cast<unsigned char>(s[i + 2]))) {
			out += static_cast<char>(std::strtol(s.substr(i + 1, 2).c_str(), nullptr, 16));
			i += 2;
		} else {
			out += s[i];
		}
	}
	return out;
}

bool parseUriQuery(const std::string &query, std::vector<std::pair<std::string, std::string>> *items,
		   std::string *error)
{
	items->clear();
	size_t pos = 0;
	while (pos < query.size()) {
		size_t amp = query.find('&', pos);
		if (amp == std::string::npos)
			amp = query.size();
		const std::string item = query.substr(pos, amp - pos);
		pos = amp + 1;
		if (item.empty())
			continue;
		const size_t eq = item.find('=');
		if (eq == std::string::npos || eq == 0) {
			if (error)
				*error = "query item '" + item + "' is not key=value";
			return false;
		}
		items->emplace_back(percentDecode(item.substr(0, eq)), percentDecode(item.substr(eq + 1)));
	}
	return true;
}

bool splitUri(const std::string &rest, std::string *path, std::vector<std::pair<std::string, std::string>> *items,
	      std::string *error)
{
	const size_t q = rest.find('?');
	*path = rest.substr(0, q);
	return parseUriQuery(q == std::string::npos ? "" : rest.substr(q + 1), items, error);
}

} // namespace calibd
