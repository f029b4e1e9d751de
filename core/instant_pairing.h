#pragma once

// Instants of a rig: the frames of several cameras taken at one time. Frames pair
// by their capture timestamps (V4L2's and libcamera's on CLOCK_MONOTONIC, a paced
// replay's clock) within a tolerance, or, for recorded stills, by file name (the
// same instant is the same name in each camera's folder). Cameras that are not
// triggered together are up to half a frame period apart: an instant is usable for
// the rig's poses only when the board is still in every camera that sees it, which
// the gate's stillness test says per camera.
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

namespace calibd {

// One frame of one camera: its capture time and its index in that camera's stream.
struct FrameStamp {
	int64_t timestampNs = 0;
	uint64_t index = 0;
};

// One instant: the time of the reference camera's frame, and each camera's frame
// taken with it (none where that camera had no frame within the tolerance).
struct Instant {
	int64_t timestampNs = 0;
	std::vector<std::optional<uint64_t>> frames; // per camera: the frame's index
};

struct Pairing {
	std::vector<Instant> instants;
	std::vector<uint64_t> unpaired; // per camera: frames no instant took
};

// Pairs the cameras' frames (each stream in capture order; camera 0 is the
// reference): each reference frame is an instant, and each other camera gives it
// the nearest of its frames within `toleranceNs` that no earlier instant took. A
// frame is in at most one instant. A non-reference camera's frames no reference
// frame was near are counted as unpaired.
Pairing pairByTime(const std::vector<std::vector<FrameStamp>> &streams, int64_t toleranceNs);

// Pairs recorded stills by name: an instant per name of the reference camera's,
// each other camera's still of the same name taken with it; the index is the
// still's place in that camera's list. Names a camera has and the reference has
// not are unpaired.
Pairing pairByName(const std::vector<std::vector<std::string>> &names);

} // namespace calibd
