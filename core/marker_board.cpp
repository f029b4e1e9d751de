#include "marker_board.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "corner_refine.h"

namespace calibd {

namespace {

// Corners are refined only where the window fits with this many pixels to spare.
constexpr int kEdgeSpare = 1;
constexpr int kMaxHalfWindow = 11;
// cornerSubPix reads a pixel beyond its window, and the window moves with the
// corner as it converges: the window stays this far (px) short of the nearest
// marker.
constexpr double kMarkerSparePx = 2.0;

// The affine map that best takes the board points `obj` to the image points
// `img` (least squares).
cv::Matx23d affineFit(const std::vector<cv::Point2f> &obj, const std::vector<cv::Point2f> &img)
{
	cv::Mat A(static_cast<int>(obj.size()), 3, CV_64F), B(static_cast<int>(obj.size()), 2, CV_64F), X;
	for (int i = 0; i < A.rows; ++i) {
		A.at<double>(i, 0) = obj[i].x;
		A.at<double>(i, 1) = obj[i].y;
		A.at<double>(i, 2) = 1.0;
		B.at<double>(i, 0) = img[i].x;
		B.at<double>(i, 1) = img[i].y;
	}
	cv::solve(A, B, X, cv::DECOMP_SVD);
	return { X.at<double>(0, 0), X.at<double>(1, 0), X.at<double>(2, 0),
		 X.at<double>(0, 1), X.at<double>(1, 1), X.at<double>(2, 1) };
}

double markerSide(const std::vector<cv::Point2f> &m)
{
	return 0.25 * (cv::norm(m[0] - m[1]) + cv::norm(m[1] - m[2]) + cv::norm(m[2] - m[3]) + cv::norm(m[3] - m[0]));
}

cv::Point2f centre(const std::vector<cv::Point2f> &m)
{
	return (m[0] + m[1] + m[2] + m[3]) * 0.25f;
}

} // namespace

cv::Point2d projectThrough(const cv::Matx33d &H, const cv::Point3f &b)
{
	const cv::Vec3d q = H * cv::Vec3d(b.x, b.y, 1.0);
	return { q[0] / q[2], q[1] / q[2] };
}

double chebyshevToSegment(cv::Point2d p, cv::Point2d a, cv::Point2d b)
{
	// The offset e + v t (t in [0, 1]) from p: max(|x|, |y|) of it is convex
	// and piecewise linear in t, so its least value is at an end or a kink,
	// where x or y is 0 or |x| = |y|.
	const cv::Point2d e = a - p, v = b - a;
	auto f = [&](double t) { return std::max(std::abs(e.x + v.x * t), std::abs(e.y + v.y * t)); };
	double best = std::min(f(0.0), f(1.0));
	auto consider = [&](double num, double den) {
		if (den != 0.0 && std::isfinite(num / den))
			best = std::min(best, f(std::clamp(num / den, 0.0, 1.0)));
	};
	consider(-e.x, v.x);
	consider(-e.y, v.y);
	consider(e.y - e.x, v.x - v.y);
	consider(-(e.x + e.y), v.x + v.y);
	return best;
}

double chebyshevToOutline(cv::Point2d p, const std::vector<cv::Point2f> &q)
{
	double d = std::numeric_limits<double>::infinity();
	for (size_t i = 0; i < q.size(); ++i)
		d = std::min(d, chebyshevToSegment(p, q[i], q[(i + 1) % q.size()]));
	return d;
}

double chebyshevToMarker(cv::Point2d p, const std::vector<cv::Point2f> &m)
{
	if (cv::pointPolygonTest(m, cv::Point2f(p), false) >= 0.0)
		return 0.0;
	return chebyshevToOutline(p, m);
}

namespace {

// Each pair of neighbours on the board (a < b), and whether they agree in the image
// (each one's affine map puts the other's centre within half the pitch).
struct NeighbourPair {
	size_t a, b;
	bool agree;
};

std::vector<NeighbourPair> neighbourPairs(const std::vector<std::vector<cv::Point2f>> &board,
					  const std::vector<std::vector<cv::Point2f>> &image, double pitch,
					  double markerSize)
{
	std::vector<cv::Matx23d> A;
	for (size_t a = 0; a < board.size(); ++a)
		A.push_back(affineFit(board[a], image[a]));
	auto predicts = [&](size_t a, size_t b) {
		const double tol = 0.5 * pitch / markerSize * markerSide(image[a]);
		const cv::Point2f cb = centre(board[b]);
		const cv::Point2d predicted(A[a] * cv::Vec3d(cb.x, cb.y, 1.0));
		return cv::norm(predicted - cv::Point2d(centre(image[b]))) <= tol;
	};
	std::vector<NeighbourPair> pairs;
	for (size_t a = 0; a < board.size(); ++a)
		for (size_t b = a + 1; b < board.size(); ++b)
			if (cv::norm(centre(board[b]) - centre(board[a])) <= 1.5 * pitch)
				pairs.push_back({ a, b, predicts(a, b) && predicts(b, a) });
	return pairs;
}

} // namespace

std::vector<int> misreadMarkers(const std::vector<std::vector<cv::Point2f>> &board,
				const std::vector<std::vector<cv::Point2f>> &image, double pitch, double markerSize,
				bool *resolved)
{
	const std::vector<NeighbourPair> pairs = neighbourPairs(board, image, pitch, markerSize);
	std::vector<char> out(board.size(), 0);
	std::vector<int> agree(board.size(), 0), disagree(board.size(), 0);
	for (const NeighbourPair &p : pairs)
		for (size_t m : { p.a, p.b })
			(p.agree ? agree : disagree)[m]++;
	const std::vector<int> disagreedAtFirst = disagree;
	for (;;) {
		// The most disagreeing, and of those the least supported.
		int worst = -1;
		for (size_t m = 0; m < board.size(); ++m) {
			if (out[m] || disagree[m] <= agree[m])
				continue;
			const auto w = size_t(worst);
			if (worst < 0 || disagree[m] > disagree[w] || (disagree[m] == disagree[w] && agree[m] < agree[w]))
				worst = static_cast<int>(m);
		}
		if (worst < 0)
			break;
		out[size_t(worst)] = 1;
		for (const NeighbourPair &p : pairs)
			if (p.a == size_t(worst) || p.b == size_t(worst))
				(p.agree ? agree : disagree)[p.a == size_t(worst) ? p.b : p.a]--;
	}
	// A marker that disagreed with one left out and agrees with none is as
	// likely the misread one: it is left out too.
	for (size_t m = 0; m < board.size(); ++m)
		if (disagreedAtFirst[m] > 0 && agree[m] == 0)
			out[m] = 1;
	*resolved = std::all_of(pairs.begin(), pairs.end(),
				[&](const NeighbourPair &p) { return p.agree || out[p.a] || out[p.b]; });
	std::vector<int> indices;
	for (size_t m = 0; m < out.size(); ++m)
		if (out[m])
			indices.push_back(static_cast<int>(m));
	return indices;
}

int misplacedMarkers(const std::vector<std::vector<cv::Point2f>> &board,
		     const std::vector<std::vector<cv::Point2f>> &image, double pitch, double markerSize)
{
	std::vector<int> misplaced(board.size(), 0);
	for (size_t a = 0; a < board.size(); ++a) {
		const cv::Matx23d A = affineFit(board[a], image[a]);
		const cv::Point2f ca = centre(board[a]);
		const double tol = 0.5 * pitch / markerSize * markerSide(image[a]);
		for (size_t b = 0; b < board.size(); ++b) {
			const cv::Point2f cb = centre(board[b]);
			if (b == a || cv::norm(cb - ca) > 1.5 * pitch)
				continue;
			const cv::Point2d predicted(A * cv::Vec3d(cb.x, cb.y, 1.0));
			if (!(cv::norm(predicted - cv::Point2d(centre(image[b]))) <= tol))
				misplaced[a] = misplaced[b] = 1;
		}
	}
	return std::accumulate(misplaced.begin(), misplaced.end(), 0);
}

int markerHalfWindowAt(cv::Point2f at, double clearance, cv::Size image)
{
	int half = std::min(kMaxHalfWindow, static_cast<int>(std::floor(clearance - kMarkerSparePx)));
	const double room = std::min({ static_cast<double>(at.x), static_cast<double>(at.y), image.width - 1.0 - at.x,
				       image.height - 1.0 - at.y }) - kEdgeSpare;
	half = std::min(half, static_cast<int>(std::floor(room)));
	return half >= kMarkerMinHalfWindow ? half : 0;
}

bool refineMarkerCorner(const cv::Mat &grey, cv::Point2f start, cv::Point2d dirP, cv::Point2d dirQ, int halfWindow,
			bool saddleFit, cv::Point2f *out, double bendP, double bendQ)
{
	std::vector<cv::Point2f> pts{ start };
	cv::cornerSubPix(grey, pts, cv::Size(halfWindow, halfWindow), cv::Size(-1, -1),
			 cv::TermCriteria(cv::TermCriteria::EPS | cv::TermCriteria::COUNT, 40, 0.001));
	// cornerSubPix leaves a point where it finds no corner (its system singular).
	const double moved = cv::norm(pts[0] - start);
	if (!(moved > 0.0 && moved <= halfWindow))
		return false;
	cv::Point2f p = pts[0];
	if (saddleFit) {
		// The saddle must be found where cornerSubPix put the corner.
		SaddleBends bend;
		bend.edge1 = bendP;
		bend.edge2 = bendQ;
		if (!fitSaddle(grey, std::min(halfWindow, CornerRefineOptions{}.saddleMaxHalfWindow), dirP, dirQ, &p, bend) ||
		    !(cv::norm(p - start) <= halfWindow))
			return false;
	}
	*out = p;
	return true;
}

} // namespace calibd
