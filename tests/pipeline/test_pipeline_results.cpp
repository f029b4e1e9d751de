// PipelineResults: state changes reported once, a calibration's assessment and the
// first time done, errors, the state directory's calibration, reset, the end of a
// finite source.
#include <atomic>
#include <chrono>
#include <thread>

#include <gtest/gtest.h>

#include "pipeline_results.h"

using namespace calibd;

namespace {

std::shared_ptr<const Calibration> calibration(double rms)
{
	auto c = std::make_shared<Calibration>();
	c->rms = rms;
	c->summary.usable = true;
	return c;
}

std::shared_ptr<const Assessment> assessment(bool done, std::vector<std::string> warnings = {})
{
	std::string error;
	const PatternSpec pattern = *PatternSpec::parse("chessboard:9x6:0.025", &error);
	auto a = std::make_shared<Assessment>(Coverage(pattern, cv::Size(640, 480)));
	a->done = done;
	a->warnings = std::move(warnings);
	return a;
}

} // namespace

TEST(PipelineResults, AStateIsReportedWhenItChanges)
{
	PipelineResults r;
	EXPECT_EQ(r.state(), PipelineState::Idle);
	EXPECT_TRUE(r.setState(PipelineState::Capturing, "opened"));
	EXPECT_FALSE(r.setState(PipelineState::Capturing, "opened")) << "nothing changed";
	EXPECT_TRUE(r.setState(PipelineState::Capturing, "reopened")) << "the message changed";
	EXPECT_EQ(r.snapshot().stateMessage, "reopened");
}

TEST(PipelineResults, DoneIsNewOnceAndTheFirstWarningToo)
{
	PipelineResults r;
	r.publish(calibration(0.3));
	bool firstWarning = false;
	EXPECT_FALSE(r.assess(assessment(false, { "rms high" }), true, &firstWarning));
	EXPECT_TRUE(firstWarning);
	EXPECT_FALSE(r.assess(assessment(false, { "rms high" }), true, &firstWarning));
	EXPECT_FALSE(firstWarning) << "the same warning again is not new";
	EXPECT_TRUE(r.assess(assessment(true), true, &firstWarning)) << "done for the first time";
	EXPECT_TRUE(r.done());
	EXPECT_FALSE(r.assess(assessment(true), true, &firstWarning)) << "done is new once";
}

TEST(PipelineResults, AnErrorIsClearedByTheNextCalibration)
{
	PipelineResults r;
	CalibrationError e;
	e.code = CalibrationError::Code::TooFewViews;
	r.fail(e);
	ASSERT_TRUE(r.lastError().has_value());
	r.publish(calibration(0.2));
	EXPECT_FALSE(r.lastError().has_value());
	EXPECT_DOUBLE_EQ(r.calibration()->rms, 0.2);
}

TEST(PipelineResults, ResetDropsWhatTheViewsGave)
{
	PipelineResults r;
	r.setState(PipelineState::Done, "done");
	r.publish(calibration(0.2));
	bool firstWarning = false;
	r.assess(assessment(true), true, &firstWarning);
	r.reset(true);
	const PipelineResults::Snapshot s = r.snapshot();
	EXPECT_EQ(s.calibration, nullptr);
	EXPECT_EQ(s.assessment, nullptr);
	EXPECT_FALSE(s.done);
	EXPECT_EQ(s.state, PipelineState::Capturing) << "done goes back to capturing";
}

TEST(PipelineResults, FromDiskUntilTheCameraOpens)
{
	PipelineResults r;
	Calibration c;
	c.rms = 0.4;
	r.restoreFromDisk(c);
	EXPECT_TRUE(r.snapshot().fromDisk);
	ASSERT_NE(r.calibration(), nullptr);
	EXPECT_DOUBLE_EQ(r.calibration()->rms, 0.4);
	r.setFromDisk(false);
	EXPECT_FALSE(r.snapshot().fromDisk);
}

TEST(PipelineResults, WaitFinishedReturnsAtTheEndOrOnFailure)
{
	for (const bool fails : { false, true }) {
		PipelineResults r;
		std::atomic<bool> ended{ false };
		std::thread t([&] {
			std::this_thread::sleep_for(std::chrono::milliseconds(20));
			ended = true;
			if (fails)
				r.setState(PipelineState::Failed, "the camera is gone");
			else
				r.markFinished();
		});
		r.waitFinished();
		EXPECT_TRUE(ended.load()) << "returned before the end";
		t.join();
	}
}
