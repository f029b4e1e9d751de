// DetectionWorker on recorded stills: every frame looked at and its decision counted,
// kept views announced once each, in order, after they are in the store; the
// operator's capture; the end of a finite source; on a video, the board followed
// from frame to frame.
#include <mutex>
#include <thread>
#include <vector>

#include <gtest/gtest.h>

#include "detection_worker.h"
#include "parts_fixture.h"
#include "solver.h"

using namespace calibd;
using calibd::testing::PartsFixture;

namespace {

// The worker and a solver on the fixture's parts, their threads joined at the end.
class Threads {
public:
	explicit Threads(PartsFixture &f) : f_(f), worker(f.parts()), solver(f.parts())
	{
		workerThread_ = std::thread([this] { worker.run(); });
		solverThread_ = std::thread([this] { solver.run(); });
	}
	~Threads()
	{
		f_.slot.stop();
		f_.scheduler.stop();
		workerThread_.join();
		solverThread_.join();
	}

	PartsFixture &f_;
	DetectionWorker worker;
	Solver solver;

private:
	std::thread workerThread_, solverThread_;
};

uint64_t decided(const FrameStats &stats)
{
	uint64_t n = 0;
	for (const auto &[reason, count] : stats.snapshot().decisions)
		n += count;
	return n;
}

} // namespace

TEST(DetectionWorker, EveryStillIsLookedAtAndEveryKeptViewAnnounced)
{
	PartsFixture f;
	f.cfg.gate.mode = GateOptions::Mode::None; // keep every board
	const auto images = PartsFixture::images(6);
	ASSERT_EQ(images.size(), 6u);
	Threads t(f);
	f.slot.beginSource(false, true);
	for (const auto &[name, grey] : images)
		f.deliver(name, grey);
	f.deliver("blank.png", cv::Mat(images[0].second.size(), CV_8UC1, cv::Scalar(128)));
	f.slot.endOfStream();
	f.results.waitFinished();

	const FrameStats::Snapshot s = f.stats.snapshot();
	EXPECT_EQ(s.processed, 7u);
	EXPECT_EQ(s.detected, 6u);
	EXPECT_EQ(decided(f.stats), 7u) << "one decision per frame looked at";
	EXPECT_EQ(s.decisions.at("all"), 6u);
	EXPECT_EQ(s.decisions.at("no_board"), 1u);

	const auto accepted = f.eventsOf<events::ViewAccepted>();
	ASSERT_EQ(accepted.size(), 6u);
	const auto kept = f.store.snapshot();
	ASSERT_EQ(kept->size(), 6u);
	for (size_t i = 0; i < accepted.size(); ++i) {
		EXPECT_EQ(accepted[i].id, (*kept)[i].id);
		EXPECT_EQ(accepted[i].frame, images[i].first);
		EXPECT_EQ(accepted[i].viewsKept, i + 1) << "announced once it is in the store";
		EXPECT_EQ(accepted[i].reason, "all");
	}
	// The last frame's outcome is the blank one's.
	const auto last = f.latest.outcome();
	ASSERT_TRUE(last.has_value());
	EXPECT_FALSE(last->found);
	EXPECT_EQ(last->decision, "no_board");
	// A lossless source: the worker waited for each solve; the end is Finished.
	EXPECT_FALSE(f.eventsOf<events::Calibrated>().empty());
	std::lock_guard lock(f.mutex);
	ASSERT_FALSE(f.states.empty());
	EXPECT_EQ(f.states.back(), PipelineState::Finished);
}

TEST(DetectionWorker, CaptureKeepsAViewTheGateRefuses)
{
	PartsFixture f;
	const auto images = PartsFixture::images(1);
	ASSERT_EQ(images.size(), 1u);
	Threads t(f);
	f.slot.beginSource(false, true);
	f.deliver("a.jpg", images[0].second);
	f.deliver("again.jpg", images[0].second);
	ASSERT_TRUE(PartsFixture::waitFor([&] { return decided(f.stats) == 2; }));
	EXPECT_EQ(f.store.size(), 1u);
	EXPECT_EQ(f.stats.snapshot().decisions.at("duplicate"), 1u) << "the same board twice";

	t.worker.requestCapture();
	f.deliver("forced.jpg", images[0].second);
	ASSERT_TRUE(PartsFixture::waitFor([&] { return f.eventsOf<events::ViewAccepted>().size() == 2; }));
	const auto accepted = f.eventsOf<events::ViewAccepted>();
	EXPECT_EQ(accepted[1].frame, "forced.jpg");
	EXPECT_EQ(accepted[1].reason, "forced");
	EXPECT_EQ(f.store.size(), 2u);
	// The capture was for one view: the next duplicate is refused again.
	f.deliver("after.jpg", images[0].second);
	ASSERT_TRUE(PartsFixture::waitFor([&] { return decided(f.stats) == 4; }));
	EXPECT_EQ(f.store.size(), 2u);
}

// On a video the worker follows the board on the frames after one where it was
// found (BoardTracker), and searches every frame when tracking is off.
TEST(DetectionWorker, FollowsTheBoardOnAVideo)
{
	const auto images = PartsFixture::images(1);
	ASSERT_EQ(images.size(), 1u);
	for (const bool enabled : { true, false }) {
		PartsFixture f;
		f.cfg.tracking.enabled = enabled;
		std::mutex m;
		std::vector<bool> tracked;
		f.cfg.onStillDetection = [&](const Detection &d) {
			std::lock_guard<std::mutex> lock(m);
			tracked.push_back(d.tracked);
		};
		{
			Threads t(f);
			f.slot.beginSource(true, true);
			for (int i = 0; i < 5; ++i)
				f.deliver("held.png", images[0].second);
			f.slot.endOfStream();
			f.results.waitFinished();
		}
		std::lock_guard<std::mutex> lock(m);
		// The first frame has no frame before it to be still against.
		ASSERT_EQ(tracked.size(), 4u) << "tracking " << enabled;
		for (const bool b : tracked)
			EXPECT_EQ(b, enabled);
	}
}
