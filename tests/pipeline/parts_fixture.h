#pragma once

// The parts a DetectionWorker and a Solver share (PipelineParts), built for a test:
// a chessboard camera with no state directory, the events and states it reports kept
// in order, and frames from the bundled images.
#include <chrono>
#include <filesystem>
#include <mutex>
#include <string>
#include <utility>
#include <vector>

#include <opencv2/imgcodecs.hpp>

#include "pipeline_parts.h"

namespace calibd::testing {

class PartsFixture {
public:
	PartsFixture() : supervisor("virtual:none", "test", SourceSupervisor::Hooks{})
	{
		std::string error;
		cfg.name = "test";
		cfg.pattern = *PatternSpec::parse("chessboard:9x6:0.025", &error);
		cfg.detector.timeBudgetMs = 5000; // loaded and instrumented machines
		cfg.saveWhenDone = false;
	}

	PipelineParts parts()
	{
		return PipelineParts{ cfg, slot, store, scheduler, results, stats, latest, supervisor,
				      [this](const PipelineEvent &e) {
					      std::lock_guard lock(mutex);
					      events.push_back(e);
				      },
				      [this](PipelineState s, const std::string &) {
					      std::lock_guard lock(mutex);
					      states.push_back(s);
					      results.setState(s, "");
				      } };
	}

	// The bundled left camera's chessboard images, in name order.
	static std::vector<std::pair<std::string, cv::Mat>> images(size_t count)
	{
		std::vector<std::string> names;
		for (const auto &e : std::filesystem::directory_iterator(CALIBD_TEST_DATA "/opencv-left"))
			if (e.path().extension() == ".jpg")
				names.push_back(e.path().string());
		std::sort(names.begin(), names.end());
		std::vector<std::pair<std::string, cv::Mat>> out;
		for (size_t i = 0; i < names.size() && out.size() < count; ++i)
			out.emplace_back(std::filesystem::path(names[i]).filename().string(),
					 cv::imread(names[i], cv::IMREAD_GRAYSCALE));
		return out;
	}

	// Delivers one still, as a lossless source would (put() waits for the worker).
	void deliver(const std::string &name, const cv::Mat &grey)
	{
		Frame f;
		f.sequence = ++sequence;
		f.timestampNs = int64_t(sequence) * 33000000;
		f.grey = grey;
		f.name = name;
		slot.put(f);
	}

	template<typename Event>
	std::vector<Event> eventsOf()
	{
		std::lock_guard lock(mutex);
		std::vector<Event> out;
		for (const PipelineEvent &e : events)
			if (const auto *x = std::get_if<Event>(&e))
				out.push_back(*x);
		return out;
	}

	// Waits until pred() holds, at most `limit`; returns whether it held.
	template<typename Pred>
	static bool waitFor(Pred pred, std::chrono::seconds limit = std::chrono::seconds(120))
	{
		const auto deadline = std::chrono::steady_clock::now() + limit;
		while (!pred()) {
			if (std::chrono::steady_clock::now() > deadline)
				return false;
			std::this_thread::sleep_for(std::chrono::milliseconds(5));
		}
		return true;
	}

	PipelineConfig cfg;
	FrameSlot slot;
	ViewStore store;
	SolveScheduler scheduler{ 8 };
	PipelineResults results;
	FrameStats stats;
	LatestFrame latest;
	SourceSupervisor supervisor;
	uint64_t sequence = 0;

	std::mutex mutex; // guards events and states
	std::vector<PipelineEvent> events;
	std::vector<PipelineState> states;
};

} // namespace calibd::testing
