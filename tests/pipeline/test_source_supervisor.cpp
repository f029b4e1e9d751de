// SourceSupervisor on replay sources: open, identity, provenance, stop wins.
#include <filesystem>
#include <mutex>
#include <unistd.h>
#include <vector>

#include <gtest/gtest.h>

#include "source_supervisor.h"
#include "wait_for.h"

using namespace calibd;
namespace fs = std::filesystem;

namespace {

class Supervisor : public ::testing::Test {
protected:
	void SetUp() override
	{
		char tmpl[] = "/tmp/calibd-supervisor-XXXXXX";
		ASSERT_NE(mkdtemp(tmpl), nullptr);
		dir_ = tmpl;
		fs::create_directories(dir_ / "images");
		int n = 0;
		for (const auto &e : fs::directory_iterator(CALIBD_TEST_DATA "/opencv-left"))
			if (e.path().extension() == ".jpg" && n++ < 2)
				fs::copy_file(e.path(), dir_ / "images" / e.path().filename());
	}
	void TearDown() override
	{
		std::error_code ec;
		fs::remove_all(dir_, ec);
	}

	SourceSupervisor::Hooks hooks()
	{
		SourceSupervisor::Hooks h;
		h.setState = [this](SourceSupervisor::State s, const std::string &) {
			std::lock_guard lock(mutex_);
			states_.push_back(s);
		};
		h.onFirstIdentity = [this](const SourceIdentity &id) {
			std::lock_guard lock(mutex_);
			identities_.push_back(id);
		};
		h.onSourceReady = [this](bool, bool lossless) {
			std::lock_guard lock(mutex_);
			lossless_ = lossless;
		};
		h.onFrame = [](const Frame &) {};
		h.onEndOfStream = [] {};
		return h;
	}
	std::string uri(const std::string &sub = "images") const { return "replay:" + (dir_ / sub).string(); }

	fs::path dir_;
	std::mutex mutex_;
	std::vector<SourceSupervisor::State> states_;
	std::vector<SourceIdentity> identities_;
	bool lossless_ = false;
};

} // namespace

TEST_F(Supervisor, OpensOnceWantedAndTakesTheFirstIdentityOnce)
{
	SourceSupervisor s(uri(), "cam", hooks());
	std::string err;
	EXPECT_EQ(s.open(&err), 0);
	EXPECT_FALSE(s.isOpen()) << "capture is not wanted yet";
	s.setWanted(true);
	ASSERT_EQ(s.open(&err), 0) << err;
	EXPECT_TRUE(s.isOpen());
	EXPECT_EQ(s.open(&err), 0) << "already open";
	s.close();
	EXPECT_FALSE(s.isOpen());
	ASSERT_EQ(s.open(&err), 0) << err;
	s.stop();
	std::lock_guard lock(mutex_);
	ASSERT_EQ(identities_.size(), 1u);
	EXPECT_EQ(identities_[0].driver, "replay");
	EXPECT_TRUE(lossless_);
	ASSERT_GE(states_.size(), 2u);
	EXPECT_EQ(states_[0], SourceSupervisor::State::Opening);
	EXPECT_EQ(states_[1], SourceSupervisor::State::Capturing);
	EXPECT_TRUE(s.info().haveIdentity);
	EXPECT_EQ(s.info().identity.key(), identities_[0].key());
}

TEST_F(Supervisor, ProvenanceUsesOnlyTheSharedKeys)
{
	SourceSupervisor s(uri(), "cam", hooks());
	s.setWanted(true);
	std::string err;
	ASSERT_EQ(s.open(&err), 0) << err;
	const auto prov = s.info().provenance;
	ASSERT_FALSE(prov.empty());
	for (const auto &[k, v] : prov)
		EXPECT_TRUE(provenance_key::isKnown(k)) << k;
	EXPECT_EQ(prov.at(provenance_key::kDevice), fs::canonical(dir_ / "images").string());
	EXPECT_EQ(prov.at(provenance_key::kFiles), "2");
	EXPECT_EQ(prov.count("driver"), 0u) << "the identity is not repeated in the provenance";
	EXPECT_TRUE(provenance_key::isKnown("control_focus_absolute"));
	EXPECT_FALSE(provenance_key::isKnown("control_"));
	EXPECT_FALSE(provenance_key::isKnown("source.driver"));
	EXPECT_TRUE(s.sourceCounters().has_value());
	s.stop();
	EXPECT_FALSE(s.sourceCounters().has_value());
}

TEST_F(Supervisor, ASourceThatCannotOpenSaysWhy)
{
	fs::create_directories(dir_ / "empty");
	SourceSupervisor s(uri("empty"), "cam", hooks());
	s.setWanted(true);
	std::string err;
	EXPECT_LT(s.open(&err), 0);
	EXPECT_NE(err.find("no image files"), std::string::npos) << err;
	EXPECT_FALSE(s.isOpen());
	EXPECT_FALSE(s.info().haveIdentity);
}

TEST_F(Supervisor, StopWinsOverAnOpen)
{
	SourceSupervisor s(uri(), "cam", hooks());
	s.setWanted(true);
	s.stop();
	std::string err;
	EXPECT_EQ(s.open(&err), 0);
	EXPECT_FALSE(s.isOpen());
}

// The operator's stop is not undone by the loop's next rounds (the source it
// keeps open while capture is wanted).
TEST_F(Supervisor, TheLoopDoesNotReopenAfterAStop)
{
	SourceSupervisor s(uri(), "cam", hooks(), std::chrono::milliseconds(10));
	s.setWanted(true);
	s.startThread();
	ASSERT_TRUE(calibd::test::waitFor([&] { return s.isOpen(); }, std::chrono::milliseconds(10000)));
	s.setWanted(false);
	s.close();
	const uint64_t before = s.rounds();
	ASSERT_TRUE(calibd::test::waitFor([&] { return s.rounds() >= before + 3; }, std::chrono::milliseconds(5000)));
	EXPECT_FALSE(s.isOpen());
	// And a start still reopens it.
	s.setWanted(true);
	EXPECT_TRUE(calibd::test::waitFor([&] { return s.isOpen(); }, std::chrono::milliseconds(10000)));
	s.stop();
}
