// The web page's parts: address parsing, the token, the config section, the unit
// drop-in, and the server's answers to garbage (it must answer 4xx and live on).
#include <arpa/inet.h>
#include <chrono>
#include <cstdlib>
#include <fstream>
#include <netinet/in.h>
#include <algorithm>
#include <map>
#include <random>
#include <set>
#include <sys/socket.h>
#include <sys/stat.h>
#include <thread>
#include <unistd.h>

#include <gtest/gtest.h>

#include "config.h"
#include "live_stream.h"
#include "protocol.h"
#include "unique_fd.h"
#include "wait_for.h"
#include "web_address.h"
#include "web_server.h"
#include "web_token.h"

using namespace calibd;

namespace {

std::string tempDir()
{
	std::string d = "/tmp/calibd-web-test.XXXXXX";
	EXPECT_NE(mkdtemp(d.data()), nullptr);
	return d;
}

} // namespace

TEST(WebAddress, ParsesWhatItShould)
{
	std::string why;
	auto a = parseHttpAddress("127.0.0.1:8080", &why);
	ASSERT_TRUE(a) << why;
	EXPECT_EQ(a->host, "127.0.0.1");
	EXPECT_EQ(a->port, 8080);
	EXPECT_TRUE(a->loopback());
	EXPECT_FALSE(a->wildcard());
	EXPECT_EQ(a->text(), "127.0.0.1:8080");

	a = parseHttpAddress("[::1]:9000", &why);
	ASSERT_TRUE(a) << why;
	EXPECT_TRUE(a->ipv6);
	EXPECT_TRUE(a->loopback());
	EXPECT_EQ(a->civetListen(), "[::1]:9000");

	a = parseHttpAddress("8080", &why); // a port alone listens on loopback
	ASSERT_TRUE(a) << why;
	EXPECT_EQ(a->text(), "127.0.0.1:8080");
	EXPECT_TRUE(a->loopback());

	a = parseHttpAddress("localhost:80", &why);
	ASSERT_TRUE(a) << why;
	EXPECT_EQ(a->host, "127.0.0.1");

	a = parseHttpAddress("0.0.0.0:8080", &why);
	ASSERT_TRUE(a) << why;
	EXPECT_TRUE(a->wildcard());
	EXPECT_FALSE(a->loopback());
	a = parseHttpAddress("192.0.2.7:1", &why);
	ASSERT_TRUE(a) << why;
	EXPECT_FALSE(a->loopback());
}

TEST(WebAddress, RefusesWhatItShould)
{
	for (const char *bad : { "", "0", "99999", "127.0.0.1", "127.0.0.1:", "127.0.0.1:0", "127.0.0.1:65536",
				 "127.0.0.1:80x", "example.com:80", "::1:8080", "[::1]8080", "[::1:8080", "[zz]:80",
				 "300.1.1.1:80", "127.0.0.1:-5", " 127.0.0.1:80" }) {
		std::string why;
		EXPECT_FALSE(parseHttpAddress(bad, &why)) << bad;
		EXPECT_NE(why.find("expected HOST:PORT"), std::string::npos) << bad << ": " << why;
	}
}

TEST(WebAddress, LoopbackPeers)
{
	EXPECT_TRUE(isLoopbackPeer("127.0.0.1"));
	EXPECT_TRUE(isLoopbackPeer("127.8.9.10"));
	EXPECT_TRUE(isLoopbackPeer("::1"));
	EXPECT_TRUE(isLoopbackPeer("::ffff:127.0.0.1"));
	EXPECT_FALSE(isLoopbackPeer("192.0.2.2"));
	EXPECT_FALSE(isLoopbackPeer("::ffff:192.0.2.2"));
	EXPECT_FALSE(isLoopbackPeer("fe80::1"));
	EXPECT_FALSE(isLoopbackPeer(""));
	EXPECT_FALSE(isLoopbackPeer("localhost")); // a peer is an address, never a name
}

TEST(WebAddress, UnitDropInOpensOnlyWhatTheAddressNeeds)
{
	const std::vector<InterfaceNetwork> nets = { { "127.0.0.1", 8 }, { "192.0.2.2", 24 }, { "2001:db8::5", 64 } };
	std::string why;
	const std::string lo = httpUnitDropIn(*parseHttpAddress("127.0.0.1:8080", &why), nets);
	EXPECT_NE(lo.find("IPAddressAllow=localhost\n"), std::string::npos) << lo;
	EXPECT_NE(lo.find("RestrictAddressFamilies=AF_INET\n"), std::string::npos) << lo;
	const std::string lan = httpUnitDropIn(*parseHttpAddress("192.0.2.2:8080", &why), nets);
	EXPECT_NE(lan.find("IPAddressAllow=192.0.2.0/24\n"), std::string::npos) << lan;
	const std::string v6 = httpUnitDropIn(*parseHttpAddress("[2001:db8::5]:8080", &why), nets);
	EXPECT_NE(v6.find("IPAddressAllow=2001:db8::/64\n"), std::string::npos) << v6;
	EXPECT_NE(v6.find("RestrictAddressFamilies=AF_INET6\n"), std::string::npos) << v6;
	const std::string any = httpUnitDropIn(*parseHttpAddress("0.0.0.0:8080", &why), nets);
	EXPECT_NE(any.find("IPAddressAllow=any\n"), std::string::npos) << any;
	const std::string gone = httpUnitDropIn(*parseHttpAddress("198.51.100.9:8080", &why), nets);
	EXPECT_NE(gone.find("IPAddressAllow=198.51.100.9\n"), std::string::npos) << gone;
}

TEST(WebToken, MadeOnceKeptPrivateAndReused)
{
	const std::string dir = tempDir();
	std::string token, error;
	ASSERT_EQ(WebToken::loadOrCreate(dir, &token, &error), 0) << error;
	EXPECT_TRUE(WebToken::valid(token)) << token;
	struct stat st {};
	ASSERT_EQ(::stat((dir + "/web.token").c_str(), &st), 0);
	EXPECT_EQ(st.st_mode & 0777, 0600u);
	std::string again;
	ASSERT_EQ(WebToken::loadOrCreate(dir, &again, &error), 0) << error;
	EXPECT_EQ(again, token);

	// A file that holds no token, or one others may read, is replaced.
	std::ofstream(dir + "/web.token") << "not a token\n";
	ASSERT_EQ(WebToken::loadOrCreate(dir, &again, &error), 0) << error;
	EXPECT_TRUE(WebToken::valid(again));
	EXPECT_NE(again, token);
	const std::string third = again;
	::chmod((dir + "/web.token").c_str(), 0644);
	ASSERT_EQ(WebToken::loadOrCreate(dir, &again, &error), 0) << error;
	EXPECT_NE(again, third);
	ASSERT_EQ(::stat((dir + "/web.token").c_str(), &st), 0);
	EXPECT_EQ(st.st_mode & 0777, 0600u);

	EXPECT_LT(WebToken::loadOrCreate("/proc/no/such/dir", &again, &error), 0);
	EXPECT_FALSE(error.empty());
	std::system(("rm -rf " + dir).c_str());
}

TEST(WebToken, FoundInQueryCookieOrHeaderAndComparedWhole)
{
	EXPECT_EQ(WebToken::fromRequest("a=1&token=abc&b=2", nullptr, nullptr), "abc");
	EXPECT_EQ(WebToken::fromRequest(nullptr, "x=1; calibd_token=def; y=2", nullptr), "def");
	EXPECT_EQ(WebToken::fromRequest(nullptr, nullptr, "Bearer ghi"), "ghi");
	EXPECT_EQ(WebToken::fromRequest("mytoken=abc", "calibd_tokenx=1", "Basic zzz"), "");
	EXPECT_EQ(WebToken::fromRequest("", "", ""), "");
	const std::string t = WebToken::generate();
	ASSERT_TRUE(WebToken::valid(t));
	EXPECT_NE(t, WebToken::generate());
	EXPECT_TRUE(WebToken::matches(t, t));
	EXPECT_FALSE(WebToken::matches(t, t.substr(0, 63)));
	EXPECT_FALSE(WebToken::matches(t, t + "0"));
	EXPECT_FALSE(WebToken::matches("", ""));
	std::string other = t;
	other[63] = other[63] == 'a' ? 'b' : 'a';
	EXPECT_FALSE(WebToken::matches(t, other));
	EXPECT_FALSE(WebToken::valid(std::string(64, 'A')));
}

TEST(WebConfig, SectionParsedAndErrorsNameFileAndLine)
{
	const std::string cams = "cameras:\n  - name: a\n    source: \"replay:/x\"\n    pattern: \"chessboard:9x6:0.025\"\n";
	DaemonConfig c;
	std::string err;
	ASSERT_EQ(parseConfig(cams, "calibd.yaml", &c, &err), 0) << err;
	EXPECT_FALSE(c.http.listen);
	ASSERT_EQ(parseConfig("http:\n  listen: \"127.0.0.1:8081\"\n  fps: 10\n  width: 320\n  max_streams: 4\n" + cams,
			      "calibd.yaml", &c, &err),
		  0)
		<< err;
	ASSERT_TRUE(c.http.listen);
	EXPECT_EQ(c.http.listen->port, 8081);
	EXPECT_EQ(c.http.fps, 10);
	EXPECT_EQ(c.http.width, 320);
	EXPECT_EQ(c.http.maxStreams, 4);

	EXPECT_EQ(parseConfig("log_level: info\nhttp:\n  listen: \"example.com:80\"\n" + cams, "calibd.yaml", &c, &err),
		  -EINVAL);
	EXPECT_NE(err.find("calibd.yaml:3: http.listen: 'example.com' is not an IP address"), std::string::npos) << err;
	EXPECT_EQ(parseConfig("http: { listen: \"127.0.0.1:8080\", fps: 0, colour: red }\n" + cams, "calibd.yaml", &c, &err),
		  -EINVAL);
	EXPECT_NE(err.find("calibd.yaml:1: http.fps: must be between 1 and 30"), std::string::npos) << err;
	EXPECT_NE(err.find("calibd.yaml:1: http.colour: unknown key"), std::string::npos) << err;
	EXPECT_EQ(parseConfig("http: 8080\n" + cams, "calibd.yaml", &c, &err), -EINVAL);
	EXPECT_NE(err.find("calibd.yaml:1: http: must be a mapping"), std::string::npos) << err;
	EXPECT_EQ(parseConfig("http:\n  listen: [1, 2]\n" + cams, "calibd.yaml", &c, &err), -EINVAL);
	EXPECT_NE(err.find("calibd.yaml:2: http.listen: must be a string"), std::string::npos) << err;
}

namespace {

// Larger than a socket's buffers: a reply cut short at close shows.
const std::vector<uint8_t> &picture()
{
	static const std::vector<uint8_t> bytes = [] {
		std::vector<uint8_t> b(3u << 20);
		std::mt19937 rng(5);
		for (uint8_t &v : b)
			v = uint8_t(rng());
		return b;
	}();
	return bytes;
}

// A server with no cameras whose dispatch answers every request with ok (a
// report with picture(); a snapshot is not ready).
class WebServerTest : public ::testing::Test {
protected:
	void SetUp() override
	{
		std::string why;
		WebServer::Options o;
		o.address = *parseHttpAddress("127.0.0.1:1", &why);
		o.address.port = 0; // any free port
		o.token = WebToken::generate();
		o.sendTimeout = std::chrono::milliseconds(1000);
		server_ = std::make_unique<WebServer>(o, live_, [this](nlohmann::json req, std::chrono::milliseconds) {
			dispatched_++;
			const std::string cmd = req.value("cmd", "");
			if (cmd == "snapshot")
				return nlohmann::json{ { "v", 1 }, { "ok", false },
						       { "error", { { "code", "not_ready" }, { "message", "no frame yet" } } } };
			nlohmann::json r = { { "v", 1 }, { "ok", true } };
			if (cmd == "rig" && req.value("rig", "") != "front")
				return nlohmann::json{ { "v", 1 }, { "ok", false },
						       { "error", { { "code", "unknown_rig" }, { "message", "no rig named" } } } };
			if (cmd == "report" || (cmd == "rig" && req.value("action", "") == "report"))
				r["png"] = protocol::base64Encode(picture().data(), picture().size());
			r["echo"] = req;
			return r;
		});
		std::string error;
		ASSERT_EQ(server_->start(&error), 0) << error;
		ASSERT_GT(server_->port(), 0);
	}

	// Sends `raw`, returns everything the server answers before it closes.
	std::string exchange(const std::string &raw, bool halfClose = true)
	{
		UniqueFd s(::socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0));
		sockaddr_in a{};
		a.sin_family = AF_INET;
		a.sin_port = htons(uint16_t(server_->port()));
		a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
		if (::connect(s.get(), reinterpret_cast<sockaddr *>(&a), sizeof(a)) < 0)
			return "connect failed";
		timeval tv{ 5, 0 };
		setsockopt(s.get(), SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof(tv));
		::send(s.get(), raw.data(), raw.size(), MSG_NOSIGNAL);
		if (halfClose)
			::shutdown(s.get(), SHUT_WR);
		std::string out;
		char buf[4096];
		for (ssize_t n; (n = ::recv(s.get(), buf, sizeof(buf), 0)) > 0;)
			out.append(buf, size_t(n));
		return out;
	}
	static int status(const std::string &response)
	{
		if (response.rfind("HTTP/1.", 0) != 0 || response.size() < 12)
			return 0;
		return std::atoi(response.c_str() + 9);
	}
	std::string post(const std::string &body, const std::string &type = "application/json")
	{
		return exchange("POST /api/command HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Type: " + type +
				"\r\nContent-Length: " + std::to_string(body.size()) + "\r\n\r\n" + body);
	}

	LiveStream live_{ LiveStream::Options{} };
	std::unique_ptr<WebServer> server_;
	std::atomic<int> dispatched_{ 0 };
};

} // namespace

TEST_F(WebServerTest, ServesThePageAndPassesCommandsOn)
{
	const std::string page = exchange("GET / HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n");
	EXPECT_EQ(status(page), 200) << page.substr(0, 200);
	EXPECT_NE(page.find("<title>calibd</title>"), std::string::npos);
	EXPECT_EQ(status(exchange("GET /app.js HTTP/1.1\r\nHost: localhost:8080\r\n\r\n")), 200);
	EXPECT_EQ(status(exchange("GET /style.css HTTP/1.0\r\n\r\n")), 200);
	const std::string r = post(R"({"cmd":"capture","camera":"a"})");
	EXPECT_EQ(status(r), 200) << r;
	EXPECT_NE(r.find(R"("cmd":"capture")"), std::string::npos) << r;
	EXPECT_EQ(dispatched_, 1);
	EXPECT_EQ(WebServer::statusFor({ { "ok", false }, { "error", { { "code", "not_ready" } } } }), 409);
	EXPECT_EQ(WebServer::statusFor({ { "ok", false }, { "error", { { "code", "unknown_camera" } } } }), 404);
	EXPECT_EQ(WebServer::statusFor({ { "ok", false } }), 400);
}

// The report and the snapshot are the daemon's own commands, served as PNG.
TEST_F(WebServerTest, PicturesComeFromTheDaemonsCommands)
{
	const std::string r = exchange("GET /api/report.png?camera=a HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n");
	ASSERT_EQ(status(r), 200) << r.substr(0, 300);
	EXPECT_NE(r.find("Content-Type: image/png"), std::string::npos);
	EXPECT_TRUE(r.substr(r.find("\r\n\r\n") + 4) == std::string(picture().begin(), picture().end()))
		<< "a reply of " << r.size() << " bytes";
	const std::string s = exchange("GET /api/snapshot.png?camera=a HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n");
	EXPECT_EQ(status(s), 503) << s.substr(0, 300);
	EXPECT_NE(s.find("no frame yet"), std::string::npos);
	EXPECT_EQ(dispatched_, 2);
	// A rig's report: the `rig` command's report action.
	const std::string g = exchange("GET /api/report.png?rig=front HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n");
	ASSERT_EQ(status(g), 200) << g.substr(0, 300);
	EXPECT_TRUE(g.substr(g.find("\r\n\r\n") + 4) == std::string(picture().begin(), picture().end()));
	const std::string u = exchange("GET /api/report.png?rig=back HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n");
	EXPECT_EQ(status(u), 404) << u.substr(0, 300);
	EXPECT_EQ(dispatched_, 4);
}

TEST_F(WebServerTest, GarbageGets4xxAndNothingReachesTheDaemon)
{
	const std::pair<std::string, int> cases[] = {
		{ "PUT / HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n", 405 },
		{ "DELETE /api/command HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n", 405 },
		{ "GET /../../etc/passwd HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n", 404 },
		{ "GET /nothing HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n", 404 },
		{ "GET /api/nothing HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n", 404 },
		{ "GET /api/command HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n", 405 },
		{ "GET /api/live?camera=none HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n", 404 },
		{ "GET /api/frame?camera=%00%ff HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n", 404 },
		{ "GET /api/calibration.yaml?camera=x HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n", 404 },
		{ "POST /index.html HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Length: 0\r\n\r\n", 405 },
		{ "POST /api/status HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Length: 0\r\n\r\n", 405 },
		// A page elsewhere that rebinds its name to 127.0.0.1.
		{ "GET /api/status HTTP/1.1\r\nHost: evil.example:8080\r\n\r\n", 403 },
		{ "GET / HTTP/1.1\r\nHost: [::1\r\n\r\n", 403 },
	};
	for (const auto &[raw, want] : cases) {
		const std::string r = exchange(raw);
		EXPECT_EQ(status(r), want) << raw << "\n-> " << r.substr(0, 300);
	}
	EXPECT_EQ(status(post(R"({"cmd":"capture"})", "text/plain")), 415);
	EXPECT_EQ(status(post("{not json")), 400);
	EXPECT_EQ(status(post("[1,2]")), 400);
	EXPECT_EQ(status(post(R"({"cmd":5})")), 400);
	EXPECT_EQ(status(post(R"({"cmd":"watch"})")), 400);
	EXPECT_EQ(status(post(R"({"cmd":"web"})")), 400);
	EXPECT_EQ(status(post(R"({"cmd":"snapshot","path":"/etc/x"})")), 400);
	EXPECT_EQ(status(post(R"({"cmd":"save","path":"/etc/passwd"})")), 400);
	EXPECT_EQ(status(post(std::string(70000, ' '))), 413);
	EXPECT_EQ(status(exchange("POST /api/command HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Type: application/json\r\n"
				  "Content-Length: 100\r\n\r\n{\"cmd\":")),
		  400);
	EXPECT_EQ(dispatched_, 0);
	const int code = status(exchange("GET / HTTP/1.1\r\nHost: 127.0.0.1\r\n" + std::string(20000, 'X') + ": y\r\n\r\n"));
	EXPECT_TRUE(code >= 400 && code < 500) << code;

	// Bytes at random, then the server still serves.
	std::mt19937 rng(14);
	for (int i = 0; i < 200; ++i) {
		std::string junk(size_t(rng() % 600), '\0');
		for (char &c : junk)
			c = char(rng() % 256);
		if (i % 3 == 0)
			junk = "GET /" + junk + " HTTP/1.1\r\n\r\n";
		const std::string r = exchange(junk);
		const int s = status(r);
		EXPECT_TRUE(s == 0 || (s >= 400 && s < 500)) << s;
	}
	EXPECT_EQ(status(exchange("GET / HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n")), 200);
	EXPECT_GT(server_->counters().refused, 0u);
}

TEST(LiveStream, EncodesEachFrameOnceForEveryClientAndOnlyWhileWatched)
{
	PipelineConfig c;
	c.name = "cam";
	c.sourceUri = std::string("replay:") + CALIBD_TEST_DATA + "/opencv-left?fps=10&loop=1";
	std::string error;
	c.pattern = *PatternSpec::parse("chessboard:9x6:0.025", &error);
	c.detector.timeBudgetMs = 5000;
	auto pipeline = std::make_shared<Pipeline>(c, [](const PipelineEvent &) {});
	ASSERT_EQ(pipeline->start(true, &error), 0) << error;

	LiveStream::Options o;
	o.fps = 5;
	o.maxWidth = 320;
	o.idleAfter = std::chrono::milliseconds(500);
	LiveStream live(o);
	live.setCameras({ { "cam", pipeline } });
	EXPECT_FALSE(live.hasCamera("other"));
	EXPECT_EQ(live.next("other", 0, std::chrono::milliseconds(10)), nullptr);

	// Nobody watches: nothing is encoded, while the pipeline has new frames to show.
	auto processed = [&] { return pipeline->counters().frames.processed; };
	const uint64_t unwatched = processed();
	ASSERT_TRUE(calibd::test::waitFor([&] { return processed() >= unwatched + 3; }, std::chrono::milliseconds(10000)));
	EXPECT_EQ(live.encodedFrames(), 0u);

	// Five clients for two seconds: every one sees the same encoded frames.
	constexpr int kClients = 5;
	std::vector<std::vector<LiveStream::FramePtr>> seen(kClients);
	std::vector<std::thread> clients;
	const auto end = std::chrono::steady_clock::now() + std::chrono::seconds(2);
	for (int i = 0; i < kClients; ++i)
		clients.emplace_back([&, i] {
			uint64_t last = 0;
			while (std::chrono::steady_clock::now() < end)
				if (auto f = live.next("cam", last, std::chrono::milliseconds(500))) {
					last = f->sequence;
					seen[i].push_back(f);
				}
		});
	for (auto &t : clients)
		t.join();
	const uint64_t encoded = live.encodedFrames();
	EXPECT_GE(encoded, 3u);
	EXPECT_LE(encoded, 2u * 5u + 2u) << "more than fps frames a second";
	// One encoded frame per sequence number, shared by every client that got it.
	std::map<uint64_t, const LiveStream::Frame *> bySequence;
	for (int i = 0; i < kClients; ++i) {
		ASSERT_FALSE(seen[i].empty());
		EXPECT_EQ(seen[i].front()->width, 320);
		EXPECT_EQ(seen[i].front()->jpeg.substr(0, 2), std::string("\xff\xd8", 2));
		std::set<uint64_t> sequences;
		for (const auto &f : seen[i]) {
			EXPECT_TRUE(sequences.insert(f->sequence).second) << "a frame sent twice to one client";
			const auto [it, fresh] = bySequence.emplace(f->sequence, f.get());
			EXPECT_EQ(it->second, f.get()) << "frame " << f->sequence << " encoded twice";
		}
	}
	// Every encoded frame reached the clients (one may have been encoded as they left).
	EXPECT_LE(bySequence.size(), encoded);
	EXPECT_GE(bySequence.size() + 1, encoded);

	// Watching stops: encoding stops soon after (idleAfter), while the pipeline
	// goes on processing: no frame encoded over its next six (three encoding
	// intervals at this fps).
	uint64_t idle = live.encodedFrames();
	uint64_t mark = processed();
	EXPECT_TRUE(calibd::test::waitFor(
		[&] {
			if (const uint64_t e = live.encodedFrames(); e != idle) {
				idle = e;
				mark = processed();
			}
			return processed() >= mark + 6;
		},
		std::chrono::milliseconds(5000)))
		<< "still encoding after the clients left";
	live.stop();
	EXPECT_EQ(live.next("cam", 0, std::chrono::milliseconds(10)), nullptr);
	pipeline->shutdown();
}
