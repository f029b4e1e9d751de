#include "point_symmetry.h"

#include <algorithm>
#include <cmath>
#include <vector>

#include <opencv2/imgproc.hpp>

namespace calibd {

namespace {

constexpr int kMaxIterations = 20;
constexpr double kConvergedPx = 0.005;
constexpr int kMaxHalvings = 6;
constexpr double kPrefilterSigma = 1.0; // px

// One of each pair of offsets (d and -d) on the pixel grid inside the region,
// and how far the region reaches from its centre (px, along x and y).
std::vector<cv::Point2d> halfOffsets(cv::Point2d dirP, cv::Point2d dirQ, double radius, cv::Point2d *extent)
{
	std::vector<cv::Point2d> out;
	const double det = dirP.x * dirQ.y - dirQ.x * dirP.y;
	if (!(std::abs(det) > 1e-9) || !(radius > 0.0))
		return out;
	*extent = { radius * std::hypot(dirP.x, dirQ.x), radius * std::hypot(dirP.y, dirQ.y) };
	const int ex = static_cast<int>(extent->x), ey = static_cast<int>(extent->y);
	for (int dy = 0; dy <= ey; ++dy)
		for (int dx = -ex; dx <= ex; ++dx) {
			if (dy == 0 && dx <= 0)
				continue;
			// Board units of the offset: [dirP dirQ]^-1 d.
			const double u = (dirQ.y * dx - dirQ.x * dy) / det, v = (dirP.x * dy - dirP.y * dx) / det;
			if (u * u + v * v <= radius * radius)
				out.emplace_back(dx, dy);
		}
	return out;
}

// The image offsets of each pair: H(b + x) - H(b) and H(b - x) - H(b) for the
// board offset x with J x = d (see fitPointSymmetry), and how much farther
// than d they reach at most.
struct Pairs {
	std::vector<cv::Point2d> plus, minus;
	double stretch = 1.0;
};

Pairs pairOffsets(const std::vector<cv::Point2d> &half, cv::Vec2d g)
{
	Pairs p;
	for (const cv::Point2d &d : half) {
		const double gd = g[0] * d.x + g[1] * d.y;
		// Beyond a third of the way to the horizon the pair is not sampled.
		if (!(std::abs(gd) < 0.33))
			continue;
		p.plus.push_back(d * (1.0 / (1.0 + gd)));
		p.minus.push_back(-d * (1.0 / (1.0 - gd)));
		p.stretch = std::max(p.stretch, 1.0 / (1.0 - std::abs(gd)));
	}
	return p;
}

// Bilinear samples of a float patch and its gradient, interleaved (value, gx,
// gy of a pixel side by side: one address for the three).
struct Patch {
	cv::Mat vg; // CV_32FC3
	cv::Point2d origin; // image position of the patch's pixel (0, 0)

	bool sample(cv::Point2d p, double *v, cv::Vec2d *g) const
	{
		const double x = p.x - origin.x, y = p.y - origin.y;
		const int x0 = static_cast<int>(std::floor(x)), y0 = static_cast<int>(std::floor(y));
		if (x0 < 1 || y0 < 1 || x0 >= vg.cols - 2 || y0 >= vg.rows - 2)
			return false;
		const double fx = x - x0, fy = y - y0;
		const float *r0 = vg.ptr<float>(y0) + 3 * x0, *r1 = vg.ptr<float>(y0 + 1) + 3 * x0;
		auto bilinear = [&](int c) {
			return (1.0 - fy) * ((1.0 - fx) * r0[c] + fx * r0[c + 3]) + fy * ((1.0 - fx) * r1[c] + fx * r1[c + 3]);
		};
		*v = bilinear(0);
		*g = { bilinear(1), bilinear(2) };
		return true;
	}
};

struct Evaluation {
	bool ok = false;
	double cost = 0.0, sum = 0.0, sumSq = 0.0;
	cv::Matx22d JtJ = cv::Matx22d::zeros();
	cv::Vec2d Jtr = cv::Vec2d::all(0.0);
};

// The residuals I(c + plus) - I(c + minus), their cost and normal equations at c.
Evaluation evaluate(const Patch &patch, cv::Point2d c, const Pairs &pairs)
{
	Evaluation e;
	for (size_t i = 0; i < pairs.plus.size(); ++i) {
		double a, b;
		cv::Vec2d ga, gb;
		if (!patch.sample(c + pairs.plus[i], &a, &ga) || !patch.sample(c + pairs.minus[i], &b, &gb))
			return e;
		const double r = a - b;
		const cv::Vec2d J = ga - gb;
		e.cost += r * r;
		e.sum += a + b;
		e.sumSq += a * a + b * b;
		e.JtJ += J * J.t();
		e.Jtr += J * r;
	}
	e.ok = !pairs.plus.empty();
	return e;
}

void describe(const Evaluation &e, size_t pairs, PointSymmetry *fit)
{
	const double n = 2.0 * static_cast<double>(pairs);
	const double spread = e.sumSq - e.sum * e.sum / n;
	fit->samples = static_cast<int>(n);
	fit->contrast = std::sqrt(std::max(0.0, spread / n));
	fit->asymmetry = spread > 0.0 ? e.cost / spread : 2.0;
	const double a = e.JtJ(0, 0), b = e.JtJ(0, 1), d = e.JtJ(1, 1);
	const double mid = 0.5 * (a + d), half = std::sqrt(0.25 * (a - d) * (a - d) + b * b);
	fit->conditioning = mid + half > 0.0 ? (mid - half) / (mid + half) : 0.0;
}

} // namespace

bool fitPointSymmetry(const cv::Mat &grey, cv::Point2d dirP, cv::Point2d dirQ, cv::Vec2d perspective,
		      double radius, double maxMovePx, cv::Point2f *at, PointSymmetry *fit)
{
	*fit = {};
	cv::Point2d extent;
	const Pairs offsets = pairOffsets(halfOffsets(dirP, dirQ, radius, &extent), perspective);
	if (offsets.plus.empty() || grey.type() != CV_8UC1 || !(maxMovePx >= 0.0))
		return false;
	// The patch holds every sample the fit may take, and the prefilter's ring.
	const int mx = static_cast<int>(std::ceil(offsets.stretch * extent.x + maxMovePx)) + 6;
	const int my = static_cast<int>(std::ceil(offsets.stretch * extent.y + maxMovePx)) + 6;
	const cv::Point2d start(*at);
	const cv::Rect rect(static_cast<int>(std::floor(start.x)) - mx, static_cast<int>(std::floor(start.y)) - my,
			    2 * mx + 2, 2 * my + 2);
	if (!std::isfinite(start.x) || !std::isfinite(start.y) || (rect & cv::Rect(0, 0, grey.cols, grey.rows)) != rect)
		return false;
	// Point reflection commutes with an isotropic blur: the centre stays, and
	// the bilinear samples of a smooth image no longer pull it towards the
	// pixel grid (on the rendered ChArUco session the corners only symmetry
	// finds went from 0.026 to 0.019 px RMS against the truth; the saddle's
	// on the same frames, 0.018).
	cv::Mat value, gx, gy;
	grey(rect).convertTo(value, CV_32F);
	cv::GaussianBlur(value, value, cv::Size(0, 0), kPrefilterSigma);
	cv::Sobel(value, gx, CV_32F, 1, 0, 3, 0.125);
	cv::Sobel(value, gy, CV_32F, 0, 1, 3, 0.125);
	Patch patch;
	const cv::Mat planes[] = { value, gx, gy };
	cv::merge(planes, 3, patch.vg);
	patch.origin = { static_cast<double>(rect.x), static_cast<double>(rect.y) };

	cv::Point2d c = start;
	Evaluation e = evaluate(patch, c, offsets);
	bool converged = false;
	for (int it = 0; it < kMaxIterations && e.ok && !converged; ++it) {
		const double det = e.JtJ(0, 0) * e.JtJ(1, 1) - e.JtJ(0, 1) * e.JtJ(1, 0);
		if (!(det > 0.0))
			break;
		cv::Vec2d step((e.JtJ(0, 1) * e.Jtr[1] - e.JtJ(1, 1) * e.Jtr[0]) / det,
			       (e.JtJ(1, 0) * e.Jtr[0] - e.JtJ(0, 0) * e.Jtr[1]) / det);
		// At most a pixel at a time: the residuals are linear in c over about that.
		const double len = std::hypot(step[0], step[1]);
		if (len > 1.0)
			step *= 1.0 / len;
		bool better = false;
		for (int h = 0; h < kMaxHalvings && !better; ++h, step *= 0.5) {
			const cv::Point2d trial = c + cv::Point2d(step[0], step[1]);
			const Evaluation t = evaluate(patch, trial, offsets);
			if (t.ok && t.cost <= e.cost) {
				converged = std::hypot(step[0], step[1]) < kConvergedPx;
				c = trial;
				e = t;
				better = true;
			}
		}
		// No step downhill: at the minimum to within the last step tried.
		converged = converged || !better;
	}
	if (!e.ok)
		return false;
	describe(e, offsets.plus.size(), fit);
	if (!converged || !(cv::norm(c - start) <= maxMovePx))
		return false;
	*at = cv::Point2f(c);
	return true;
}

cv::Vec2d perspectiveGradient(const cv::Matx33d &H, cv::Point2d b)
{
	// H(b + x) = (M (b + x) + t) / (w.(b + x) + h22): with s0 = w.b + h22 and
	// c = H(b), H(b + x) - c = (M - c w^T) x / (s0 + w.x), so J = (M - c w^T) / s0
	// and g = J^-T w / s0.
	const cv::Vec2d w(H(2, 0), H(2, 1));
	const double s0 = w[0] * b.x + w[1] * b.y + H(2, 2);
	if (!(std::abs(s0) > 1e-12))
		return {};
	const cv::Vec2d c((H(0, 0) * b.x + H(0, 1) * b.y + H(0, 2)) / s0, (H(1, 0) * b.x + H(1, 1) * b.y + H(1, 2)) / s0);
	const cv::Matx22d J((H(0, 0) - c[0] * w[0]) / s0, (H(0, 1) - c[0] * w[1]) / s0, (H(1, 0) - c[1] * w[0]) / s0,
			    (H(1, 1) - c[1] * w[1]) / s0);
	const double det = cv::determinant(J);
	if (!(std::abs(det) > 1e-12))
		return {};
	return J.inv().t() * (w * (1.0 / s0));
}

} // namespace calibd
