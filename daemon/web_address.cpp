#include "web_address.h"

#include <arpa/inet.h>
#include <charconv>
#include <cstring>
#include <ifaddrs.h>
#include <netinet/in.h>

namespace calibd {

namespace {

constexpr const char *kAccepted = " (expected HOST:PORT with HOST an IPv4 address, [IPv6 address] or localhost, "
				  "e.g. 127.0.0.1:8080, or a PORT alone for 127.0.0.1)";

int prefixLength(const unsigned char *mask, size_t bytes)
{
	int n = 0;
	for (size_t i = 0; i < bytes; ++i)
		for (int b = 7; b >= 0 && (mask[i] >> b & 1); --b)
			n++;
	return n;
}

// The network `address/prefix` belongs to, written as a CIDR.
std::string networkOf(const InterfaceNetwork &n)
{
	unsigned char bytes[16] = {};
	const bool v6 = n.address.find(':') != std::string::npos;
	if (inet_pton(v6 ? AF_INET6 : AF_INET, n.address.c_str(), bytes) != 1)
		return n.address;
	const int total = v6 ? 128 : 32;
	for (int bit = n.prefix; bit < total; ++bit)
		bytes[bit / 8] &= static_cast<unsigned char>(~(0x80 >> (bit % 8)));
	char text[INET6_ADDRSTRLEN] = {};
	inet_ntop(v6 ? AF_INET6 : AF_INET, bytes, text, sizeof(text));
	return std::string(text) + "/" + std::to_string(n.prefix);
}

} // namespace

bool HttpAddress::loopback() const
{
	return isLoopbackPeer(host);
}

bool HttpAddress::wildcard() const
{
	return host == "0.0.0.0" || host == "::";
}

std::string HttpAddress::text() const
{
	return (ipv6 ? "[" + host + "]" : host) + ":" + std::to_string(port);
}

std::optional<HttpAddress> parseHttpAddress(std::string_view text, std::string *why)
{
	const auto bad = [&](const std::string &what) -> std::optional<HttpAddress> {
		if (why)
			*why = what + kAccepted;
		return std::nullopt;
	};
	HttpAddress a;
	std::string_view host, port;
	if (!text.empty() && text.find_first_not_of("0123456789") == std::string_view::npos) {
		host = "127.0.0.1"; // a port alone: loopback
		port = text;
	} else if (!text.empty() && text[0] == '[') {
		const size_t close = text.find(']');
		if (close == std::string_view::npos || close + 1 >= text.size() || text[close + 1] != ':')
			return bad("'" + std::string(text) + "' has no ']:PORT' after the IPv6 address");
		host = text.substr(1, close - 1);
		port = text.substr(close + 2);
		a.ipv6 = true;
	} else {
		const size_t colon = text.rfind(':');
		if (colon == std::string_view::npos)
			return bad("'" + std::string(text) + "' has no port");
		host = text.substr(0, colon);
		port = text.substr(colon + 1);
		if (host.find(':') != std::string_view::npos)
			return bad("'" + std::string(text) + "': write an IPv6 address in brackets");
	}
	int p = 0;
	const auto [end, ec] = std::from_chars(port.data(), port.data() + port.size(), p);
	if (port.empty() || ec != std::errc() || end != port.data() + port.size() || p < 1 || p > 65535)
		return bad("'" + std::string(port) + "' is not a port between 1 and 65535");
	a.port = p;
	a.host = host == "localhost" ? "127.0.0.1" : std::string(host);
	unsigned char bytes[16];
	if (inet_pton(a.ipv6 ? AF_INET6 : AF_INET, a.host.c_str(), bytes) != 1)
		return bad("'" + std::string(host) + "' is not an IP address");
	return a;
}

bool isLoopbackPeer(std::string_view remoteAddr)
{
	std::string s(remoteAddr);
	if (s.rfind("::ffff:", 0) == 0)
		s = s.substr(7);
	in_addr v4{};
	if (inet_pton(AF_INET, s.c_str(), &v4) == 1)
		return (ntohl(v4.s_addr) >> 24) == 127;
	in6_addr v6{};
	return inet_pton(AF_INET6, s.c_str(), &v6) == 1 && IN6_IS_ADDR_LOOPBACK(&v6);
}

std::vector<InterfaceNetwork> localNetworks()
{
	std::vector<InterfaceNetwork> out;
	ifaddrs *list = nullptr;
	if (getifaddrs(&list) < 0)
		return out;
	for (const ifaddrs *i = list; i; i = i->ifa_next) {
		if (!i->ifa_addr || !i->ifa_netmask)
			continue;
		char text[INET6_ADDRSTRLEN] = {};
		InterfaceNetwork n;
		if (i->ifa_addr->sa_family == AF_INET) {
			const auto *a = reinterpret_cast<const sockaddr_in *>(i->ifa_addr);
			const auto *m = reinterpret_cast<const sockaddr_in *>(i->ifa_netmask);
			inet_ntop(AF_INET, &a->sin_addr, text, sizeof(text));
			n.prefix = prefixLength(reinterpret_cast<const unsigned char *>(&m->sin_addr), 4);
		} else if (i->ifa_addr->sa_family == AF_INET6) {
			const auto *a = reinterpret_cast<const sockaddr_in6 *>(i->ifa_addr);
			const auto *m = reinterpret_cast<const sockaddr_in6 *>(i->ifa_netmask);
			inet_ntop(AF_INET6, &a->sin6_addr, text, sizeof(text));
			n.prefix = prefixLength(m->sin6_addr.s6_addr, 16);
		} else {
			continue;
		}
		n.address = text;
		out.push_back(n);
	}
	freeifaddrs(list);
	return out;
}

std::string httpUnitDropIn(const HttpAddress &address, const std::vector<InterfaceNetwork> &networks)
{
	std::string allow;
	if (address.loopback()) {
		allow = "localhost";
	} else if (address.wildcard()) {
		allow = "any";
	} else {
		for (const InterfaceNetwork &n : networks)
			if (n.address == address.host)
				allow = networkOf(n);
		if (allow.empty())
			allow = address.host; // not on an interface now: the address itself
	}
	return "# calibd.service drop-in for the web page (http.listen " + address.text() +
	       ").\n"
	       "# Install as /etc/systemd/system/calibd.service.d/http.conf, then systemctl daemon-reload.\n"
	       "[Service]\n"
	       "# Exception: the page's TCP listener.\n"
	       "RestrictAddressFamilies=" +
	       std::string(address.ipv6 ? "AF_INET6" : "AF_INET") +
	       "\n"
	       "# Exception: peers the page may talk to (IPAddressDeny=any stays for everything else)" +
	       std::string(address.loopback() ? "" : "; they need the token (calibctl web)") + ".\nIPAddressAllow=" +
	       allow + "\n";
}

} // namespace calibd
