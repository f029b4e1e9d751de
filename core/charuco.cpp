#include "charuco.h"

#include <algorithm>
#include <cmath>
#include <numeric>

#include <opencv2/aruco/charuco.hpp>
#include <opencv2/imgproc.hpp>

namespace calibd {

// core/pattern.cpp names the dictionaries by these values.
static_assert(cv::aruco::DICT_4X4_50 == 0 && cv::aruco::DICT_4X4_1000 == 3 && cv::aruco::DICT_7X7_1000 == 15 &&
	      cv::aruco::DICT_ARUCO_ORIGINAL == 16 && cv::aruco::DICT_APRILTAG_16h5 == 17 &&
	      cv::aruco::DICT_APRILTAG_36h11 == 20);

namespace {

// OpenCV 4.6's interpolateCornersCharuco() returns corners half a pixel to
// the right of and below the pixel-centre convention calibd (and OpenCV's
// chessboard detector) uses.
constexpr float kInterpolationOffset = 0.5f;

// Corners are refined only where the window fits with this many pixels to spare.
constexpr int kEdgeSpare = 1;
constexpr int kMinHalfWindow = 2;
constexpr int kMaxHalfWindow = 15;

// Recomputes, for each chessboard corner, its nearest markers and their
// nearest corners (what CharucoBoard::create does, private in OpenCV 4.6).
void computeNearestMarkers(cv::aruco::CharucoBoard *board, float squareLength)
{
	const size_t nCorners = board->chessboardCorners.size();
	board->nearestMarkerIdx.assign(nCorners, {});
	board->nearestMarkerCorners.assign(nCorners, {});
	const double tol = std::pow(0.01 * squareLength, 2);
	for (size_t i = 0; i < nCorners; ++i) {
		const cv::Point3f c = board->chessboardCorners[i];
		double best = -1.0;
		for (size_t j = 0; j < board->objPoints.size(); ++j) {
			const auto &m = board->objPoints[j];
			const cv::Point3f centre = (m[0] + m[1] + m[2] + m[3]) * 0.25f;
			const double d = std::pow(centre.x - c.x, 2) + std::pow(centre.y - c.y, 2);
			if (best < 0.0 || d < best - tol) {
				board->nearestMarkerIdx[i].assign(1, static_cast<int>(j));
				best = d;
			} else if (std::abs(d - best) < tol) {
				board->nearestMarkerIdx[i].push_back(static_cast<int>(j));
			}
		}
		for (int j : board->nearestMarkerIdx[i]) {
			const auto &m = board->objPoints[j];
			int bestK = 0;
			for (int k = 1; k < 4; ++k)
				if (cv::norm(m[k] - c) < cv::norm(m[bestK] - c))
					bestK = k;
			board->nearestMarkerCorners[i].push_back(bestK);
		}
	}
}

// The single place a ChArUco corner is refined on the image.
cv::Point2f refineCorner(const cv::Mat &grey, cv::Point2f p, int halfWindow)
{
	std::vector<cv::Point2f> pts{ p };
	cv::cornerSubPix(grey, pts, cv::Size(halfWindow, halfWindow), cv::Size(-1, -1),
			 cv::TermCriteria(cv::TermCriteria::EPS | cv::TermCriteria::COUNT, 40, 0.001));
	return pts[0];
}

double markerSide(const std::vector<cv::Point2f> &m)
{
	return 0.25 * (cv::norm(m[0] - m[1]) + cv::norm(m[1] - m[2]) + cv::norm(m[2] - m[3]) + cv::norm(m[3] - m[0]));
}

} // namespace

cv::Ptr<cv::aruco::CharucoBoard> makeCharucoBoard(const PatternSpec &pattern)
{
	if (!pattern.isCharuco())
		return nullptr;
	const auto sq = static_cast<float>(pattern.squareSize);
	const auto mk = static_cast<float>(pattern.markerSize);
	auto dict = cv::aruco::getPredefinedDictionary(pattern.dictionaryId);
	auto board = cv::aruco::CharucoBoard::create(pattern.squaresX(), pattern.squaresY(), sq, mk, dict);
	if (!pattern.legacy || pattern.squaresY() % 2 != 0)
		return board;

	const float inset = 0.5f * (sq - mk);
	board->objPoints.clear();
	board->ids.clear();
	for (int y = 0; y < pattern.squaresY(); ++y) {
		for (int x = 0; x < pattern.squaresX(); ++x) {
			if (!pattern.squareHasMarker(x, y))
				continue;
			const cv::Point3f tl(x * sq + inset, y * sq + inset, 0.0f);
			board->objPoints.push_back({ tl, tl + cv::Point3f(mk, 0, 0), tl + cv::Point3f(mk, mk, 0),
						     tl + cv::Point3f(0, mk, 0) });
			board->ids.push_back(static_cast<int>(board->ids.size()));
		}
	}
	computeNearestMarkers(board.get(), sq);
	return board;
}

std::string CharucoDetection::reason() const
{
	switch (failure) {
	case Failure::None:
		return "";
	case Failure::NotCharuco:
		return "not a ChArUco pattern or not an 8-bit grey image";
	case Failure::NoMarkers:
		return "no ArUco marker of the board found";
	case Failure::TooFewCorners:
		return "too few ChArUco corners (" + std::to_string(ids.size()) + " from " + std::to_string(markers) +
		       " markers)";
	case Failure::WrongLayout:
		return std::to_string(misplacedMarkers) + " markers are not where their neighbours put them: does the "
		       "pattern (size, legacy layout) match the printed board?";
	case Failure::Collinear:
		return "the ChArUco corners found lie on one line";
	}
	return "unknown";
}

CharucoDetector::CharucoDetector(const PatternSpec &pattern, CharucoOptions options)
	: pattern_(pattern), options_(options), board_(makeCharucoBoard(pattern))
{
	options_.minCorners = std::clamp(options_.minCorners, 1, std::max(1, pattern.cornerCount()));
}

void CharucoDetector::findMarkers(const cv::Mat &grey, std::vector<std::vector<cv::Point2f>> *corners,
				  std::vector<int> *ids) const
{
	cv::Mat search = pattern_.inverted ? cv::Mat(255 - grey) : grey;
	double scale = 1.0;
	if (options_.maxSearchWidth > 0 && grey.cols > options_.maxSearchWidth) {
		scale = static_cast<double>(options_.maxSearchWidth) / grey.cols;
		cv::resize(search, search, cv::Size(), scale, scale, cv::INTER_AREA);
	}
	std::vector<std::vector<cv::Point2f>> rejected;
	auto params = cv::aruco::DetectorParameters::create();
	cv::aruco::detectMarkers(search, board_->dictionary, *corners, *ids, params, rejected);
	if (!ids->empty())
		cv::aruco::refineDetectedMarkers(search, board_, *corners, *ids, rejected);
	if (scale == 1.0)
		return;
	// Pixel centres: x_full + 0.5 = (x_small + 0.5) / scale.
	const float inv = static_cast<float>(1.0 / scale), shift = 0.5f * inv - 0.5f;
	for (auto &m : *corners)
		for (auto &p : m)
			p = p * inv + cv::Point2f(shift, shift);
}

// Every pair of markers diagonally next to each other on the board must be
// next to each other in the image: each marker's homography (its four
// corners) puts the other's centre within half a square of where it
// was found. Read with the wrong layout (or size), most markers move by one
// square together but those where a row wraps do not, and OpenCV would
// return corners with wrong ids.
int CharucoDetector::misplacedMarkers(const std::vector<std::vector<cv::Point2f>> &markerCorners,
				      const std::vector<int> &markerIds) const
{
	const double sq = pattern_.squareSize;
	std::vector<int> misplaced(markerIds.size(), 0);
	auto centre3 = [&](int id) {
		const auto &m = board_->objPoints[id];
		return (m[0] + m[1] + m[2] + m[3]) * 0.25f;
	};
	auto centre2 = [](const std::vector<cv::Point2f> &m) { return (m[0] + m[1] + m[2] + m[3]) * 0.25f; };
	for (size_t a = 0; a < markerIds.size(); ++a) {
		if (markerIds[a] < 0 || markerIds[a] >= static_cast<int>(board_->ids.size()))
			continue;
		std::vector<cv::Point2f> obj;
		for (const cv::Point3f &p : board_->objPoints[markerIds[a]])
			obj.emplace_back(p.x, p.y);
		const cv::Matx33d H = cv::getPerspectiveTransform(obj, markerCorners[a]);
		const cv::Point3f ca = centre3(markerIds[a]);
		const double tol = 0.5 * sq / pattern_.markerSize * markerSide(markerCorners[a]);
		for (size_t b = 0; b < markerIds.size(); ++b) {
			if (b == a || markerIds[b] < 0 || markerIds[b] >= static_cast<int>(board_->ids.size()))
				continue;
			const cv::Point3f cb = centre3(markerIds[b]);
			if (cv::norm(cb - ca) > 1.5 * sq)
				continue;
			const cv::Vec3d q = H * cv::Vec3d(cb.x, cb.y, 1.0);
			const cv::Point2f predicted(static_cast<float>(q[0] / q[2]), static_cast<float>(q[1] / q[2]));
			if (cv::norm(predicted - centre2(markerCorners[b])) > tol)
				misplaced[a] = misplaced[b] = 1;
		}
	}
	return std::accumulate(misplaced.begin(), misplaced.end(), 0);
}

void CharucoDetector::refineCorners(const cv::Mat &grey, const std::vector<std::vector<cv::Point2f>> &markerCorners,
				    const std::vector<int> &markerIds, CharucoDetection *out) const
{
	// Square size in pixels near each corner, from the markers beside it.
	std::vector<double> sides(static_cast<size_t>(board_->ids.size()), 0.0);
	double meanSide = 0.0;
	for (size_t i = 0; i < markerIds.size(); ++i) {
		const int id = markerIds[i];
		if (id >= 0 && id < static_cast<int>(sides.size()))
			sides[id] = markerSide(markerCorners[i]);
		meanSide += markerSide(markerCorners[i]) / markerIds.size();
	}
	const double gapRatio = 0.5 * (pattern_.squareSize - pattern_.markerSize) / pattern_.markerSize;

	std::vector<int> ids;
	std::vector<cv::Point2f> corners;
	for (size_t i = 0; i < out->ids.size(); ++i) {
		double side = 0.0;
		int n = 0;
		for (int j : board_->nearestMarkerIdx[out->ids[i]])
			if (sides[board_->ids[j]] > 0.0) {
				side += sides[board_->ids[j]];
				++n;
			}
		side = n ? side / n : meanSide;
		// The window stays clear of the markers' edges (a gap of (square - marker) / 2).
		const cv::Point2f p = out->corners[i];
		int half = std::clamp(static_cast<int>(0.8 * gapRatio * side), kMinHalfWindow, kMaxHalfWindow);
		const int room = static_cast<int>(std::floor(std::min({ p.x, p.y, grey.cols - 1 - p.x, grey.rows - 1 - p.y }))) -
				 kEdgeSpare;
		half = std::min(half, room);
		if (half < kMinHalfWindow)
			continue;
		ids.push_back(out->ids[i]);
		corners.push_back(options_.refine ? refineCorner(grey, p, half) : p);
	}
	out->ids = std::move(ids);
	out->corners = std::move(corners);
}

CharucoDetection CharucoDetector::detect(const cv::Mat &grey) const
{
	CharucoDetection out;
	if (!board_ || grey.empty() || grey.type() != CV_8UC1)
		return out;

	std::vector<std::vector<cv::Point2f>> markerCorners;
	std::vector<int> markerIds;
	findMarkers(grey, &markerCorners, &markerIds);
	out.markers = static_cast<int>(markerIds.size());
	out.failure = CharucoDetection::Failure::NoMarkers;
	if (markerIds.empty())
		return out;

	out.misplacedMarkers = misplacedMarkers(markerCorners, markerIds);
	if (out.misplacedMarkers > 0) {
		out.failure = CharucoDetection::Failure::WrongLayout;
		return out;
	}
	cv::aruco::interpolateCornersCharuco(markerCorners, markerIds, grey, board_, out.corners, out.ids);
	for (auto &p : out.corners)
		p -= cv::Point2f(kInterpolationOffset, kInterpolationOffset);
	refineCorners(grey, markerCorners, markerIds, &out);

	std::vector<size_t> order(out.ids.size());
	std::iota(order.begin(), order.end(), 0);
	std::sort(order.begin(), order.end(), [&](size_t a, size_t b) { return out.ids[a] < out.ids[b]; });
	CharucoDetection sorted = out;
	for (size_t i = 0; i < order.size(); ++i) {
		sorted.ids[i] = out.ids[order[i]];
		sorted.corners[i] = out.corners[order[i]];
	}
	out = std::move(sorted);

	if (static_cast<int>(out.ids.size()) < options_.minCorners) {
		out.failure = CharucoDetection::Failure::TooFewCorners;
		return out;
	}
	if (cv::aruco::testCharucoCornersCollinear(board_, out.ids)) {
		out.failure = CharucoDetection::Failure::Collinear;
		return out;
	}
	out.failure = CharucoDetection::Failure::None;
	return out;
}

} // namespace calibd
