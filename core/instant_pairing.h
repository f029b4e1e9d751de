#pragma once

// Instants of a rig: the frames of several cameras taken at one time. Frames pair
// by their capture timestamps (V4L2's and libcamera's on CLOCK_MONOTONIC, a paced
// replay's clock) within a tolerance, or, for recorded stills, by file name (the
// same instant is the same name in each camera's folder). Cameras that are not
// triggered together are up to half a frame period apart: an instant is usable for
// the rig's poses only when the board is still in every camera that sees it, which
// the gate's stillness test says per camera.
#include <cstdint>
#include <deque>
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

// Live pairing: frames arrive one at a time, from several cameras' threads in
// any order (each camera's in capture order), and an instant is made once no
// later frame can join it. Only frames that show the board are offered (a
// camera that does not see the board offers nothing), so an instant holds the
// cameras that saw the board at once: two or more. A frame no other camera's
// frame was within the tolerance of is unpaired. A frame is final, paired or
// not, once the newest frame offered is `horizonNs` later: cameras whose
// detections run behind the others' by less than that still pair.
class StreamPairer {
public:
	StreamPairer(size_t cameras, int64_t toleranceNs, int64_t horizonNs);

	struct Offered {
		int camera = 0;
		int64_t timestampNs = 0;
		uint64_t token = 0; // the caller's handle of the frame
	};
	// A finished instant: one frame per camera that took part, by camera.
	using Group = std::vector<Offered>;

	// Adds a frame; returns the instants it finished (older frames now final).
	std::vector<Group> offer(int camera, int64_t timestampNs, uint64_t token);
	// Finishes every pending frame (the sources ended).
	std::vector<Group> flush();

	const std::vector<uint64_t> &unpaired() const { return unpaired_; }
	// How far the last unpaired frame was from the nearest pending frame of
	// another camera (beyond the tolerance), ns; -1 when no other camera had one.
	// Clocks that never pair show here: a constant offset between two cameras.
	int64_t lastMissNs() const { return lastMissNs_; }

private:
	std::vector<Group> finish(int64_t before);
	std::deque<Offered> pending_; // by timestamp
	std::vector<uint64_t> unpaired_;
	int64_t tolerance_;
	int64_t horizon_;
	int64_t newest_ = INT64_MIN;
	int64_t lastMissNs_ = -1;
};

} // namespace calibd
