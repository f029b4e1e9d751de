#pragma once

// What the tests on rendered boards share: a pattern from its spec string and
// the detector's options for a still whose accuracy, not speed, is under test.
#include <string>

#include <gtest/gtest.h>

#include "detector.h"
#include "pattern.h"

namespace calibd {

// The pattern of a spec string; a test failure (and an empty pattern) when it does not parse.
inline PatternSpec parsed(const std::string &spec)
{
	std::string err;
	auto p = PatternSpec::parse(spec, &err);
	EXPECT_TRUE(p) << err;
	return p.value_or(PatternSpec{});
}

// A still's exhaustive search with a budget of seconds: the machine may be busy.
inline DetectorOptions stillOptions()
{
	DetectorOptions o;
	o.timeBudgetMs = 5000.0;
	o.exhaustive = true;
	return o;
}

} // namespace calibd
