#include "frame_stats.h"

#include <algorithm>

namespace calibd {

double FrameStats::median(std::vector<float> v)
{
	if (v.empty())
		return 0.0;
	auto mid = v.begin() + v.size() / 2;
	std::nth_element(v.begin(), mid, v.end());
	return *mid;
}

void FrameStats::push(std::vector<float> *times, double ms)
{
	times->push_back(static_cast<float>(ms));
	if (times->size() > kMaxTimes)
		times->erase(times->begin(), times->begin() + kMaxTimes / 2);
}

void FrameStats::recordDetection(bool found, double ms)
{
	std::lock_guard lock(mutex_);
	processed_++;
	if (found)
		detected_++;
	push(&detectTimes_, ms);
}

void FrameStats::recordDecision(const std::string &reason)
{
	std::lock_guard lock(mutex_);
	decisions_[reason]++;
}

void FrameStats::recordSolve(double ms, bool solved)
{
	std::lock_guard lock(mutex_);
	lastSolveMs_ = ms;
	if (solved)
		push(&solveTimes_, ms);
}

void FrameStats::clearDecisions()
{
	std::lock_guard lock(mutex_);
	decisions_.clear();
}

FrameStats::Snapshot FrameStats::snapshot() const
{
	Snapshot s;
	std::vector<float> detect, solve;
	{
		std::lock_guard lock(mutex_);
		s.processed = processed_;
		s.detected = detected_;
		s.decisions = decisions_;
		s.lastSolveMs = lastSolveMs_;
		detect = detectTimes_;
		solve = solveTimes_;
	}
	s.detectMedianMs = median(std::move(detect));
	s.solveMedianMs = median(std::move(solve));
	return s;
}

double FrameStats::detectMedianMs() const
{
	std::vector<float> detect;
	{
		std::lock_guard lock(mutex_);
		detect = detectTimes_;
	}
	return median(std::move(detect));
}

double FrameStats::lastSolveMs() const
{
	std::lock_guard lock(mutex_);
	return lastSolveMs_;
}

} // namespace calibd
