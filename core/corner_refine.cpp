#include "corner_refine.h"

#include <algorithm>
#include <array>
#include <cmath>

#include <Eigen/Dense>
#include <opencv2/imgproc.hpp>

namespace calibd {

namespace {

// Distance from each corner to its nearest neighbour along the grid.
std::vector<double> nearestNeighbourDistances(const std::vector<cv::Point2f> &c, int cols, int rows)
{
	std::vector<double> d(c.size(), 0.0);
	for (int q = 0; q < rows; ++q) {
		for (int p = 0; p < cols; ++p) {
			const int k = q * cols + p;
			double best = HUGE_VAL;
			auto consider = [&](int pp, int qq) {
				if (pp < 0 || qq < 0 || pp >= cols || qq >= rows)
					return;
				best = std::min(best, cv::norm(c[k] - c[qq * cols + pp]));
			};
			consider(p - 1, q);
			consider(p + 1, q);
			consider(p, q - 1);
			consider(p, q + 1);
			d[k] = best;
		}
	}
	return d;
}

// Grid directions at corner k: towards the next corner along the row (p) and
// along the column (q), central differences where both neighbours exist.
void gridDirections(const std::vector<cv::Point2f> &c, int cols, int rows, int k, cv::Point2d *dp, cv::Point2d *dq)
{
	const int p = k % cols, q = k / cols;
	const int pa = std::max(p - 1, 0), pb = std::min(p + 1, cols - 1);
	const int qa = std::max(q - 1, 0), qb = std::min(q + 1, rows - 1);
	*dp = cv::Point2d(c[q * cols + pb] - c[q * cols + pa]);
	*dq = cv::Point2d(c[qb * cols + p] - c[qa * cols + p]);
}

// Blur of the fit window (px): noise-free renders at 640x480 gave corner errors
// of 0.032 px RMS unblurred, 0.009 at 0.6-1.0.
constexpr double kPreBlurSigma = 0.8;
constexpr int kPreBlurReach = 2; // taps each side: 2.5 sigma

// The pixels of a fit window: offsets from its centre pixel and grey levels.
struct Patch {
	int cx = 0, cy = 0;
	std::vector<double> dx, dy, value;
	std::vector<double> rows; // the horizontal pass of the blur
	std::vector<int> xs;      // image columns of the window and its ring
};

// The prefilter's taps, normalized: exp(-t^2 / 2 sigma^2) for t = 0..reach.
std::array<double, kPreBlurReach + 1> preBlurTaps()
{
	std::array<double, kPreBlurReach + 1> k{};
	double sum = 0.0;
	for (int t = 0; t <= kPreBlurReach; ++t) {
		k[t] = std::exp(-0.5 * t * t / (kPreBlurSigma * kPreBlurSigma));
		sum += t ? 2.0 * k[t] : k[t];
	}
	for (double &v : k)
		v /= sum;
	return k;
}

bool extractPatch(const cv::Mat &grey, cv::Point2f at, int h, Patch *patch)
{
	static const std::array<double, kPreBlurReach + 1> kTaps = preBlurTaps();
	patch->cx = static_cast<int>(std::lround(at.x));
	patch->cy = static_cast<int>(std::lround(at.y));
	if (patch->cx - h < 0 || patch->cy - h < 0 || patch->cx + h >= grey.cols || patch->cy + h >= grey.rows)
		return false;
	// A light symmetric blur first (it moves no corner): the pixel-area step
	// of a sharp edge is a ramp the tanh profile fits poorly. Separable, in
	// double (no rounding to grey levels), the image's edge replicated.
	const int b = kPreBlurReach, n = 2 * h + 1;
	patch->xs.resize(static_cast<size_t>(n + 2 * b));
	for (int i = 0; i < n + 2 * b; ++i)
		patch->xs[i] = std::clamp(patch->cx - h - b + i, 0, grey.cols - 1);
	patch->rows.resize(static_cast<size_t>((n + 2 * b) * n));
	for (int j = 0; j < n + 2 * b; ++j) {
		const uint8_t *row = grey.ptr<uint8_t>(std::clamp(patch->cy - h - b + j, 0, grey.rows - 1));
		for (int i = 0; i < n; ++i) {
			const int *x = &patch->xs[static_cast<size_t>(i + b)];
			double v = kTaps[0] * row[x[0]];
			for (int t = 1; t <= b; ++t)
				v += kTaps[t] * (row[x[-t]] + row[x[t]]);
			patch->rows[static_cast<size_t>(j * n + i)] = v;
		}
	}
	patch->dx.clear();
	patch->dy.clear();
	patch->value.clear();
	for (int y = -h; y <= h; ++y)
		for (int x = -h; x <= h; ++x) {
			const double *col = &patch->rows[static_cast<size_t>((y + h + b) * n + x + h)];
			double v = kTaps[0] * col[0];
			for (int t = 1; t <= b; ++t)
				v += kTaps[t] * (col[-t * n] + col[t * n]);
			patch->dx.push_back(x);
			patch->dy.push_back(y);
			patch->value.push_back(v);
		}
	return true;
}

// The fit starts from cornerSubPix's corner, a few hundredths of a pixel off:
// a handful of steps reach 0.001 px.
constexpr int kMaxIterations = 3;
constexpr double kConvergedPx = 1e-3;

// The corner, the two edge directions, the blur and the shades. Each edge's
// bend (SaddleBends) is given, not fitted: two more free parameters in a
// 13x13 window double the corner's variance.
constexpr int kSaddleParams = 7;
using SaddleVec = Eigen::Matrix<double, kSaddleParams, 1>;
using SaddleMat = Eigen::Matrix<double, kSaddleParams, kSaddleParams>;
enum SaddleParam { Px = 0, Py, Theta1, Theta2, Blur, Mean, Amp };


// tanh by its [3/2] Pade approximant, clamped where it reaches +-1 (|x| = 3):
// odd like tanh, so the model stays point-symmetric about its corner, and
// several times cheaper; the blur parameter absorbs the difference in shape.
inline double fastTanh(double x)
{
	if (x >= 3.0)
		return 1.0;
	if (x <= -3.0)
		return -1.0;
	const double x2 = x * x;
	return x * (27.0 + x2) / (27.0 + 9.0 * x2);
}

// Sum of squared residuals of the saddle model with parameters x (corner
// relative to the patch centre), and optionally its normal equations.
double saddleCost(const Patch &patch, const SaddleBends &bend, const SaddleVec &x, SaddleMat *JtJ, SaddleVec *Jtr)
{
	const double s1 = std::sin(x[Theta1]), c1 = std::cos(x[Theta1]);
	const double s2 = std::sin(x[Theta2]), c2 = std::cos(x[Theta2]);
	const double inv = 1.0 / x[Blur];
	double cost = 0.0;
	if (JtJ) {
		JtJ->setZero();
		Jtr->setZero();
	}
	SaddleVec J;
	for (size_t i = 0; i < patch.value.size(); ++i) {
		const double ex = patch.dx[i] - x[Px], ey = patch.dy[i] - x[Py];
		// Across (l) and along (u) each edge; the edge is l + bend u^2 = 0.
		const double l1 = -s1 * ex + c1 * ey, l2 = -s2 * ex + c2 * ey;
		const double u1 = c1 * ex + s1 * ey, u2 = c2 * ex + s2 * ey;
		const double d1 = l1 + bend.edge1 * u1 * u1, d2 = l2 + bend.edge2 * u2 * u2;
		const double t1 = fastTanh(d1 * inv), t2 = fastTanh(d2 * inv);
		const double r = x[Mean] + x[Amp] * t1 * t2 - patch.value[i];
		cost += r * r;
		if (!JtJ)
			continue;
		const double g1 = x[Amp] * (1.0 - t1 * t1) * inv * t2; // df/dd1
		const double g2 = x[Amp] * t1 * (1.0 - t2 * t2) * inv; // df/dd2
		const double b1 = 2.0 * bend.edge1 * u1, b2 = 2.0 * bend.edge2 * u2;
		J[Px] = g1 * (s1 - b1 * c1) + g2 * (s2 - b2 * c2);
		J[Py] = g1 * (-c1 - b1 * s1) + g2 * (-c2 - b2 * s2);
		J[Theta1] = g1 * (-u1 + b1 * l1);
		J[Theta2] = g2 * (-u2 + b2 * l2);
		J[Blur] = -(g1 * d1 + g2 * d2) * inv;
		J[Mean] = 1.0;
		J[Amp] = t1 * t2;
		for (int a = 0; a < kSaddleParams; ++a) {
			for (int b = 0; b <= a; ++b)
				(*JtJ)(a, b) += J[a] * J[b];
			(*Jtr)[a] += J[a] * r;
		}
	}
	if (JtJ)
		*JtJ = JtJ->selfadjointView<Eigen::Lower>();
	return cost;
}

// Mean and amplitude by linear least squares for the other parameters of x.
bool fitShades(const Patch &patch, const SaddleBends &bend, SaddleVec *x)
{
	const double s1 = std::sin((*x)[Theta1]), c1 = std::cos((*x)[Theta1]);
	const double s2 = std::sin((*x)[Theta2]), c2 = std::cos((*x)[Theta2]);
	double n = 0, st = 0, stt = 0, sv = 0, stv = 0;
	for (size_t i = 0; i < patch.value.size(); ++i) {
		const double ex = patch.dx[i] - (*x)[Px], ey = patch.dy[i] - (*x)[Py];
		const double u1 = c1 * ex + s1 * ey, u2 = c2 * ex + s2 * ey;
		const double d1 = -s1 * ex + c1 * ey + bend.edge1 * u1 * u1;
		const double d2 = -s2 * ex + c2 * ey + bend.edge2 * u2 * u2;
		const double t = fastTanh(d1 / (*x)[Blur]) * fastTanh(d2 / (*x)[Blur]);
		n += 1;
		st += t;
		stt += t * t;
		sv += patch.value[i];
		stv += t * patch.value[i];
	}
	const double det = n * stt - st * st;
	if (!(std::abs(det) > 1e-9))
		return false;
	(*x)[Amp] = (n * stv - st * sv) / det;
	(*x)[Mean] = (sv - (*x)[Amp] * st) / n;
	return true;
}

// The corner's covariance (xx, xy, yy) from the normal equations at the
// optimum and the residuals' variance; zeros when they are singular.
cv::Vec3f positionCovariance(const SaddleMat &JtJ, double cost, int pixels)
{
	const Eigen::LDLT<SaddleMat> ldlt(JtJ);
	const SaddleMat inv = ldlt.solve(SaddleMat::Identity());
	const double s2 = cost / std::max(1, pixels - kSaddleParams);
	if (ldlt.info() != Eigen::Success || !inv.allFinite() || !(inv(Px, Px) > 0.0) || !(inv(Py, Py) > 0.0))
		return {};
	return cv::Vec3f(static_cast<float>(s2 * inv(Px, Px)), static_cast<float>(s2 * inv(Px, Py)),
			 static_cast<float>(s2 * inv(Py, Py)));
}

} // namespace

double gridLineBend(const std::vector<cv::Point2f> &c, int cols, int rows, int k, bool alongRow, cv::Point2d dir,
		    const std::vector<bool> *absent, int oneSided)
{
	const int n = alongRow ? cols : rows;
	const int at = alongRow ? k % cols : k / cols;
	auto index = [&](int i) { return alongRow ? (k / cols) * cols + i : i * cols + k % cols; };
	auto present = [&](int i) { return i >= 0 && i < n && !(absent && (*absent)[index(i)]); };
	if (!(cv::norm(dir) > 0.0))
		return 0.0;
	// One neighbour each side, else `oneSided` on one side (the board's edge,
	// a gap), the curve then of as many degrees.
	std::vector<int> on;
	if (present(at - 1) && present(at + 1))
		on = { at - 1, at + 1 };
	else
		for (const int side : { 1, -1 }) {
			if (!present(at + side) || !present(at + 2 * side))
				continue;
			on = { at + side, at + 2 * side };
			for (int j = 3; j <= std::min(oneSided, 4) && present(at + j * side); ++j)
				on.push_back(at + j * side);
			break;
		}
	if (on.empty())
		return 0.0;
	const cv::Point2d t = dir / cv::norm(dir), nrm(-t.y, t.x), o(c[index(at)]);
	// l = g u + q u^2 (+ r u^3 + s u^4) through the corner and its neighbours.
	const int m = static_cast<int>(on.size());
	Eigen::Matrix4d A = Eigen::Matrix4d::Identity();
	Eigen::Vector4d b = Eigen::Vector4d::Zero();
	double scale = 0.0;
	for (int i = 0; i < m; ++i) {
		const cv::Point2d e = cv::Point2d(c[index(on[i])]) - o;
		scale = std::max(scale, std::abs(t.dot(e)));
	}
	if (!(scale > 1e-3))
		return 0.0;
	// In units of the farthest neighbour's distance, so the system is well scaled.
	for (int i = 0; i < m; ++i) {
		const cv::Point2d e = (cv::Point2d(c[index(on[i])]) - o) / scale;
		const double u = t.dot(e);
		A(i, 0) = u;
		A(i, 1) = u * u;
		A(i, 2) = m >= 3 ? u * u * u : 0.0;
		A(i, 3) = m >= 4 ? u * u * u * u : 0.0;
		b[i] = nrm.dot(e);
	}
	const Eigen::FullPivLU<Eigen::MatrixXd> lu(A.topLeftCorner(m, m));
	if (!lu.isInvertible() || std::abs(lu.determinant()) < 1e-6)
		return 0.0;
	const Eigen::VectorXd coef = lu.solve(b.head(m));
	const double q = coef[1] / scale;
	// A bend this strong (radius of curvature under 10 px) is noise or a jump.
	return std::abs(q) < 0.05 ? -q : 0.0;
}

bool fitSaddle(const cv::Mat &grey, int halfWindow, cv::Point2d dirP, cv::Point2d dirQ, cv::Point2f *corner,
	       const SaddleBends &bend, SaddleFit *fit)
{
	thread_local Patch patch; // its buffers are reused from corner to corner
	if (halfWindow < 2 || !extractPatch(grey, *corner, halfWindow, &patch))
		return false;
	SaddleVec x;
	x[Px] = corner->x - patch.cx;
	x[Py] = corner->y - patch.cy;
	x[Theta1] = std::atan2(dirP.y, dirP.x);
	x[Theta2] = std::atan2(dirQ.y, dirQ.x);
	x[Blur] = 1.0;
	if (!fitShades(patch, bend, &x))
		return false;

	SaddleMat JtJ;
	SaddleVec Jtr;
	double cost = saddleCost(patch, bend, x, &JtJ, &Jtr);
	const double initialCost = cost;
	double lambda = 1e-3;
	bool converged = false;
	for (int it = 0; it < kMaxIterations && !converged; ++it) {
		SaddleMat A = JtJ;
		A.diagonal() *= 1.0 + lambda;
		const SaddleVec step = A.ldlt().solve(-Jtr);
		if (!step.allFinite())
			return false;
		SaddleVec trial = x + step;
		trial[Blur] = std::clamp(trial[Blur], 0.2, static_cast<double>(halfWindow));
		// The last step's normal equations serve only the covariance: without
		// `fit` its cost alone.
		const bool normal = fit || it + 1 < kMaxIterations;
		SaddleMat JtJ2;
		SaddleVec Jtr2;
		const double c2 = saddleCost(patch, bend, trial, normal ? &JtJ2 : nullptr, normal ? &Jtr2 : nullptr);
		if (c2 <= cost) {
			converged = std::hypot(step[Px], step[Py]) < kConvergedPx;
			x = trial;
			cost = c2;
			if (normal) {
				JtJ = JtJ2;
				Jtr = Jtr2;
			}
			lambda = std::max(lambda * 0.1, 1e-9);
		} else {
			lambda *= 10.0;
			converged = lambda > 1e6;
		}
	}
	// The model must describe an X junction inside the window: two distinct
	// edges, contrast, a blur narrower than the window.
	const double crossing = std::abs(std::sin(x[Theta1] - x[Theta2]));
	if (cost > initialCost || crossing < 0.2 || std::abs(x[Amp]) < 4.0 || x[Blur] >= 0.75 * halfWindow ||
	    std::hypot(x[Px] - (corner->x - patch.cx), x[Py] - (corner->y - patch.cy)) > 0.5 * halfWindow)
		return false;
	*corner = cv::Point2f(static_cast<float>(patch.cx + x[Px]), static_cast<float>(patch.cy + x[Py]));
	if (fit)
		fit->covariance = positionCovariance(JtJ, cost, static_cast<int>(patch.value.size()));
	return true;
}

std::vector<int> fitHalfWindows(const std::vector<cv::Point2f> &corners, int cols, int rows, cv::Size image,
				const CornerRefineOptions &options)
{
	const std::vector<double> nn = nearestNeighbourDistances(corners, cols, rows);
	std::vector<int> w(corners.size(), 0);
	for (size_t k = 0; k < corners.size(); ++k) {
		int hw = std::clamp(static_cast<int>(std::floor(options.halfWindowFraction * nn[k])),
				    options.minHalfWindow, options.maxHalfWindow);
		// cornerSubPix reads one pixel beyond the window (its gradients), and
		// the corner may move by a pixel while it converges.
		const double room = std::min({ static_cast<double>(corners[k].x), static_cast<double>(corners[k].y),
					       image.width - 1.0 - corners[k].x, image.height - 1.0 - corners[k].y }) -
				    2.0;
		if (!(room >= 0.0))
			continue;
		hw = std::min(hw, static_cast<int>(std::floor(room)));
		w[k] = hw >= options.minHalfWindow ? hw : 0;
	}
	return w;
}

namespace {

// The saddle fit of the corners marked in `which` (all when empty), from
// *corners, their grid directions and edge bends from `grid`; a result farther
// than its half-window from `start` is not taken.
void fitSaddles(const cv::Mat &grey, int cols, int rows, const std::vector<int> &halfWindows,
		const CornerRefineOptions &options, const std::vector<cv::Point2f> &grid,
		const std::vector<cv::Point2f> &start, const std::vector<bool> &which, int oneSided,
		std::vector<cv::Point2f> *corners, std::vector<cv::Vec3f> *covariance = nullptr)
{
	auto &c = *corners;
	for (size_t k = 0; k < c.size(); ++k) {
		if ((!which.empty() && !which[k]) || halfWindows[k] < 2)
			continue;
		cv::Point2d dp, dq;
		gridDirections(grid, cols, rows, static_cast<int>(k), &dp, &dq);
		SaddleBends bend;
		if (options.bentEdges) {
			bend.edge1 = gridLineBend(grid, cols, rows, static_cast<int>(k), true, dp, nullptr, oneSided);
			bend.edge2 = gridLineBend(grid, cols, rows, static_cast<int>(k), false, dq, nullptr, oneSided);
		}
		cv::Point2f p = c[k];
		const int h = std::min(halfWindows[k], options.saddleMaxHalfWindow);
		SaddleFit fit;
		const bool ok = fitSaddle(grey, h, dp, dq, &p, bend, covariance ? &fit : nullptr);
		if (ok && cv::norm(p - start[k]) <= halfWindows[k]) {
			c[k] = p;
			if (covariance)
				(*covariance)[k] = fit.covariance;
		}
	}
}

} // namespace

void refineCorners(const cv::Mat &grey, int cols, int rows, const std::vector<int> &halfWindows,
		   const CornerRefineOptions &options, std::vector<cv::Point2f> *corners, const std::vector<bool> &which)
{
	auto &c = *corners;
	const std::vector<cv::Point2f> start = c;
	const cv::TermCriteria criteria(cv::TermCriteria::EPS | cv::TermCriteria::COUNT, 30, 0.001);
	const int maxHw = *std::max_element(halfWindows.begin(), halfWindows.end());
	std::vector<cv::Point2f> pts;
	std::vector<size_t> idx;
	for (int hw = 1; hw <= maxHw; ++hw) {
		pts.clear();
		idx.clear();
		for (size_t k = 0; k < c.size(); ++k)
			if ((which.empty() || which[k]) && halfWindows[k] == hw) {
				pts.push_back(c[k]);
				idx.push_back(k);
			}
		if (pts.empty())
			continue;
		cv::cornerSubPix(grey, pts, cv::Size(hw, hw), cv::Size(-1, -1), criteria);
		for (size_t i = 0; i < idx.size(); ++i)
			if (std::isfinite(pts[i].x) && std::isfinite(pts[i].y) && cv::norm(pts[i] - start[idx[i]]) <= hw)
				c[idx[i]] = pts[i];
	}
	if (!options.saddleFit)
		return;
	// The grid directions from the estimates (cornerSubPix results), taken
	// before any corner moves again.
	const std::vector<cv::Point2f> afterSubPix = c;
	fitSaddles(grey, cols, rows, halfWindows, options, afterSubPix, start, which, 2, corners);
}

std::vector<bool> refitSaddles(const cv::Mat &grey, int cols, int rows, const std::vector<int> &halfWindows,
				const CornerRefineOptions &options, std::vector<cv::Point2f> *corners,
				const std::vector<cv::Point2f> *fallback, std::vector<cv::Vec3f> *covariance)
{
	std::vector<bool> fitted(corners->size(), false);
	if (covariance)
		covariance->assign(corners->size(), cv::Vec3f());
	if (!options.saddleFit || !options.bentEdges)
		return fitted;
	const std::vector<cv::Point2f> checked = *corners;
	fitSaddles(grey, cols, rows, halfWindows, options, checked, checked, {}, 4, corners, covariance);
	std::vector<bool> failed(corners->size(), false);
	bool any = false;
	for (size_t k = 0; k < corners->size(); ++k) {
		fitted[k] = (*corners)[k] != checked[k];
		any |= failed[k] = !fitted[k] && halfWindows[k] >= 2 && fallback;
	}
	if (!any)
		return fitted;
	// A corner whose fit fails where it is starts again from the fallback,
	// the rest of the grid as checked.
	std::vector<cv::Point2f> retry = *corners;
	for (size_t k = 0; k < retry.size(); ++k)
		if (failed[k])
			retry[k] = (*fallback)[k];
	fitSaddles(grey, cols, rows, halfWindows, options, checked, *fallback, failed, 4, &retry, covariance);
	for (size_t k = 0; k < retry.size(); ++k)
		if (failed[k] && retry[k] != (*fallback)[k]) {
			(*corners)[k] = retry[k];
			fitted[k] = true;
		}
	return fitted;
}

} // namespace calibd
