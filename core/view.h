#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <opencv2/core/matx.hpp>
#include <opencv2/core/types.hpp>

#include "calibration.h"

namespace calibd {

// An accepted detection: what the view store keeps and the journal persists.
struct View {
	uint64_t id = 0;                  // unique per camera, increasing, never reused
	std::string frameName;            // source frame name
	uint64_t sequence = 0;
	int64_t timestampNs = 0;          // CLOCK_MONOTONIC at capture
	int64_t acceptedUnixMs = 0;       // wall clock at acceptance
	cv::Size imageSize;
	std::vector<cv::Point2f> corners; // board order
	std::vector<int> ids;             // board point index of each corner; empty: all, in board order
	// Each corner's covariance from its detection (Detection::cornerCovariance),
	// px^2 (xx, xy, yy); empty when the detection measured none or the corners
	// are an average of frames (HoldAverager). The solver weighs corners by it.
	std::vector<cv::Vec3f> cornerCovariance;
	std::string reason;               // why it was accepted ("coverage", "gain", "forced", "all")
	double gain = 0.0;                // information gain at acceptance, where computed
	bool heldOut = false;             // kept out of the fit for the held-out check
	int frames = 1;                   // still frames averaged into the corners (see HoldAverager)

	ViewObservation observation() const { return { frameName, corners, ids, cornerCovariance }; }
};

} // namespace calibd
