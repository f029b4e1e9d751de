#pragma once

#include <cstdint>
#include <map>
#include <mutex>
#include <string>
#include <vector>

namespace calibd {

// What the detection worker and the solver measured: frames looked at and
// found, gate decisions by reason, detection and solve times. One lock, held
// only to add a number or to copy them.
class FrameStats {
public:
	struct Snapshot {
		uint64_t processed = 0; // frames the detector looked at
		uint64_t detected = 0;  // of which the board was found in
		std::map<std::string, uint64_t> decisions; // gate decisions by reason
		double detectMedianMs = 0.0;
		double solveMedianMs = 0.0;
		double lastSolveMs = 0.0;
	};

	void recordDetection(bool found, double ms);
	void recordDecision(const std::string &reason);
	// A solve that ended (solved or failed, not cancelled); `solved` adds its time to the median.
	void recordSolve(double ms, bool solved);
	void clearDecisions();

	Snapshot snapshot() const;
	double detectMedianMs() const;
	double lastSolveMs() const;

	// The middle value (the upper middle of an even count); 0 when empty.
	static double median(std::vector<float> v);

private:
	static constexpr size_t kMaxTimes = 100000;
	static void push(std::vector<float> *times, double ms);

	mutable std::mutex mutex_;
	uint64_t processed_ = 0;
	uint64_t detected_ = 0;
	std::map<std::string, uint64_t> decisions_;
	std::vector<float> detectTimes_;
	std::vector<float> solveTimes_;
	double lastSolveMs_ = 0.0;
};

} // namespace calibd
