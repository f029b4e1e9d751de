// Solver: solves the store's views when asked, publishes the calibration and its
// assessment (events in that order), refuses too few views, and at done sets the
// state and writes the output.
#include <filesystem>
#include <thread>

#include <gtest/gtest.h>

#include "detector.h"
#include "parts_fixture.h"
#include "solver.h"

using namespace calibd;
using calibd::testing::PartsFixture;

namespace {

// Adds the first `count` bundled boards to the store as views.
void addViews(PartsFixture &f, size_t count)
{
	Detector detector(f.cfg.pattern, f.cfg.detector);
	for (const auto &[name, grey] : PartsFixture::images(count)) {
		const Detection det = detector.detect(grey);
		ASSERT_TRUE(det.found) << name;
		View v;
		v.frameName = name;
		v.imageSize = det.imageSize;
		v.corners = det.corners;
		v.reason = "all";
		f.store.add(&v).wait();
	}
}

// Runs a solver thread on the fixture until the solve asked for now is done.
void solveOnce(PartsFixture &f)
{
	Solver solver(f.parts());
	std::thread thread([&] { solver.run(); });
	const uint64_t target = f.scheduler.request(true);
	f.scheduler.wait(target);
	f.scheduler.stop();
	thread.join();
}

} // namespace

TEST(Solver, PublishesTheCalibrationThenItsAssessment)
{
	PartsFixture f;
	addViews(f, 6);
	solveOnce(f);
	const auto calib = f.results.calibration();
	ASSERT_NE(calib, nullptr);
	EXPECT_EQ(calib->viewNames.size(), 6u);
	EXPECT_LT(calib->rms, 1.0);
	EXPECT_EQ(calib->provenance.at("camera_name"), "test");
	EXPECT_EQ(calib->provenance.at("views_kept"), "6");
	ASSERT_NE(f.results.assessment(), nullptr);
	EXPECT_FALSE(f.results.lastError().has_value());

	std::lock_guard lock(f.mutex);
	int calibrated = -1, assessed = -1;
	for (size_t i = 0; i < f.events.size(); ++i) {
		if (std::holds_alternative<events::Calibrated>(f.events[i]) && calibrated < 0)
			calibrated = int(i);
		if (std::holds_alternative<events::Assessed>(f.events[i]) && assessed < 0)
			assessed = int(i);
	}
	ASSERT_GE(calibrated, 0);
	EXPECT_GT(assessed, calibrated) << "the assessment is of the calibration announced before it";
	EXPECT_EQ(std::get<events::Calibrated>(f.events[calibrated]).calibration, calib);
}

TEST(Solver, TooFewViewsIsAnErrorNotACalibration)
{
	PartsFixture f;
	addViews(f, 2);
	solveOnce(f);
	EXPECT_EQ(f.results.calibration(), nullptr);
	ASSERT_TRUE(f.results.lastError().has_value());
	EXPECT_EQ(f.results.lastError()->code, CalibrationError::Code::TooFewViews);
	EXPECT_TRUE(f.eventsOf<events::Calibrated>().empty());
}

TEST(Solver, DoneSetsTheStateAndWritesTheOutput)
{
	PartsFixture f;
	const std::filesystem::path out =
		std::filesystem::temp_directory_path() / ("calibd-solver-" + std::to_string(::getpid()) + ".yaml");
	f.cfg.saveWhenDone = true;
	f.cfg.outputPath = out.string();
	f.cfg.stop.targetUncertaintyPx = 0.0;
	f.cfg.stop.maxViews = 4; // done at four views, whatever the uncertainty
	f.cfg.stop.minViews = 3;
	f.cfg.stop.requireImageCorners = false;
	addViews(f, 4);
	solveOnce(f);
	EXPECT_TRUE(f.results.done());
	{
		std::lock_guard lock(f.mutex);
		ASSERT_FALSE(f.states.empty());
		EXPECT_EQ(f.states.back(), PipelineState::Done);
	}
	const auto saved = f.eventsOf<events::Saved>();
	ASSERT_EQ(saved.size(), 1u);
	EXPECT_EQ(saved[0].path, out.string());
	EXPECT_TRUE(std::filesystem::exists(out));
	std::filesystem::remove(out);
}
