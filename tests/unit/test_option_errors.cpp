// Every options check says what is wrong in one form, "section.key: what is wrong",
// the key as the config file spells it.
#include <gtest/gtest.h>

#include <string>

#include "assessment.h"
#include "calibrator.h"
#include "detector.h"
#include "option_error.h"
#include "pose_gate.h"

using namespace calibd;

namespace {

template<typename Options>
std::string errorOf(const Options &o)
{
	std::string error;
	EXPECT_FALSE(o.isValid(&error));
	return error;
}

} // namespace

TEST(OptionErrors, DefaultsAreValid)
{
	std::string error;
	EXPECT_TRUE(CalibratorOptions{}.isValid(&error)) << error;
	EXPECT_TRUE(DetectorOptions{}.isValid(&error)) << error;
	EXPECT_TRUE(GateOptions{}.isValid(&error)) << error;
	EXPECT_TRUE(StopOptions{}.isValid(&error)) << error;
}

TEST(OptionErrors, NameTheConfigKeyOnce)
{
	CalibratorOptions solver;
	solver.maxIterations = 0;
	EXPECT_EQ(errorOf(solver), "solver.max_iterations: must be between 1 and 10000");
	solver = {};
	solver.numThreads = 0;
	EXPECT_EQ(errorOf(solver), "solver.threads: must be between 1 and 256");

	DetectorOptions detector;
	detector.timeBudgetMs = -1;
	EXPECT_EQ(errorOf(detector), "detector.time_budget_ms: must be > 0 and <= 60000");

	GateOptions gate;
	gate.average.maxFrames = 0;
	EXPECT_EQ(errorOf(gate), "gate.average_frames: must be between 1 and 300");
	gate = {};
	gate.quality.duplicatePx = -1; // nested: the gate's quality options
	EXPECT_EQ(errorOf(gate), "gate.duplicate_px: must be >= 0 px");
	gate = {};
	gate.coverage.gridCols = 1; // nested: the gate's coverage options
	EXPECT_EQ(errorOf(gate), "gate.coverage_grid: must be between 2x2 and 64x64 cells");

	StopOptions stop;
	stop.maxViews = 2;
	EXPECT_EQ(errorOf(stop), "stop.max_views: must not be below stop.min_views");
	stop = {};
	stop.uncertainty.gridRows = 1; // nested: the stop rule's uncertainty options
	EXPECT_EQ(errorOf(stop), "stop.uncertainty_grid: must be between 2x2 and 200x200 points");
}

TEST(OptionErrors, SplitAndNest)
{
	std::string key, message;
	splitOptionError("solver.min_views: must be >= 3", &key, &message);
	EXPECT_EQ(key, "solver.min_views");
	EXPECT_EQ(message, "must be >= 3");
	splitOptionError("no key here: a sentence", &key, &message);
	EXPECT_EQ(key, "");
	EXPECT_EQ(message, "no key here: a sentence");

	std::string error;
	EXPECT_FALSE(inSection(&error, "gate", "min_sharpness: must be >= 0"));
	EXPECT_EQ(error, "gate.min_sharpness: must be >= 0");
	EXPECT_FALSE(inSection(&error, "stop", "a sentence without a key"));
	EXPECT_EQ(error, "stop: a sentence without a key");
	EXPECT_FALSE(optionError(nullptr, "k", "m")); // no error string wanted
}
