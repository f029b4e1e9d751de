// The components' loggers as setupLogging sets them from the config: a
// component's own level, the default level for the others, the component's
// name and the camera's in every line.
#include <regex>

#include <gtest/gtest.h>
#include <spdlog/sinks/ringbuffer_sink.h>

#include "component_log.h"
#include "config.h"
#include "logging.h"

using namespace calibd;

namespace {

const char *kCameras = R"(cameras:
  - name: left
    source: "replay:/data/left"
    pattern: "chessboard:9x6:0.025"
)";

class Logging : public ::testing::Test {
protected:
	void TearDown() override { setupLogging("info"); } // back to stderr

	// Sets the loggers up from a config's `log` section, into the ring buffer.
	void setUpFrom(const std::string &log)
	{
		DaemonConfig c;
		std::string err;
		ASSERT_EQ(parseConfig(log + kCameras, "calibd.yaml", &c, &err), 0) << err;
		ASSERT_TRUE(setupLogging(c.logLevel, c.componentLogLevels, sink_));
	}

	std::vector<std::string> lines() const { return sink_->last_formatted(); }

	bool logged(const std::string &text) const
	{
		for (const std::string &l : lines())
			if (l.find(text) != std::string::npos)
				return true;
		return false;
	}

	std::shared_ptr<spdlog::sinks::ringbuffer_sink_mt> sink_ =
		std::make_shared<spdlog::sinks::ringbuffer_sink_mt>(64);
};

} // namespace

TEST_F(Logging, AComponentsLevelFromTheConfigTakesEffect)
{
	setUpFrom("log: { level: info, v4l2: debug }\n");
	logs::v4l2().debug("v4l2 probe at debug");
	logs::pipeline().debug("pipeline probe at debug");
	logs::pipeline().info("pipeline probe at info");
	logs::replay().debug("replay probe at debug");
	EXPECT_TRUE(logged("[v4l2] v4l2 probe at debug"));
	EXPECT_TRUE(logged("[pipeline] pipeline probe at info"));
	EXPECT_FALSE(logged("pipeline probe at debug"));
	EXPECT_FALSE(logged("replay probe at debug"));
	EXPECT_EQ(lines().size(), 2u);
}

TEST_F(Logging, TheDefaultLevelCoversTheOtherComponents)
{
	setUpFrom("log: { level: warn, web: error, daemon: trace }\n");
	logs::socket().info("socket at info");
	logs::socket().warn("socket at warn");
	logs::web().warn("web at warn");
	logs::daemon().trace("daemon at trace");
	EXPECT_FALSE(logged("socket at info"));
	EXPECT_TRUE(logged("[socket] socket at warn"));
	EXPECT_FALSE(logged("web at warn"));
	EXPECT_TRUE(logged("[daemon] daemon at trace"));
}

TEST_F(Logging, TheLineShowsTimeLevelAndComponent)
{
	setUpFrom("");
	logs::replay().warn("skipping '{}': {}", "a.png", "unreadable");
	ASSERT_EQ(lines().size(), 1u);
	const std::regex line(
		R"(^\d{4}-\d\d-\d\d \d\d:\d\d:\d\d\.\d{3} warning \[replay\] skipping 'a\.png': unreadable\n?$)");
	EXPECT_TRUE(std::regex_search(lines()[0], line)) << lines()[0];
}

TEST_F(Logging, ACamerasLogPutsTheCameraIn)
{
	setUpFrom("log_level: info\n");
	const logs::CameraLog log(logs::pipeline(), "front");
	log.warn("source stalled: {}", "no frame for 2000 ms");
	log.debug("not at info");
	ASSERT_EQ(lines().size(), 1u);
	EXPECT_TRUE(logged("[pipeline] front: source stalled: no frame for 2000 ms")) << lines()[0];
}

TEST_F(Logging, AReloadSetsTheLevelsAnew)
{
	setUpFrom("log: { v4l2: debug }\n");
	ASSERT_TRUE(setLogLevels("info", {}));
	logs::v4l2().debug("after the reload");
	EXPECT_FALSE(logged("after the reload"));
	ASSERT_TRUE(setLogLevels("error", { { "libcamera", "trace" } }));
	logs::libcamera().trace("libcamera at trace");
	logs::v4l2().warn("v4l2 at warn");
	EXPECT_TRUE(logged("[libcamera] libcamera at trace"));
	EXPECT_FALSE(logged("v4l2 at warn"));
}

TEST_F(Logging, UnknownLevelsAndComponentsAreRefused)
{
	setUpFrom("");
	EXPECT_FALSE(setLogLevels("chatty", {}));
	EXPECT_FALSE(setLogLevels("info", { { "usb", "debug" } }));
	EXPECT_FALSE(setLogLevels("info", { { "v4l2", "loud" } }));
	logs::v4l2().info("still at info");
	EXPECT_TRUE(logged("still at info"));
}

TEST(ComponentLog, EveryComponentHasALoggerOfItsName)
{
	for (std::string_view name : logs::kComponents) {
		ASSERT_NE(logs::find(name), nullptr) << name;
		EXPECT_EQ(logs::find(name)->name(), name);
	}
	EXPECT_EQ(logs::find("usb"), nullptr);
	EXPECT_EQ(&logs::v4l2(), logs::find("v4l2"));
	EXPECT_EQ(&logs::socket(), logs::find("socket"));
}
