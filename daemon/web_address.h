#pragma once

#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace calibd {

// Where the web page listens: `http.listen` in the config or `--http`.
// "127.0.0.1:8080", "[::1]:8080", "0.0.0.0:8080", "localhost:8080" (= 127.0.0.1),
// "8080" (= 127.0.0.1:8080: loopback unless an address is given); an IP literal and
// a port, never a host name to resolve.
struct HttpAddress {
	std::string host; // the IP literal, without brackets
	int port = 0;
	bool ipv6 = false;

	bool loopback() const; // 127.0.0.0/8 or ::1
	bool wildcard() const; // 0.0.0.0 or ::
	std::string text() const; // "127.0.0.1:8080", "[::1]:8080"
	// civetweb's listening_ports entry ("127.0.0.1:8080", "[::1]:8080", "+8080" is not used)
	std::string civetListen() const { return text(); }
};

// Parses "HOST:PORT". On failure nullopt, and *why says what is wrong and what is accepted.
std::optional<HttpAddress> parseHttpAddress(std::string_view text, std::string *why);

// True for a peer address (as civetweb reports it: "127.0.0.1", "::1",
// "::ffff:127.0.0.1") that is this machine's loopback.
bool isLoopbackPeer(std::string_view remoteAddr);

// One IPv4/IPv6 network a local interface is on, "192.0.2.2/24".
struct InterfaceNetwork {
	std::string address; // the interface's own address
	int prefix = 0;
};
std::vector<InterfaceNetwork> localNetworks();

// The systemd drop-in that opens calibd.service's address restrictions for the
// page, as far as `address` needs: loopback only, the network of the interface
// that owns the address, or any for a wildcard. `networks` is localNetworks().
std::string httpUnitDropIn(const HttpAddress &address, const std::vector<InterfaceNetwork> &networks);

} // namespace calibd
