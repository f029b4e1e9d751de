// The camera's state directory: found again by camera and source, loaded.
#include <filesystem>
#include <unistd.h>

#include <gtest/gtest.h>

#include "camera_state.h"
#include "view_journal.h"

using namespace calibd;
namespace fs = std::filesystem;

namespace {

class CameraStateDir : public ::testing::Test {
protected:
	void SetUp() override
	{
		char tmpl[] = "/tmp/calibd-camera-state-XXXXXX";
		ASSERT_NE(mkdtemp(tmpl), nullptr);
		dir_ = tmpl;
	}
	void TearDown() override
	{
		std::error_code ec;
		fs::remove_all(dir_, ec);
	}
	fs::path dir_;
};

} // namespace

TEST_F(CameraStateDir, TheDirectoryACameraWroteIsFoundByItsNameAndSource)
{
	const std::string state = dir_.string();
	EXPECT_EQ(findCameraIdentity(state, "left", "replay:/a"), "");
	std::string err;
	fs::create_directories(dir_ / "replay_a");
	fs::create_directories(dir_ / "replay_b");
	ASSERT_EQ(recordCameraOwner((dir_ / "replay_a").string(), "left", "replay:/a", &err), 0) << err;
	ASSERT_EQ(recordCameraOwner((dir_ / "replay_b").string(), "right", "replay:/b", &err), 0) << err;
	EXPECT_EQ(findCameraIdentity(state, "left", "replay:/a"), "replay_a");
	EXPECT_EQ(findCameraIdentity(state, "right", "replay:/b"), "replay_b");
	EXPECT_EQ(findCameraIdentity(state, "left", "replay:/b"), "") << "another source is another camera";
	EXPECT_EQ(findCameraIdentity(state, "other", "replay:/a"), "");
	EXPECT_EQ(findCameraIdentity("", "left", "replay:/a"), "");
	EXPECT_EQ(cameraStateDir(state, "replay_a"), state + "/replay_a");
	EXPECT_EQ(cameraStateDir(state, ""), "");
}

TEST_F(CameraStateDir, LoadingCreatesTheDirectoryAndReplaysTheJournal)
{
	const std::string dir = (dir_ / "cam").string();
	{
		CameraState s = loadCameraState(dir, "cam");
		ASSERT_NE(s.journal, nullptr) << s.error;
		EXPECT_TRUE(s.views.empty());
		EXPECT_FALSE(s.calibration);
		View v;
		v.id = 4;
		v.frameName = "a.png";
		v.imageSize = cv::Size(8, 8);
		v.corners = { cv::Point2f(1.f, 1.f) };
		std::string err;
		ASSERT_EQ(s.journal->appendView(v, &err), 0) << err;
		ASSERT_EQ(s.journal->appendDiscard(4, &err), 0) << err;
		v.id = 5;
		ASSERT_EQ(s.journal->appendView(v, &err), 0) << err;
	}
	CameraState s = loadCameraState(dir, "cam");
	EXPECT_EQ(s.error, "");
	ASSERT_EQ(s.views.size(), 1u);
	EXPECT_EQ(s.views[0].id, 5u);
	EXPECT_EQ(s.lastViewId, 5u);
	EXPECT_EQ(s.dir, dir);
}

TEST_F(CameraStateDir, ADirectoryThatCannotBeMadeIsAnError)
{
	const fs::path file = dir_ / "file";
	FILE *f = fopen(file.c_str(), "w");
	ASSERT_NE(f, nullptr);
	fclose(f);
	CameraState s = loadCameraState((file / "cam").string(), "cam");
	EXPECT_EQ(s.journal, nullptr);
	EXPECT_NE(s.error.find("cannot create state directory"), std::string::npos) << s.error;
}
