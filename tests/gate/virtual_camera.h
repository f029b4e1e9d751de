#pragma once

// A virtual camera: a FrameSource that renders a board at the poses a script
// gives, frame by frame, on a simulated 30 fps clock. Frame n's timestamp is
// n/30 s whatever the wall time, and a frame is rendered only once the
// pipeline took the last one (isLossless()), so a busy machine changes
// nothing: the pipeline sees a paced video (stillness, averaging of held
// frames and motion checks active, isVideo()) that never drops a frame.

#include <atomic>
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <thread>

#include "calibration.h"
#include "camera_model.h"
#include "frame_source.h"
#include "pattern.h"
#include "renderer.h"

namespace calibd::testing {

// Where the board is during one frame's exposure: from `start` to `end`
// (the same pose when it is held still).
struct Exposure {
	RtCamBoard start;
	RtCamBoard end;
	bool moving = false;
};

class VirtualCamera : public FrameSource {
public:
	static constexpr double kFps = 30.0;
	// Gives frame `index`'s exposure; false ends the stream. Called on the
	// camera's thread, before that frame is rendered.
	using Script = std::function<bool(uint64_t index, Exposure *exposure)>;

	struct Options {
		RenderOptions still;  // held frames, and those where the board moves little
		RenderOptions moving; // frames smeared over more than smearPx (fewer samples: smeared anyway)
		// The corners' travel during an exposure above which a frame is rendered
		// with `moving`, px. Below it a frame may pass the gate's stillness
		// check, so it gets the still frames' samples: too few samples per
		// pixel move the corners by ~0.1 px, which a real camera does not.
		double smearPx = 1.0;
	};

	// `camera` is the true camera (a fisheye renders through its lens' rays).
	VirtualCamera(const CameraModel &camera, const PatternSpec &pattern, const Options &options, Script script);
	~VirtualCamera() override;

	int open() override;
	int start(FrameCallback onFrame, EventCallback onEvent) override;
	void stop() override;
	void close() override;

	SourceIdentity identity() const override;
	bool isVideo() const override { return true; }
	bool isLossless() const override { return true; }
	std::string describe() const override;
	std::map<std::string, std::string> provenance() const override;
	std::map<std::string, uint64_t> counters() const override { return { { "frames", delivered_.load() } }; }

	// Frames handed to the pipeline so far.
	uint64_t delivered() const { return delivered_.load(); }
	// Wall time spent rendering, s.
	double renderSeconds() const { return renderNs_.load() * 1e-9; }

private:
	void run(FrameCallback onFrame, EventCallback onEvent);
	RenderedView render(const Exposure &e, uint64_t seed) const;

	const CameraModel camera_;
	const PatternSpec pattern_;
	const Renderer still_;
	const Renderer moving_;
	const std::optional<BoardImage> texture_; // an AprilGrid's, drawn once
	const double smearPx_;
	const Script script_;
	std::thread thread_;
	std::atomic<bool> stop_{ false };
	std::atomic<uint64_t> delivered_{ 0 };
	std::atomic<int64_t> renderNs_{ 0 };
	uint64_t next_ = 0; // index of the next frame (the camera's thread, or while stopped)
	bool ended_ = false;
};

} // namespace calibd::testing
