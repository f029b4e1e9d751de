#pragma once

#include <opencv2/core/mat.hpp>

#include "detection.h"
#include "pattern.h"

namespace calibd {

struct DetectorOptions {
	enum class Method {
		Classic,   // findChessboardCorners (on a downscaled copy) + cornerSubPix; SB as fallback
		SectorBased, // findChessboardCornersSB only
	};
	Method method = Method::Classic;
	// Try findChessboardCornersSB when the classic detector finds nothing.
	bool fallbackToSB = true;
	// Frames wider than this are searched on a downscaled copy (the corners are
	// then refined at full resolution). 0 disables downscaling.
	int maxSearchWidth = 640;
	// Time budget per frame in ms for the search stage; a frame that would take
	// longer is given up as Failure::Timeout.
	double timeBudgetMs = 40.0;
	// A board whose corners come closer to the image border than this margin
	// (in multiples of the corner spacing) counts as partial.
	double borderMarginSquares = 0.5;

	bool isValid(std::string *error) const;
};

class Detector {
public:
	Detector(const PatternSpec &pattern, DetectorOptions options = {});

	// grey: CV_8UC1. Never throws on image content.
	Detection detect(const cv::Mat &grey) const;

	const PatternSpec &pattern() const { return pattern_; }

private:
	PatternSpec pattern_;
	DetectorOptions options_;
};

} // namespace calibd
