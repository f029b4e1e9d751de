#include "web_token.h"

#include <cerrno>
#include <cstring>
#include <fstream>
#include <sstream>
#include <sys/random.h>
#include <sys/stat.h>

#include "atomic_file.h"

namespace calibd {

namespace {

// The value of `key` in a "k=v<sep>k=v" list (query string, Cookie header).
std::string field(std::string_view list, std::string_view key, char sep)
{
	size_t pos = 0;
	while (pos <= list.size()) {
		size_t end = list.find(sep, pos);
		if (end == std::string_view::npos)
			end = list.size();
		std::string_view item = list.substr(pos, end - pos);
		while (!item.empty() && item.front() == ' ')
			item.remove_prefix(1);
		if (item.size() > key.size() && item.substr(0, key.size()) == key && item[key.size()] == '=')
			return std::string(item.substr(key.size() + 1));
		pos = end + 1;
	}
	return {};
}

} // namespace

std::string WebToken::generate()
{
	unsigned char bytes[32];
	size_t got = 0;
	while (got < sizeof(bytes)) {
		const ssize_t n = getrandom(bytes + got, sizeof(bytes) - got, 0);
		if (n < 0 && errno == EINTR)
			continue;
		if (n <= 0)
			return {};
		got += size_t(n);
	}
	static const char kHex[] = "0123456789abcdef";
	std::string t;
	for (unsigned char b : bytes) {
		t += kHex[b >> 4];
		t += kHex[b & 15];
	}
	return t;
}

bool WebToken::valid(std::string_view token)
{
	if (token.size() != 64)
		return false;
	for (char c : token)
		if (!((c >= '0' && c <= '9') || (c >= 'a' && c <= 'f')))
			return false;
	return true;
}

int WebToken::loadOrCreate(const std::string &dir, std::string *token, std::string *error)
{
	const std::string path = dir + "/" + kFileName;
	std::ifstream f(path);
	if (f) {
		std::string text;
		std::getline(f, text);
		struct stat st {};
		if (valid(text) && ::stat(path.c_str(), &st) == 0 && (st.st_mode & 077) == 0) {
			*token = text;
			return 0;
		}
		// Unreadable as a token, or readable by others: replaced by a new one.
	}
	std::string fresh = generate();
	if (fresh.empty()) {
		*error = std::string("cannot make a web token: getrandom: ") + std::strerror(errno);
		return -EIO;
	}
	::mkdir(dir.c_str(), 0750);
	const int ret = writeFileAtomic(path, fresh + "\n", error, 0600);
	if (ret < 0)
		return ret;
	*token = std::move(fresh);
	return 0;
}

std::string WebToken::fromRequest(const char *query, const char *cookieHeader, const char *authorization)
{
	if (query)
		if (std::string t = field(query, "token", '&'); !t.empty())
			return t;
	if (cookieHeader)
		if (std::string t = field(cookieHeader, kCookie, ';'); !t.empty())
			return t;
	if (authorization) {
		const std::string_view a(authorization);
		if (a.size() > 7 && a.substr(0, 7) == "Bearer ")
			return std::string(a.substr(7));
	}
	return {};
}

bool WebToken::matches(std::string_view expected, std::string_view given)
{
	if (expected.empty() || expected.size() != given.size())
		return false;
	unsigned char diff = 0;
	for (size_t i = 0; i < expected.size(); ++i)
		diff |= static_cast<unsigned char>(expected[i] ^ given[i]);
	return diff == 0;
}

} // namespace calibd
