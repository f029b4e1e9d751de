#pragma once

#include <string>
#include <string_view>

namespace calibd {

// The secret a browser that is not on this machine must show: 32 random bytes as
// 64 hex digits, made once and kept in the state directory (web.token, mode 0600,
// written atomically) so that a bookmarked URL survives restarts.
class WebToken {
public:
	static constexpr const char *kFileName = "web.token";
	static constexpr const char *kCookie = "calibd_token";

	// Reads `dir`/web.token, or makes and writes one when there is none (or the file
	// holds no valid token). Returns 0 or -errno with the message in *error.
	static int loadOrCreate(const std::string &dir, std::string *token, std::string *error);
	// A fresh token (getrandom); empty when the kernel gives no randomness.
	static std::string generate();
	static bool valid(std::string_view token); // 64 lower-case hex digits

	// The token a request carries: "token=" in the query string, the calibd_token
	// cookie, or "Authorization: Bearer ..." (any of them may be null); "" if none.
	static std::string fromRequest(const char *query, const char *cookieHeader, const char *authorization);
	// Compares in time independent of where the two differ.
	static bool matches(std::string_view expected, std::string_view given);
};

} // namespace calibd
