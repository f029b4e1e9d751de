#include "charuco.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>

#include <opencv2/aruco/charuco.hpp>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

#include "corner_integrity.h"
#include "corner_refine.h"
#include "marker_board.h"
#include "point_symmetry.h"

namespace calibd {

// core/pattern.cpp names the dictionaries by these values.
static_assert(cv::aruco::DICT_4X4_50 == 0 && cv::aruco::DICT_4X4_1000 == 3 && cv::aruco::DICT_7X7_1000 == 15 &&
	      cv::aruco::DICT_ARUCO_ORIGINAL == 16 && cv::aruco::DICT_APRILTAG_16h5 == 17 &&
	      cv::aruco::DICT_APRILTAG_36h11 == 20);

namespace {

// The point-symmetry fit stops this far (px) short of the markers' bits, and
// needs a region at least this wide (radius, px).
constexpr double kBitSparePx = 1.5;
constexpr double kMinSymmetricRadiusPx = 3.0;
// A centre of symmetry: the halves' mismatch under this fraction of their
// spread (0 symmetric, 1 unrelated, 2 an edge), a well-posed fit, contrast.
// On the real wide-angle pair 2847 of 3083 fits end under 0.02; those from
// 0.22 to 0.41 sat 4-6 px off the corner (a point the markers' first bits
// happen to mirror about).
constexpr double kMaxAsymmetry = 0.1;
constexpr double kMinConditioning = 0.05;
constexpr double kMinContrast = 4.0;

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
	if (board_) {
		// Around a corner the image is point symmetric out to the markers'
		// bits: the white margin, then the marker's border of one bit.
		const double f = pattern.markerSize / pattern.squareSize;
		symmetricRadius_ = 0.5 * (1.0 - f) + f / (board_->dictionary->markerSize + 2);
	}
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
// next to each other in the image (marker_board.h). Read with the wrong layout
// (or size), most markers move by one square together but those where a row
// wraps do not, and OpenCV would return corners with wrong ids. A marker misread
// as one of elsewhere on the board disagrees with all its neighbours: a few such
// (at most kMaxMisreadShare of the markers, one always) are left out of *kept and
// counted in *misread; more, or disagreements no vote settles, are a wrong
// layout: the markers out of place are returned (0: none, or only misread ones).
int CharucoDetector::misplacedMarkers(const CharucoMarkers &markers, CharucoMarkers *kept, int *misread) const
{
	std::vector<std::vector<cv::Point2f>> board, image;
	std::vector<size_t> index; // into markers
	for (size_t a = 0; a < markers.ids.size(); ++a) {
		const int id = markers.ids[a];
		if (id < 0 || id >= static_cast<int>(board_->ids.size()))
			continue;
		std::vector<cv::Point2f> obj;
		for (const cv::Point3f &p : board_->objPoints[id])
			obj.emplace_back(p.x, p.y);
		board.push_back(std::move(obj));
		image.push_back(markers.corners[a]);
		index.push_back(a);
	}
	*kept = markers;
	*misread = 0;
	bool resolved = false;
	const std::vector<int> out = misreadMarkers(board, image, pattern_.squareSize, pattern_.markerSize, &resolved);
	if (out.empty())
		return 0;
	const auto allowed = std::max<size_t>(1, static_cast<size_t>(kMaxMisreadShare * static_cast<double>(board.size())));
	if (!resolved || out.size() > allowed)
		return calibd::misplacedMarkers(board, image, pattern_.squareSize, pattern_.markerSize);
	std::vector<char> drop(markers.ids.size(), 0);
	for (int i : out)
		drop[index[size_t(i)]] = 1;
	kept->ids.clear();
	kept->corners.clear();
	for (size_t a = 0; a < markers.ids.size(); ++a)
		if (!drop[a]) {
			kept->ids.push_back(markers.ids[a]);
			kept->corners.push_back(markers.corners[a]);
		}
	*misread = static_cast<int>(out.size());
	return 0;
}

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
		cv::Point2f p = s.at;
		bool ok = half > 0;
		if (options_.refine) {
			ok = ok && refineMarkerCorner(grey, s.at, s.dirP, s.dirQ, half, options_.saddleFit, &p);
			ok = ok || symmetricCorner(grey, s.at, s, starts, options_.maxShiftFraction, &p);
		}
		if (!ok)
			continue;
		out->ids.push_back(s.id);
		out->corners.push_back(p);
	}
}

// The perspective gradient (fitPointSymmetry) at s's corner, of the homography
// fitted to the starts of the corners within two squares of it (their error,
// a fraction of a pixel, hardly moves the curvature over that span). False
// when fewer than 6 of them, or collinear: a centre of symmetry taken without
// the perspective is off by a few hundredths of a pixel on a slanted board,
// the same way on every view.
bool CharucoDetector::localPerspective(const std::vector<Start> &starts, const Start &s, cv::Vec2d *g) const
{
	constexpr int kReach = 2;
	const int cols = pattern_.cols;
	const int p0 = s.id % cols, q0 = s.id / cols;
	std::vector<cv::Point2f> board, image;
	for (const Start &n : starts) {
		if (std::abs(n.id % cols - p0) > kReach || std::abs(n.id / cols - q0) > kReach)
			continue;
		const cv::Point3f b = board_->chessboardCorners[n.id];
		board.emplace_back(b.x, b.y);
		image.push_back(n.at);
	}
	if (board.size() < 6)
		return false;
	const cv::Mat H = cv::findHomography(board, image, 0);
	if (H.empty())
		return false;
	const cv::Point3f b = board_->chessboardCorners[s.id];
	*g = perspectiveGradient(cv::Matx33d(H), cv::Point2d(b.x, b.y));
	return true;
}

// Where the saddle cannot be fitted (a white corner of a square narrower than
// the blur: defocus, or markers nearly as large as their squares) or its
// window does not fit short of the markers (small markers): the centre of
// point symmetry of the image out to the markers' first row of bits, started
// at `from`, within maxMoveFraction x the grid step of it. Refused where the
// image is not symmetric about it (a marker's edge, an edge of the board), has
// no contrast, or is symmetric along a line (a bar of white between a marker
// and a square).
bool CharucoDetector::symmetricCorner(const cv::Mat &grey, cv::Point2f from, const Start &s,
				      const std::vector<Start> &starts, double maxMoveFraction, cv::Point2f *out) const
{
	const double step = std::min(cv::norm(s.dirP), cv::norm(s.dirQ));
	const double reach = std::max(std::hypot(s.dirP.x, s.dirQ.x), std::hypot(s.dirP.y, s.dirQ.y));
	const double maxMove = maxMoveFraction * step;
	const double room = std::min({ static_cast<double>(from.x), static_cast<double>(from.y),
				       grey.cols - 1.0 - from.x, grey.rows - 1.0 - from.y }) - maxMove - 7.0;
	const double radius = std::min(symmetricRadius_ - kBitSparePx / step, room / reach);
	if (!(radius * step >= kMinSymmetricRadiusPx))
		return false;
	cv::Vec2d perspective;
	if (!localPerspective(starts, s, &perspective))
		return false;
	cv::Point2f p = from;
	PointSymmetry fit;
	const bool ok = fitPointSymmetry(grey, s.dirP, s.dirQ, perspective, radius, maxMove, &p, &fit);
	if (!ok || !(fit.asymmetry <= kMaxAsymmetry) || !(fit.conditioning >= kMinConditioning) ||
	    !(fit.contrast >= kMinContrast))
		return false;
	*out = p;
	return true;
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

// A corner refined again from where its neighbours put it (g), in a window
// that cannot reach the next saddle; kept when it lands within the grid's
// tolerance of the prediction.
bool CharucoDetector::refineFromGrid(const cv::Mat &grey, const Start &s, const std::vector<Start> &starts,
				     const GridPrediction &g, cv::Point2f *out) const
{
	if (!g.ok)
		return false;
	const cv::Point2f at(g.position);
	// The marker is at least this far from the prediction (the triangle inequality).
	const double clearance = s.clearance - std::max(std::abs(at.x - s.at.x), std::abs(at.y - s.at.y));
	const int half = std::min(markerHalfWindowAt(at, clearance, grey.size()),
				  static_cast<int>(std::floor(options_.recheckWindowFraction * g.spacing)));
	cv::Point2f p;
	const bool refined =
		(half >= kMarkerMinHalfWindow && refineMarkerCorner(grey, at, s.dirP, s.dirQ, half, options_.saddleFit, &p)) ||
		symmetricCorner(grey, at, s, starts, options_.recheckWindowFraction, &p);
	if (!refined || !(cv::norm(cv::Point2d(p) - g.position) <= options_.maxGridResidual * g.spacing))
		return false;
	*out = p;
	return true;
}

// The chessboard's integrity check over the corners found (the others absent
// from the grid): a corner off the grid, or moved far from its start, is
// refined again from where its neighbours put it; one still off, or that
// cannot be predicted, is dropped. A corner whose refinement failed from its
// start is tried again from the prediction too (a start carried by one
// marker's homography can be pixels off).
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
	std::vector<bool> keep(grid.size(), false);
	int dropped = 0;
	for (const Start &s : starts) {
		const int k = s.id;
		keep[k] = !absent[k] && !suspect[k];
		if (!keep[k]) {
			cv::Point2f p;
			keep[k] = refineFromGrid(grey, s, starts, pred[k], &p);
			if (keep[k])
				grid[k] = p;
		}
		dropped += !absent[k] && !keep[k];
	}
	out->ids.clear();
	out->corners.clear();
	out->dropped += dropped;
	for (size_t k = 0; k < grid.size(); ++k)
		if (keep[k]) {
			out->ids.push_back(static_cast<int>(k));
			out->corners.push_back(grid[k]);
		}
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

	CharucoMarkers kept;
	out.misplacedMarkers = misplacedMarkers(markers, &kept, &out.misreadMarkers);
	if (out.misplacedMarkers > 0) {
		out.failure = CharucoDetection::Failure::WrongLayout;
		return out;
	}
	const std::vector<Start> starts = interpolate(kept);
	refineCorners(grey, starts, &out);
	if (options_.refine)
		enforceGrid(grey, starts, &out);
	if (options_.refine && options_.saddleFit && options_.bentEdges)
		bendEdges(grey, starts, &out);

	finish(&out);
	return out;
}

bool CharucoDetector::enoughCorners(const std::vector<int> &ids) const
{
	return board_ && static_cast<int>(ids.size()) >= options_.minCorners &&
	       !cv::aruco::testCharucoCornersCollinear(board_, ids);
}

// The view judged as a whole: enough corners, not on one line.
void CharucoDetector::finish(CharucoDetection *out) const
{
	if (static_cast<int>(out->ids.size()) < options_.minCorners)
		out->failure = CharucoDetection::Failure::TooFewCorners;
	else if (cv::aruco::testCharucoCornersCollinear(board_, out->ids))
		out->failure = CharucoDetection::Failure::Collinear;
	else
		out->failure = CharucoDetection::Failure::None;
}

} // namespace calibd
