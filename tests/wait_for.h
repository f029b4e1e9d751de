#pragma once

// Waiting in a test for what it waits for, not for a fixed time:
//
//   ASSERT_TRUE(calibd::test::waitFor([&] { return server.clientCount() == 0; }, 5s));
//
// Polls `pred` every few milliseconds until it holds or `deadline` (scaled to
// how busy the machine is, time_scale.h) has passed; returns the last answer.
// The deadline only bounds a failing test: a passing one returns as soon as
// the condition holds.

#include <chrono>
#include <thread>

#include "time_scale.h"

namespace calibd::test {

template<typename Pred>
bool waitFor(Pred &&pred, std::chrono::milliseconds deadline,
	     std::chrono::milliseconds step = std::chrono::milliseconds(2))
{
	const auto end = std::chrono::steady_clock::now() +
			 std::chrono::duration_cast<std::chrono::steady_clock::duration>(
				 std::chrono::duration<double, std::milli>(scaled(double(deadline.count()))));
	while (!pred()) {
		if (std::chrono::steady_clock::now() >= end)
			return pred();
		std::this_thread::sleep_for(step);
	}
	return true;
}

} // namespace calibd::test
