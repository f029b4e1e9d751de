// RigHub::addCameraStates: a rig's status names the cameras it cannot take
// instants from now (a camera whose device goes away and comes back, through
// two real pipelines on sources the test unplugs), and its kept instants stay.
#include <atomic>
#include <cerrno>
#include <chrono>
#include <memory>
#include <mutex>
#include <string>

#include <gtest/gtest.h>

#include "frame_source.h"
#include "pipeline.h"
#include "rig_hub.h"
#include "rig_session.h"
#include "wait_for.h"

using namespace calibd;
using namespace std::chrono_literals;

namespace {

// A device the test plugs and unplugs; each open() of the pipeline makes a source of it.
struct Device {
	std::atomic<bool> plugged{ true };
	std::mutex mutex;
	FrameSource::EventCallback onEvent; // of the started source

	// As a driver tells its pipeline that its device went away.
	void unplug()
	{
		plugged = false;
		FrameSource::EventCallback cb;
		{
			std::lock_guard lock(mutex);
			cb = onEvent;
		}
		if (cb)
			cb(FrameSource::Event::Disconnected, "test: device disconnected");
	}
};

class UnpluggableSource : public FrameSource {
public:
	UnpluggableSource(std::shared_ptr<Device> d, std::string bus) : device_(std::move(d)), bus_(std::move(bus)) {}
	int open() override
	{
		if (device_->plugged)
			return 0;
		lastError_ = "test: no such device";
		return -ENODEV;
	}
	int start(FrameCallback, EventCallback onEvent) override
	{
		std::lock_guard lock(device_->mutex);
		device_->onEvent = std::move(onEvent);
		return 0;
	}
	void stop() override
	{
		std::lock_guard lock(device_->mutex);
		device_->onEvent = nullptr;
	}
	void close() override {}
	SourceIdentity identity() const override { return { "test", "unpluggable", bus_, "", "" }; }
	bool isVideo() const override { return true; }
	std::string describe() const override { return "unpluggable " + bus_; }

private:
	std::shared_ptr<Device> device_;
	std::string bus_;
};

PipelineConfig cameraConfig(const std::string &name, const std::shared_ptr<Device> &device)
{
	PipelineConfig c;
	c.name = name;
	c.sourceUri = "test:" + name;
	std::string error;
	c.pattern = *PatternSpec::parse("chessboard:9x6:0.025", &error);
	c.sourceFactory = [device, name](std::string *) { return std::make_unique<UnpluggableSource>(device, name); };
	return c;
}

// One instant seen by both cameras: a board's corners, the same in each.
RigInstant anInstant()
{
	View v;
	v.frameName = "f0";
	v.imageSize = { 640, 480 };
	for (int y = 0; y < 6; ++y)
		for (int x = 0; x < 9; ++x)
			v.corners.emplace_back(100.f + 30.f * x, 100.f + 30.f * y);
	RigInstant in;
	in.views = { v, v };
	return in;
}

RigCameraStatus cameraOf(const RigStatus &s, const std::string &name)
{
	for (const RigCameraStatus &c : s.cameras)
		if (c.name == name)
			return c;
	ADD_FAILURE() << "no camera " << name;
	return {};
}

class RigHubStates : public ::testing::Test {
protected:
	void SetUp() override
	{
		RigConfig rc;
		rc.name = "pair";
		rc.cameras = { "left", "right" };
		std::string error;
		rc.pattern = *PatternSpec::parse("chessboard:9x6:0.025", &error);
		rig_ = std::make_shared<RigSession>(rc, [](size_t) { return std::optional<Calibration>(); }, nullptr);
		ASSERT_EQ(rig_->start(&error), 0) << error;
		hub_.addRig(rig_);
		for (const char *name : { "left", "right" }) {
			auto device = std::make_shared<Device>();
			devices_.push_back(device);
			pipelines_.push_back(std::make_shared<Pipeline>(cameraConfig(name, device), [](const PipelineEvent &) {}));
			hub_.setCamera(name, pipelines_.back());
		}
	}
	void TearDown() override
	{
		for (auto &p : pipelines_)
			p->shutdown();
		rig_->shutdown();
	}

	RigStatus status() const
	{
		RigStatus s = rig_->status();
		hub_.addCameraStates(&s);
		return s;
	}
	bool waitState(size_t camera, PipelineState want)
	{
		return calibd::test::waitFor([&] { return pipelines_[camera]->state() == want; }, 10s);
	}

	RigHub hub_;
	std::shared_ptr<RigSession> rig_;
	std::vector<std::shared_ptr<Device>> devices_;
	std::vector<std::shared_ptr<Pipeline>> pipelines_;
};

} // namespace

TEST_F(RigHubStates, ACameraThatIsNotRunningIsNamed)
{
	// Before the pipelines start: both idle, the rig says so.
	RigStatus s = status();
	EXPECT_EQ(cameraOf(s, "left").pipelineState, PipelineState::Idle);
	EXPECT_NE(s.attention.find("left is idle"), std::string::npos) << s.attention;
	EXPECT_NE(s.attention.find("right is idle"), std::string::npos) << s.attention;
	EXPECT_NE(s.attention.find("when they capture"), std::string::npos) << s.attention;
	// A camera no pipeline runs (removed from the daemon's config at a reload).
	hub_.setCamera("right", nullptr);
	s = status();
	EXPECT_FALSE(cameraOf(s, "right").pipelineState.has_value());
	EXPECT_NE(s.attention.find("right is not running"), std::string::npos) << s.attention;
}

TEST_F(RigHubStates, AVanishedCameraIsNamedUntilItIsBackAndTheInstantsStay)
{
	std::string error;
	for (auto &p : pipelines_)
		ASSERT_EQ(p->start(true, &error), 0) << error;
	ASSERT_TRUE(waitState(0, PipelineState::Capturing));
	ASSERT_TRUE(waitState(1, PipelineState::Capturing));
	RigStatus s = status();
	EXPECT_EQ(s.attention, "");
	EXPECT_EQ(cameraOf(s, "right").pipelineState, PipelineState::Capturing);
	// Two still detections at one instant: the rig keeps an instant.
	const RigInstant in = anInstant();
	for (size_t c = 0; c < 2; ++c) {
		Detection d;
		d.found = true;
		d.corners = in.views[c]->corners;
		d.imageSize = in.views[c]->imageSize;
		d.timestampNs = 1000000000;
		d.frameName = "f0";
		rig_->offer(c, d);
	}
	rig_->finish(); // pairs what is pending
	ASSERT_EQ(rig_->instants().size(), 1u);

	devices_[1]->unplug();
	ASSERT_TRUE(waitState(1, PipelineState::Reconnecting));
	s = status();
	const RigCameraStatus right = cameraOf(s, "right");
	EXPECT_EQ(right.pipelineState, PipelineState::Reconnecting);
	EXPECT_NE(right.pipelineMessage, "");
	EXPECT_EQ(cameraOf(s, "left").pipelineState, PipelineState::Capturing);
	EXPECT_EQ(s.attention.rfind("right is reconnecting: ", 0), 0u) << s.attention;
	EXPECT_EQ(s.attention.find("left"), std::string::npos) << s.attention;
	EXPECT_EQ(s.instants, 1u);

	devices_[1]->plugged = true; // the supervisor's next retry opens it
	ASSERT_TRUE(waitState(1, PipelineState::Capturing));
	s = status();
	EXPECT_EQ(s.attention, "");
	EXPECT_EQ(rig_->instants().size(), 1u);
}
