#pragma once

#include <string>
#include <vector>

#include <opencv2/core/mat.hpp>
#include <opencv2/core/types.hpp>

#include "pattern.h"

namespace cv::aruco {
class CharucoBoard;
}

namespace calibd {

// OpenCV's board for a ChArUco pattern, with the legacy marker layout when the
// pattern asks for it (OpenCV 4.6 cannot make one itself). Null for a chessboard.
cv::Ptr<cv::aruco::CharucoBoard> makeCharucoBoard(const PatternSpec &pattern);

struct CharucoOptions {
	// Fewest ChArUco corners a view must give; clipped to the board's corner
	// count. Lower it for small boards seen partly.
	int minCorners = 12;
	// Markers are searched on a copy downscaled to at most this width (bounded
	// time on large frames); corners are then found at full resolution. 0 = never downscale.
	int maxSearchWidth = 960;
	// Refine each corner on the image (cornerSubPix); off only to see the
	// interpolated corners themselves.
	bool refine = true;
};

struct CharucoDetection {
	enum class Failure { None, NotCharuco, NoMarkers, TooFewCorners, Collinear, WrongLayout };

	Failure failure = Failure::NotCharuco;
	int markers = 0;                   // markers found
	int misplacedMarkers = 0;          // markers not where their neighbours put them (wrong layout or size)
	std::vector<int> ids;              // ChArUco corner ids = board point indices (q*cols + p)
	std::vector<cv::Point2f> corners;  // pixel-centre convention, as every calibd corner

	bool ok() const { return failure == Failure::None; }
	std::string reason() const;        // "" when ok
};

// Finds the corners of one ChArUco board in grey images. Holds the board and
// detector parameters; detect() is const and may run on several threads.
class CharucoDetector {
public:
	explicit CharucoDetector(const PatternSpec &pattern, CharucoOptions options = {});

	CharucoDetection detect(const cv::Mat &grey) const;

	const PatternSpec &pattern() const { return pattern_; }

private:
	void findMarkers(const cv::Mat &grey, std::vector<std::vector<cv::Point2f>> *corners,
			 std::vector<int> *ids) const;
	int misplacedMarkers(const std::vector<std::vector<cv::Point2f>> &markerCorners,
			     const std::vector<int> &markerIds) const;
	void refineCorners(const cv::Mat &grey, const std::vector<std::vector<cv::Point2f>> &markerCorners,
			   const std::vector<int> &markerIds, CharucoDetection *out) const;

	PatternSpec pattern_;
	CharucoOptions options_;
	cv::Ptr<cv::aruco::CharucoBoard> board_;
};

} // namespace calibd
