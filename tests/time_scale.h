#pragma once

// How many times slower than an idle machine this one runs now, for the time
// limits of the tests: a busy machine makes a test slower, never failed.
//
//   EXPECT_LT(ms, calibd::test::scaled(500.0));
//
// The factor is a fixed integer workload timed at first use (the median of five
// runs) against its time on an idle 2-core CI machine, never below 1;
// CALIBD_TEST_TIME_SCALE overrides it. tests/timescale.py is the same for the
// Python tests.

#include <algorithm>
#include <array>
#include <chrono>
#include <cstdint>
#include <cstdlib>

namespace calibd::test {

// The workload's time on an idle CI machine (AMD EPYC, -O2), ms.
constexpr double kIdleWorkloadMs = 4.6;

inline double workloadMsOnce()
{
	const auto t0 = std::chrono::steady_clock::now();
	volatile uint64_t sum = 0;
	for (uint64_t i = 0; i < 4000000; ++i)
		sum = sum + i * i % 7;
	return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

inline double timeScale()
{
	static const double scale = [] {
		if (const char *env = std::getenv("CALIBD_TEST_TIME_SCALE"); env && std::atof(env) >= 1.0)
			return std::atof(env);
		std::array<double, 5> runs {};
		for (double &r : runs)
			r = workloadMsOnce();
		std::sort(runs.begin(), runs.end());
		return std::max(1.0, runs[runs.size() / 2] / kIdleWorkloadMs);
	}();
	return scale;
}

inline double scaled(double limit) { return limit * timeScale(); }

} // namespace calibd::test
