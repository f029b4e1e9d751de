#include "charuco.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>

#include <opencv2/aruco/charuco.hpp>
#include <opencv2/imgproc.hpp>

#include "corner_integrity.h"
#include "corner_refine.h"
#include "marker_board.h"

namespace calibd {

// core/pattern.cpp names the dictionaries by these values.
static_assert(cv::aruco::DICT_4X4_50 == 0 && cv::aruco::DICT_4X4_1000 == 3 && cv::aruco::DICT_7X7_1000 == 15 &&
	      cv::aruco::DICT_ARUCO_ORIGINAL == 16 && cv::aruco::DICT_APRILTAG_16h5 == 17 &&
	      cv::aruco::DICT_APRILTAG_36h11 == 20);

namespace {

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

CharucoMarkers CharucoDetector::findMarkers(const cv::Mat &grey) const
{
	CharucoMarkers out;
	if (!board_ || grey.empty() || grey.type() != CV_8UC1)
		return out;
	cv::Mat search = pattern_.inverted ? cv::Mat(255 - grey) : grey;
	double scale = 1.0;
	if (options_.maxSearchWidth > 0 && grey.cols > options_.maxSearchWidth) {
		scale = static_cast<double>(options_.maxSearchWidth) / grey.cols;
		cv::resize(search, search, cv::Size(), scale, scale, cv::INTER_AREA);
		scale = static_cast<double>(search.cols) / grey.cols;
	}
	std::vector<std::vector<cv::Point2f>> rejected;
	auto params = cv::aruco::DetectorParameters::create();
	cv::aruco::detectMarkers(search, board_->dictionary, out.corners, out.ids, params, rejected);
	if (!out.ids.empty())
		cv::aruco::refineDetectedMarkers(search, board_, out.corners, out.ids, rejected);
	if (scale == 1.0)
		return out;
	// Pixel centres: x_full + 0.5 = (x_small + 0.5) / scale.
	const float inv = static_cast<float>(1.0 / scale), shift = 0.5f * inv - 0.5f;
	for (auto &m : out.corners)
		for (auto &p : m)
			p = p * inv + cv::Point2f(shift, shift);
	return out;
}

// Every pair of markers diagonally next to each other on the board must be
// next to each other in the image (misplacedMarkers() in marker_board.h). Read
// with the wrong layout (or size), most markers move by one square together
// but those where a row wraps do not, and OpenCV would return corners with
// wrong ids.
int CharucoDetector::misplacedMarkers(const CharucoMarkers &markers) const
{
	std::vector<std::vector<cv::Point2f>> board, image;
	for (size_t a = 0; a < markers.ids.size(); ++a) {
		const int id = markers.ids[a];
		if (id < 0 || id >= static_cast<int>(board_->ids.size()))
			continue;
		std::vector<cv::Point2f> obj;
		for (const cv::Point3f &p : board_->objPoints[id])
			obj.emplace_back(p.x, p.y);
		board.push_back(std::move(obj));
		image.push_back(markers.corners[a]);
	}
	return calibd::misplacedMarkers(board, image, pattern_.squareSize, pattern_.markerSize);
}

// Where the refinement of a ChArUco corner starts: the board corner through
// the homographies of its nearest markers (their four corners each), averaged
// (what OpenCV's interpolateCornersCharuco does before its own cornerSubPix,
// whose window may reach a marker); the grid steps there (px per square along
// the board's axes, for the saddle fit); and the Chebyshev distance to the
// nearest of those markers, which the refinement window must stay short of.
struct CharucoDetector::Start {
	int id = -1;
	cv::Point2f at;
	cv::Point2d dirP, dirQ;
	double clearance = 0.0;
};

// A start for every corner one of whose nearest markers (two, diagonally
// opposite) was found, ascending by id. At the image's edges the other is
// often cut off: where it would be (carried by the found one's homography)
// still bounds the window.
std::vector<CharucoDetector::Start> CharucoDetector::interpolate(const CharucoMarkers &markers) const
{
	const int nMarkers = static_cast<int>(board_->ids.size());
	std::vector<int> found(nMarkers, -1);
	std::vector<cv::Matx33d> H(nMarkers);
	for (size_t i = 0; i < markers.ids.size(); ++i) {
		const int id = markers.ids[i];
		if (id < 0 || id >= nMarkers || board_->ids[id] != id)
			continue;
		std::vector<cv::Point2f> obj;
		for (const cv::Point3f &p : board_->objPoints[id])
			obj.emplace_back(p.x, p.y);
		H[id] = cv::getPerspectiveTransform(obj, markers.corners[i]);
		found[id] = static_cast<int>(i);
	}
	const auto half = static_cast<float>(0.5 * pattern_.squareSize);
	std::vector<Start> out;
	for (size_t k = 0; k < board_->chessboardCorners.size(); ++k) {
		const std::vector<int> &near = board_->nearestMarkerIdx[k];
		std::vector<int> seen;
		for (int j : near)
			if (found[j] >= 0)
				seen.push_back(j);
		if (seen.empty())
			continue;
		const cv::Point3f c = board_->chessboardCorners[k];
		Start s;
		s.id = static_cast<int>(k);
		cv::Point2d sum(0.0, 0.0);
		for (int j : seen)
			sum += projectThrough(H[j], c);
		s.at = cv::Point2f(sum / static_cast<double>(seen.size()));
		const cv::Matx33d &h = H[seen.front()];
		s.dirP = projectThrough(h, c + cv::Point3f(half, 0, 0)) - projectThrough(h, c - cv::Point3f(half, 0, 0));
		s.dirQ = projectThrough(h, c + cv::Point3f(0, half, 0)) - projectThrough(h, c - cv::Point3f(0, half, 0));
		s.clearance = std::numeric_limits<double>::infinity();
		for (int j : near) {
			std::vector<cv::Point2f> m;
			if (found[j] >= 0)
				m = markers.corners[found[j]];
			else
				for (const cv::Point3f &b : board_->objPoints[j])
					m.emplace_back(projectThrough(h, b));
			s.clearance = std::min(s.clearance, chebyshevToMarker(s.at, m));
		}
		if (std::isfinite(s.at.x) && std::isfinite(s.at.y))
			out.push_back(s);
	}
	return out;
}

void CharucoDetector::refineCorners(const cv::Mat &grey, const std::vector<Start> &starts, CharucoDetection *out) const
{
	out->ids.clear();
	out->corners.clear();
	for (const Start &s : starts) {
		const int half = markerHalfWindowAt(s.at, s.clearance, grey.size());
		if (half == 0)
			continue;
		cv::Point2f p = s.at;
		if (options_.refine && !refineMarkerCorner(grey, s.at, s.dirP, s.dirQ, half, options_.saddleFit, &p))
			continue;
		out->ids.push_back(s.id);
		out->corners.push_back(p);
	}
}

// The corners found laid out on the board's grid (by id), the others absent,
// with the start each came from.
struct CharucoDetector::FoundGrid {
	FoundGrid(int size, const std::vector<Start> &starts, const CharucoDetection &found)
		: grid(static_cast<size_t>(size)), absent(grid.size(), true), startOf(grid.size(), nullptr)
	{
		for (const Start &s : starts)
			startOf[s.id] = &s;
		for (size_t i = 0; i < found.ids.size(); ++i) {
			grid[found.ids[i]] = found.corners[i];
			absent[found.ids[i]] = false;
		}
	}
	std::vector<cv::Point2f> grid;
	std::vector<bool> absent;
	std::vector<const Start *> startOf;
};

// The chessboard's integrity check over the corners found (the others absent
// from the grid): a corner off the grid, or moved far from its start, is
// refined again from where its neighbours put it, in a window that cannot
// reach the next saddle; one still off, or that cannot be predicted, is dropped.
void CharucoDetector::enforceGrid(const cv::Mat &grey, const std::vector<Start> &starts, CharucoDetection *out) const
{
	const int cols = pattern_.cols, rows = pattern_.rows;
	FoundGrid found(cols * rows, starts, *out);
	std::vector<cv::Point2f> &grid = found.grid;
	const std::vector<bool> &absent = found.absent;
	const std::vector<const Start *> &startOf = found.startOf;
	std::vector<GridPrediction> pred;
	std::vector<bool> suspect(grid.size(), false);
	for (int k : offGridCorners(grid, cols, rows, options_.maxGridResidual, &pred, &absent))
		suspect[k] = true;
	for (int k : out->ids) {
		const Start &s = *startOf[k];
		const double spacing = pred[k].ok ? pred[k].spacing : std::min(cv::norm(s.dirP), cv::norm(s.dirQ));
		if (cv::norm(grid[k] - s.at) > options_.maxShiftFraction * spacing)
			suspect[k] = true;
	}
	std::vector<bool> drop(grid.size(), false);
	for (int k : out->ids) {
		if (!suspect[k])
			continue;
		const GridPrediction &g = pred[k];
		drop[k] = true;
		if (!g.ok)
			continue;
		const Start &s = *startOf[k];
		const cv::Point2f at(g.position);
		// The marker is at least this far from the prediction (the triangle inequality).
		const double clearance = s.clearance - std::max(std::abs(at.x - s.at.x), std::abs(at.y - s.at.y));
		const int half = std::min(markerHalfWindowAt(at, clearance, grey.size()),
					  static_cast<int>(std::floor(options_.recheckWindowFraction * g.spacing)));
		if (half < kMarkerMinHalfWindow)
			continue;
		cv::Point2f p;
		if (refineMarkerCorner(grey, at, s.dirP, s.dirQ, half, options_.saddleFit, &p) &&
		    cv::norm(cv::Point2d(p) - g.position) <= options_.maxGridResidual * g.spacing) {
			grid[k] = p;
			drop[k] = false;
		}
	}
	CharucoDetection kept = *out;
	kept.ids.clear();
	kept.corners.clear();
	for (int k : out->ids) {
		if (drop[k]) {
			++kept.dropped;
			continue;
		}
		kept.ids.push_back(k);
		kept.corners.push_back(grid[k]);
	}
	*out = std::move(kept);
}

// The saddle fitted again to each checked corner with its edges bent as the
// grid lines through it (from the corners found around it): the lens bends the
// edges, and the straight-edged fit put the corner on their concave side.
void CharucoDetector::bendEdges(const cv::Mat &grey, const std::vector<Start> &starts, CharucoDetection *out) const
{
	const int cols = pattern_.cols, rows = pattern_.rows;
	FoundGrid found(cols * rows, starts, *out);
	std::vector<cv::Point2f> &grid = found.grid;
	const std::vector<bool> &absent = found.absent;
	const std::vector<const Start *> &startOf = found.startOf;
	for (size_t i = 0; i < out->ids.size(); ++i) {
		const int k = out->ids[i];
		const Start &s = *startOf[k];
		SaddleBends bend;
		bend.edge1 = gridLineBend(grid, cols, rows, k, true, s.dirP, &absent);
		bend.edge2 = gridLineBend(grid, cols, rows, k, false, s.dirQ, &absent);
		if (bend.edge1 == 0.0 && bend.edge2 == 0.0)
			continue;
		const cv::Point2f at = grid[k];
		const double clearance = s.clearance - std::max(std::abs(at.x - s.at.x), std::abs(at.y - s.at.y));
		const int half = std::min(markerHalfWindowAt(at, clearance, grey.size()), CornerRefineOptions{}.saddleMaxHalfWindow);
		cv::Point2f p = at;
		// The bend moves a corner by hundredths of a pixel; more is a bad fit.
		if (half >= kMarkerMinHalfWindow && fitSaddle(grey, half, s.dirP, s.dirQ, &p, bend) && cv::norm(p - at) <= 0.5)
			out->corners[i] = p;
	}
}

CharucoDetection CharucoDetector::detect(const cv::Mat &grey) const
{
	return cornersFrom(grey, findMarkers(grey));
}

CharucoDetection CharucoDetector::cornersFrom(const cv::Mat &grey, const CharucoMarkers &markers) const
{
	CharucoDetection out;
	if (!board_ || grey.empty() || grey.type() != CV_8UC1 || markers.corners.size() != markers.ids.size())
		return out;
	out.markers = static_cast<int>(markers.ids.size());
	out.failure = CharucoDetection::Failure::NoMarkers;
	if (markers.ids.empty())
		return out;

	out.misplacedMarkers = misplacedMarkers(markers);
	if (out.misplacedMarkers > 0) {
		out.failure = CharucoDetection::Failure::WrongLayout;
		return out;
	}
	const std::vector<Start> starts = interpolate(markers);
	refineCorners(grey, starts, &out);
	if (options_.refine)
		enforceGrid(grey, starts, &out);
	if (options_.refine && options_.saddleFit && options_.bentEdges)
		bendEdges(grey, starts, &out);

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
