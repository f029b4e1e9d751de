// ControlServer against real sockets with a fake command handler: limits, bad
// clients, deferred replies, watchers, peer credentials.
#include <atomic>
#include <future>
#include <grp.h>
#include <sys/stat.h>
#include <mutex>
#include <poll.h>
#include <pwd.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <sys/wait.h>
#include <thread>
#include <unistd.h>

#include <gtest/gtest.h>

#include "control_server.h"
#include "wait_for.h"

using namespace calibd;
using namespace std::chrono_literals;
using calibd::test::waitFor;

namespace {

// Runs a ControlServer on its own loop thread; tasks run on that thread.
class ServerHarness {
public:
	explicit ServerHarness(ControlServer::Options opts)
	{
		char dir[] = "/tmp/calibd-cs-XXXXXX";
		EXPECT_NE(mkdtemp(dir), nullptr);
		dir_ = dir;
		path_ = dir_ + "/control.sock";
		opts.socketPath = path_;
		server_ = std::make_unique<ControlServer>(
			opts, [this](uint64_t client, const PeerInfo &, const protocol::Request &req) {
				return handle(client, req);
			});
		std::string err;
		EXPECT_EQ(server_->listen(-1, &err), 0) << err;
		thread_ = std::thread([this] { loop(); });
	}
	~ServerHarness()
	{
		stop_ = true;
		thread_.join();
		server_.reset();
		rmdir(dir_.c_str());
	}

	void run(std::function<void()> task)
	{
		std::lock_guard lock(mutex_);
		tasks_.push_back(std::move(task));
	}
	// Runs a task on the loop thread and waits for it.
	template<typename F>
	auto sync(F f)
	{
		std::promise<decltype(f())> p;
		auto fut = p.get_future();
		run([&] { p.set_value(f()); });
		return fut.get();
	}

	const std::string &path() const { return path_; }
	ControlServer &server() { return *server_; }
	std::atomic<uint64_t> lastDeferred{ 0 };

private:
	ControlServer::Outcome handle(uint64_t client, const protocol::Request &req)
	{
		ControlServer::Outcome out;
		if (req.cmd == "status") {
			out.reply = protocol::okReply();
			out.reply["echo"] = req.body.value("payload", "");
		} else if (req.cmd == "calibrate") {
			out.deferred = true;
			lastDeferred = client;
		} else if (req.cmd == "watch") {
			out.reply = protocol::okReply();
			out.watch = true;
			out.watchCamera = req.camera;
		} else if (req.cmd == "snapshot") {
			out.reply = protocol::okReply();
			out.reply["png"] = std::string(size_t(req.body.value("bytes", 0)), 'A');
		} else {
			out.reply = protocol::errorReply(protocol::code::kUnknownCommand, "not in this fake");
		}
		return out;
	}
	void loop()
	{
		while (!stop_) {
			pollfd p{ server_->fd(), POLLIN, 0 };
			poll(&p, 1, 10);
			server_->dispatch();
			server_->tick(std::chrono::steady_clock::now());
			std::vector<std::function<void()>> tasks;
			{
				std::lock_guard lock(mutex_);
				tasks.swap(tasks_);
			}
			for (auto &t : tasks)
				t();
		}
	}

	std::string dir_, path_;
	std::unique_ptr<ControlServer> server_;
	std::thread thread_;
	std::atomic<bool> stop_{ false };
	std::mutex mutex_;
	std::vector<std::function<void()>> tasks_;
};

int connectTo(const std::string &path)
{
	int fd = socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0);
	sockaddr_un addr{};
	addr.sun_family = AF_UNIX;
	strncpy(addr.sun_path, path.c_str(), sizeof(addr.sun_path) - 1);
	if (connect(fd, reinterpret_cast<sockaddr *>(&addr), sizeof(addr)) < 0) {
		close(fd);
		return -1;
	}
	return fd;
}

void sendAll(int fd, const std::string &s)
{
	size_t off = 0;
	while (off < s.size()) {
		ssize_t n = send(fd, s.data() + off, s.size() - off, MSG_NOSIGNAL);
		if (n <= 0)
			return;
		off += size_t(n);
	}
}

// Reads one line (or until EOF/timeout). Returns "" + sets *eof on hang-up.
std::string readLine(int fd, std::chrono::milliseconds timeout = 3000ms, bool *eof = nullptr)
{
	std::string line;
	const auto end = std::chrono::steady_clock::now() + timeout;
	while (std::chrono::steady_clock::now() < end) {
		pollfd p{ fd, POLLIN, 0 };
		if (poll(&p, 1, 20) <= 0)
			continue;
		char c;
		ssize_t n = recv(fd, &c, 1, 0);
		if (n <= 0) {
			if (eof)
				*eof = true;
			return line;
		}
		if (c == '\n')
			return line;
		line += c;
	}
	return line;
}

bool closedByPeer(int fd, std::chrono::milliseconds timeout = 3000ms)
{
	const auto end = std::chrono::steady_clock::now() + timeout;
	while (std::chrono::steady_clock::now() < end) {
		pollfd p{ fd, POLLIN, 0 };
		if (poll(&p, 1, 20) <= 0)
			continue;
		char buf[4096];
		ssize_t n = recv(fd, buf, sizeof(buf), 0);
		if (n <= 0)
			return true;
	}
	return false;
}

nlohmann::json request(int fd, const nlohmann::json &req)
{
	sendAll(fd, protocol::encodeLine(req));
	return nlohmann::json::parse(readLine(fd), nullptr, false);
}

// The "id" of a reply line (null when it is not a JSON object).
nlohmann::json idOf(const std::string &line)
{
	const auto j = nlohmann::json::parse(line, nullptr, false);
	return j.is_object() && j.contains("id") ? j["id"] : nlohmann::json();
}

std::string code(const nlohmann::json &r)
{
	return r.is_object() && r.contains("error") ? r["error"].value("code", "") : "";
}

} // namespace

TEST(ControlServer, RepliesEchoIdAndCarryVersion)
{
	ServerHarness h({});
	int fd = connectTo(h.path());
	ASSERT_GE(fd, 0);
	auto r = request(fd, { { "v", 1 }, { "cmd", "status" }, { "id", 9 }, { "payload", "x" } });
	EXPECT_EQ(r["v"], 1);
	EXPECT_EQ(r["ok"], true);
	EXPECT_EQ(r["id"], 9);
	EXPECT_EQ(r["echo"], "x");
	// Pipelined requests in one write are answered in order.
	sendAll(fd, protocol::encodeLine({ { "v", 1 }, { "cmd", "status" }, { "id", 1 } }) +
			    protocol::encodeLine({ { "v", 1 }, { "cmd", "status" }, { "id", 2 } }));
	EXPECT_EQ(nlohmann::json::parse(readLine(fd))["id"], 1);
	EXPECT_EQ(nlohmann::json::parse(readLine(fd))["id"], 2);
	close(fd);
}

TEST(ControlServer, SocketFileIsMode0660)
{
	ServerHarness h({});
	struct stat st {};
	ASSERT_EQ(stat(h.path().c_str(), &st), 0);
	EXPECT_EQ(st.st_mode & 0777, 0660u);
	EXPECT_TRUE(S_ISSOCK(st.st_mode));
}

TEST(ControlServer, GarbageGetsErrorsAndTheConnectionStays)
{
	ServerHarness h({});
	int fd = connectTo(h.path());
	ASSERT_GE(fd, 0);
	sendAll(fd, "hello\n");
	EXPECT_EQ(code(nlohmann::json::parse(readLine(fd))), "bad_json");
	sendAll(fd, std::string("\x00\x01\xff{", 4) + "\n");
	EXPECT_EQ(code(nlohmann::json::parse(readLine(fd))), "bad_json");
	EXPECT_EQ(code(request(fd, { { "v", 1 }, { "cmd", "fly" } })), "unknown_command");
	EXPECT_EQ(code(request(fd, { { "cmd", "status" } })), "bad_version");
	EXPECT_EQ(request(fd, { { "v", 1 }, { "cmd", "status" } })["ok"], true);
	close(fd);
}

TEST(ControlServer, OverLongLineIsAnsweredThenDropped)
{
	ControlServer::Options o;
	o.maxLineBytes = 1024;
	ServerHarness h(o);
	int fd = connectTo(h.path());
	ASSERT_GE(fd, 0);
	sendAll(fd, std::string(4096, 'a'));
	EXPECT_EQ(code(nlohmann::json::parse(readLine(fd), nullptr, false)), "line_too_long");
	EXPECT_TRUE(closedByPeer(fd));
	close(fd);
	int other = connectTo(h.path());
	EXPECT_EQ(request(other, { { "v", 1 }, { "cmd", "status" } })["ok"], true);
	close(other);
}

TEST(ControlServer, HalfLineThenHangUpIsHarmless)
{
	ServerHarness h({});
	for (int i = 0; i < 20; ++i) {
		int fd = connectTo(h.path());
		sendAll(fd, R"({"v":1,"cmd":"sta)");
		close(fd);
	}
	int fd = connectTo(h.path());
	EXPECT_EQ(request(fd, { { "v", 1 }, { "cmd", "status" } })["ok"], true);
	close(fd);
	EXPECT_LE(h.sync([&] { return h.server().clientCount(); }), 1u);
}

TEST(ControlServer, ShutdownWriteStillGetsTheReply)
{
	ServerHarness h({});
	int fd = connectTo(h.path());
	sendAll(fd, protocol::encodeLine({ { "v", 1 }, { "cmd", "status" }, { "id", "last" } }));
	shutdown(fd, SHUT_WR);
	bool eof = false;
	auto r = nlohmann::json::parse(readLine(fd, 3000ms, &eof), nullptr, false);
	EXPECT_EQ(r["id"], "last");
	EXPECT_TRUE(closedByPeer(fd));
	close(fd);
}

TEST(ControlServer, MaxClientsRefusesTheNextOne)
{
	ControlServer::Options o;
	o.maxClients = 4;
	ServerHarness h(o);
	std::vector<int> fds;
	for (int i = 0; i < 4; ++i) {
		fds.push_back(connectTo(h.path()));
		EXPECT_EQ(request(fds.back(), { { "v", 1 }, { "cmd", "status" } })["ok"], true);
	}
	int extra = connectTo(h.path());
	ASSERT_GE(extra, 0);
	EXPECT_EQ(code(nlohmann::json::parse(readLine(extra), nullptr, false)), "too_many_clients");
	EXPECT_TRUE(closedByPeer(extra));
	close(extra);
	close(fds[0]);
	// A slot frees up once a client leaves.
	bool served = false;
	for (int attempt = 0; attempt < 50 && !served; ++attempt) {
		int again = connectTo(h.path());
		served = request(again, { { "v", 1 }, { "cmd", "status" } })["ok"] == true;
		close(again);
		std::this_thread::sleep_for(20ms);
	}
	EXPECT_TRUE(served);
	for (size_t i = 1; i < fds.size(); ++i)
		close(fds[i]);
}

TEST(ControlServer, IdleClientsAreClosedButWatchersStay)
{
	ControlServer::Options o;
	o.idleTimeout = 300ms;
	ServerHarness h(o);
	int idle = connectTo(h.path());
	int watcher = connectTo(h.path());
	EXPECT_EQ(request(watcher, { { "v", 1 }, { "cmd", "watch" } })["ok"], true);
	// One more client, idle from after the watcher's last request: once it is
	// closed, the watcher has been idle for longer than the timeout too.
	int later = connectTo(h.path());
	EXPECT_TRUE(closedByPeer(idle, 2000ms));
	EXPECT_TRUE(closedByPeer(later, 2000ms));
	ASSERT_TRUE(waitFor([&] { return h.sync([&] { return h.server().clientCount(); }) == 1u; }, 2000ms));
	h.run([&] { h.server().broadcast({ { "v", 1 }, { "event", "frames" }, { "camera", "a" } }); });
	auto e = nlohmann::json::parse(readLine(watcher), nullptr, false);
	EXPECT_EQ(e["event"], "frames");
	close(idle);
	close(later);
	close(watcher);
}

TEST(ControlServer, WatchCanFilterByCamera)
{
	ServerHarness h({});
	int a = connectTo(h.path());
	EXPECT_EQ(request(a, { { "v", 1 }, { "cmd", "watch" }, { "camera", "a" } })["ok"], true);
	h.run([&] {
		h.server().broadcast({ { "v", 1 }, { "event", "x" }, { "camera", "b" } });
		h.server().broadcast({ { "v", 1 }, { "event", "y" }, { "camera", "a" } });
	});
	EXPECT_EQ(nlohmann::json::parse(readLine(a))["event"], "y");
	close(a);
}

TEST(ControlServer, SlowReaderIsDroppedOthersAreServed)
{
	ControlServer::Options o;
	o.maxOutputBytes = 256 * 1024;
	ServerHarness h(o);
	int slow = connectTo(h.path());
	int rcv = 4096;
	setsockopt(slow, SOL_SOCKET, SO_RCVBUF, &rcv, sizeof(rcv));
	EXPECT_EQ(request(slow, { { "v", 1 }, { "cmd", "watch" } })["ok"], true);
	// Never read: flood events until the server gives up on this client.
	const nlohmann::json ev = { { "v", 1 }, { "event", "frames" }, { "pad", std::string(1000, 'p') } };
	for (int i = 0; i < 2000; ++i)
		h.run([&] { h.server().broadcast(ev); });
	bool gone = false;
	for (int i = 0; i < 100 && !gone; ++i) {
		gone = h.sync([&] { return h.server().watcherCount(); }) == 0;
		std::this_thread::sleep_for(20ms);
	}
	EXPECT_TRUE(gone);
	EXPECT_GE(h.sync([&] { return h.server().counters().count("slow_readers") ? h.server().counters().at("slow_readers") : 0; }), 1u);
	int ok = connectTo(h.path());
	EXPECT_EQ(request(ok, { { "v", 1 }, { "cmd", "status" } })["ok"], true);
	close(ok);
	close(slow);
}

TEST(ControlServer, DeferredReplyKeepsRequestOrder)
{
	ServerHarness h({});
	int fd = connectTo(h.path());
	sendAll(fd, protocol::encodeLine({ { "v", 1 }, { "cmd", "calibrate" }, { "id", 1 } }) +
			    protocol::encodeLine({ { "v", 1 }, { "cmd", "status" }, { "id", 2 } }));
	// Nothing comes back until the deferred reply is delivered.
	EXPECT_EQ(readLine(fd, 300ms), "");
	ASSERT_NE(h.lastDeferred.load(), 0u);
	const uint64_t client = h.lastDeferred;
	EXPECT_TRUE(h.sync([&] { return h.server().reply(client, protocol::okReply(1)); }));
	EXPECT_EQ(nlohmann::json::parse(readLine(fd))["id"], 1);
	EXPECT_EQ(nlohmann::json::parse(readLine(fd))["id"], 2);
	close(fd);
	// A client that hangs up while its reply is pending is cleaned up once the
	// reply comes; a reply for an unknown client is refused.
	int fd2 = connectTo(h.path());
	const uint64_t before = h.lastDeferred;
	sendAll(fd2, protocol::encodeLine({ { "v", 1 }, { "cmd", "calibrate" } }));
	for (int i = 0; i < 500 && h.lastDeferred == before; ++i) // until the server has taken the request
		std::this_thread::sleep_for(10ms);
	const uint64_t gone = h.lastDeferred;
	ASSERT_NE(gone, before);
	close(fd2);
	std::this_thread::sleep_for(100ms);
	h.sync([&] { return h.server().reply(gone, protocol::okReply()); });
	EXPECT_EQ(h.sync([&] { return h.server().clientCount(); }), 0u);
	EXPECT_FALSE(h.sync([&] { return h.server().reply(gone, protocol::okReply()); }));
	EXPECT_FALSE(h.sync([&] { return h.server().reply(987654, protocol::okReply()); }));
}

TEST(ControlServer, HalfClosedClientGetsEveryReplyAfterADeferredOne)
{
	ServerHarness h({});
	int fd = connectTo(h.path());
	sendAll(fd, protocol::encodeLine({ { "v", 1 }, { "cmd", "calibrate" }, { "id", 1 } }) +
			    protocol::encodeLine({ { "v", 1 }, { "cmd", "status" }, { "id", 2 } }) +
			    protocol::encodeLine({ { "v", 1 }, { "cmd", "status" }, { "id", 3 } }));
	shutdown(fd, SHUT_WR);
	EXPECT_EQ(readLine(fd, 300ms), "");
	ASSERT_NE(h.lastDeferred.load(), 0u);
	const uint64_t client = h.lastDeferred;
	EXPECT_TRUE(h.sync([&] { return h.server().reply(client, protocol::okReply(1)); }));
	EXPECT_EQ(idOf(readLine(fd)), 1);
	EXPECT_EQ(idOf(readLine(fd)), 2);
	EXPECT_EQ(idOf(readLine(fd)), 3);
	EXPECT_TRUE(closedByPeer(fd));
	close(fd);
}

TEST(ControlServer, HalfClosedClientWaitingForADeferredReplyIsNotDropped)
{
	ControlServer::Options o;
	o.closingGrace = 200ms;
	ServerHarness h(o);
	int fd = connectTo(h.path());
	sendAll(fd, protocol::encodeLine({ { "v", 1 }, { "cmd", "calibrate" }, { "id", "slow" } }));
	shutdown(fd, SHUT_WR);
	ASSERT_TRUE(waitFor([&] { return h.lastDeferred.load() != 0; }, 3000ms));
	const uint64_t client = h.lastDeferred;
	// A half-closed client that came later and does not read its large reply is
	// dropped once its grace is over: by then the deferred one's is over too.
	int unread = connectTo(h.path());
	int rcv = 4096;
	setsockopt(unread, SOL_SOCKET, SO_RCVBUF, &rcv, sizeof(rcv));
	sendAll(unread, protocol::encodeLine({ { "v", 1 }, { "cmd", "snapshot" }, { "bytes", 3 << 20 } }));
	shutdown(unread, SHUT_WR);
	auto dropped = [&] {
		return h.sync([&] { return h.server().counters().count("dropped") ? h.server().counters().at("dropped") : 0; });
	};
	ASSERT_TRUE(waitFor([&] { return dropped() >= 1u; }, 5000ms));
	EXPECT_EQ(dropped(), 1u);
	EXPECT_EQ(h.sync([&] { return h.server().clientCount(); }), 1u);
	EXPECT_TRUE(h.sync([&] { return h.server().reply(client, protocol::okReply("slow")); }));
	EXPECT_EQ(idOf(readLine(fd)), "slow");
	EXPECT_TRUE(closedByPeer(fd));
	close(fd);
	close(unread);
}

TEST(ControlServer, LargeReplyIsDeliveredWhole)
{
	ServerHarness h({});
	int fd = connectTo(h.path());
	sendAll(fd, protocol::encodeLine({ { "v", 1 }, { "cmd", "snapshot" }, { "bytes", 3 << 20 } }));
	std::string line;
	char buf[65536];
	const auto end = std::chrono::steady_clock::now() + 10s;
	while ((line.empty() || line.back() != '\n') && std::chrono::steady_clock::now() < end) {
		pollfd p{ fd, POLLIN, 0 };
		if (poll(&p, 1, 50) <= 0)
			continue;
		ssize_t n = recv(fd, buf, sizeof(buf), 0);
		if (n <= 0)
			break;
		line.append(buf, size_t(n));
	}
	auto r = nlohmann::json::parse(line, nullptr, false);
	ASSERT_TRUE(r.is_object());
	EXPECT_EQ(r["png"].get<std::string>().size(), size_t(3 << 20));
	close(fd);
}

TEST(ControlServer, OtherUsersAreRefusedUnlessInTheGroup)
{
	if (geteuid() != 0)
		GTEST_SKIP() << "needs root to run a client as another user";
	const passwd *nobody = getpwnam("nobody");
	ASSERT_NE(nobody, nullptr);
	for (bool inGroup : { false, true }) {
		ControlServer::Options o;
		const gid_t group = 4242;
		o.group = group;
		ServerHarness h(o);
		// Let the other user reach the socket at all; the daemon's check is what is tested.
		chmod(h.path().c_str(), 0666);
		chmod(h.path().substr(0, h.path().rfind('/')).c_str(), 0755);
		int pipefd[2];
		ASSERT_EQ(pipe(pipefd), 0);
		const pid_t pid = fork();
		ASSERT_GE(pid, 0);
		if (pid == 0) {
			close(pipefd[0]);
			gid_t groups[1] = { group };
			if (setgroups(inGroup ? 1 : 0, groups) < 0 || setgid(nobody->pw_gid) < 0 || setuid(nobody->pw_uid) < 0)
				_exit(10);
			int fd = connectTo(h.path());
			if (fd < 0)
				_exit(11);
			sendAll(fd, protocol::encodeLine({ { "v", 1 }, { "cmd", "status" } }));
			std::string line = readLine(fd);
			[[maybe_unused]] ssize_t n = write(pipefd[1], line.data(), line.size());
			_exit(0);
		}
		close(pipefd[1]);
		std::string got;
		char buf[512];
		ssize_t n;
		while ((n = read(pipefd[0], buf, sizeof(buf))) > 0)
			got.append(buf, size_t(n));
		close(pipefd[0]);
		int status = 0;
		waitpid(pid, &status, 0);
		ASSERT_TRUE(WIFEXITED(status));
		ASSERT_EQ(WEXITSTATUS(status), 0);
		auto r = nlohmann::json::parse(got, nullptr, false);
		if (inGroup)
			EXPECT_EQ(r["ok"], true) << got;
		else
			EXPECT_EQ(code(r), "unauthorized") << got;
	}
}
