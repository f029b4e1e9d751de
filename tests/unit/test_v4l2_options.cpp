// V4L2 source URIs and control-lock planning.
#include <gtest/gtest.h>

#include <linux/videodev2.h>

#include "v4l2_controls.h"
#include "v4l2_options.h"

using namespace calibd;

TEST(V4l2Options, ParsesTheDocumentedExample)
{
	std::string error;
	auto o = V4l2Options::parse("/dev/video0?width=1280&height=720&fps=30&format=YUYV", &error);
	ASSERT_TRUE(o) << error;
	EXPECT_EQ(o->device, "/dev/video0");
	EXPECT_EQ(o->format.width, 1280u);
	EXPECT_EQ(o->format.height, 720u);
	EXPECT_DOUBLE_EQ(o->format.fps, 30.0);
	EXPECT_EQ(o->format.fourcc, kFourccYuyv);
	EXPECT_TRUE(o->matchIdentity);
	EXPECT_TRUE(o->controls.empty());
}

TEST(V4l2Options, DefaultsAndControls)
{
	std::string error;
	auto o = V4l2Options::parse("/dev/video2?focus=30&exposure=200&wb=4600&Loop%20Video=1&match=path&buffers=6",
				    &error);
	ASSERT_TRUE(o) << error;
	EXPECT_EQ(o->format.width, 0u);
	EXPECT_EQ(o->buffers, 6u);
	EXPECT_FALSE(o->matchIdentity);
	EXPECT_EQ(o->controls.at("focus"), "30");
	EXPECT_EQ(o->controls.at("exposure"), "200");
	EXPECT_EQ(o->controls.at("wb"), "4600");
	EXPECT_EQ(o->controls.at("loop_video"), "1");
}

// Without buffers= in the URI, a quarter of a second of frames at the rate the
// device runs at, 4 to 8: 8 at 30 fps (the kernel guest's busy daemon starved
// the driver with 4), 4 at 15 fps or slower, never more than 8.
TEST(V4l2Options, DefaultBuffersFollowTheFrameRate)
{
	std::string error;
	EXPECT_EQ(V4l2Options::parse("/dev/video0", &error)->buffers, 0u) << error;
	EXPECT_EQ(defaultBufferCount(30.0), 8u);
	EXPECT_EQ(defaultBufferCount(29.97), 8u);
	EXPECT_EQ(defaultBufferCount(25.0), 7u);
	EXPECT_EQ(defaultBufferCount(20.0), 5u);
	EXPECT_EQ(defaultBufferCount(16.0), 4u);
	EXPECT_EQ(defaultBufferCount(15.0), 4u);
	EXPECT_EQ(defaultBufferCount(5.0), 4u);
	EXPECT_EQ(defaultBufferCount(60.0), 8u);
	EXPECT_EQ(defaultBufferCount(120.0), 8u);
	EXPECT_EQ(defaultBufferCount(0.0), 8u); // the device did not say
}

TEST(V4l2Options, BusInfoWithoutPath)
{
	std::string error;
	auto o = V4l2Options::parse("?bus=usb-0000:00:14.0-3", &error);
	ASSERT_TRUE(o) << error;
	EXPECT_TRUE(o->device.empty());
	EXPECT_EQ(o->busInfo, "usb-0000:00:14.0-3");
	EXPECT_TRUE(V4l2Options::parse("///dev/video0", &error)) << error;
}

TEST(V4l2Options, RefusesBadInputWithAReason)
{
	const char *bad[] = {
		"",                              // no device
		"video0",                        // not absolute
		"/dev/video0?width=0",           // zero size
		"/dev/video0?width=abc",         // not a number
		"/dev/video0?height=99999",      // too large
		"/dev/video0?fps=-5",            // negative rate
		"/dev/video0?fps=nan",           // not a rate
		"/dev/video0?format=H264",       // not convertible
		"/dev/video0?buffers=1",         // too few buffers
		"/dev/video0?buffers=3",         // fewer than a capture thread late by a frame or two needs
		"/dev/video0?buffers=33",        // too many
		"/dev/video0?match=serial",      // unknown match mode
		"/dev/video0?novalue",           // not key=value
		"/dev/video0?=3",                // empty key
		"/dev/video0?bus=",              // empty bus
	};
	for (const char *uri : bad) {
		std::string error;
		EXPECT_FALSE(V4l2Options::parse(uri, &error)) << uri;
		EXPECT_NE(error.find("v4l2 source"), std::string::npos) << uri << ": " << error;
	}
}

TEST(V4l2Options, NormalizesControlNames)
{
	EXPECT_EQ(normalizeControlName("Focus, Absolute"), "focus_absolute");
	EXPECT_EQ(normalizeControlName("White Balance Temperature"), "white_balance_temperature");
	EXPECT_EQ(normalizeControlName("  OSD Text Mode "), "osd_text_mode");
	EXPECT_EQ(normalizeControlName("loop_video"), "loop_video");
	EXPECT_EQ(normalizeControlName("---"), "");
}

TEST(V4l2Controls, ParsesValues)
{
	EXPECT_EQ(parseControlValue("42"), 42);
	EXPECT_EQ(parseControlValue("-3"), -3);
	EXPECT_EQ(parseControlValue("on"), 1);
	EXPECT_EQ(parseControlValue("false"), 0);
	EXPECT_FALSE(parseControlValue("4.5"));
	EXPECT_FALSE(parseControlValue(""));
	EXPECT_FALSE(parseControlValue("99999999999"));
}

TEST(V4l2Controls, AutofocusIsAlwaysTurnedOff)
{
	auto steps = planControls({});
	ASSERT_EQ(steps.size(), 1u);
	EXPECT_EQ(steps[0].id, static_cast<uint32_t>(V4L2_CID_FOCUS_AUTO));
	EXPECT_EQ(steps[0].value, "0");
	EXPECT_TRUE(steps[0].key.empty()); // implicit: no warning where missing
}

TEST(V4l2Controls, LocksSetTheAutoControlBeforeTheValue)
{
	auto steps = planControls({ { "focus", "30" }, { "exposure", "200" }, { "wb", "4600" }, { "loop_video", "1" } });
	auto index = [&](uint32_t id) {
		for (size_t i = 0; i < steps.size(); ++i)
			if (steps[i].id == id)
				return static_cast<int>(i);
		return -1;
	};
	ASSERT_GE(index(V4L2_CID_FOCUS_AUTO), 0);
	EXPECT_LT(index(V4L2_CID_FOCUS_AUTO), index(V4L2_CID_FOCUS_ABSOLUTE));
	EXPECT_EQ(steps[index(V4L2_CID_FOCUS_ABSOLUTE)].value, "30");
	EXPECT_LT(index(V4L2_CID_EXPOSURE_AUTO), index(V4L2_CID_EXPOSURE_ABSOLUTE));
	EXPECT_EQ(steps[index(V4L2_CID_EXPOSURE_AUTO)].value, std::to_string(V4L2_EXPOSURE_MANUAL));
	EXPECT_LT(index(V4L2_CID_AUTO_WHITE_BALANCE), index(V4L2_CID_WHITE_BALANCE_TEMPERATURE));
	EXPECT_EQ(steps[index(V4L2_CID_WHITE_BALANCE_TEMPERATURE)].value, "4600");
	int focusAutoCount = 0;
	bool named = false;
	for (const ControlStep &s : steps) {
		focusAutoCount += s.id == static_cast<uint32_t>(V4L2_CID_FOCUS_AUTO);
		named |= s.id == 0 && s.name == "loop_video" && s.value == "1";
	}
	EXPECT_EQ(focusAutoCount, 1);
	EXPECT_TRUE(named);
}
