#include "renderer.h"

#include <algorithm>
#include <cmath>
#include <random>

#include <opencv2/aruco/dictionary.hpp>
#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

namespace calibd {

namespace {

constexpr double kPi = 3.14159265358979323846;

cv::Matx33d rotation(const cv::Vec3d &rvec)
{
	cv::Matx33d R;
	cv::Rodrigues(rvec, R);
	return R;
}

cv::Point3d toCamera(const RtCamBoard &pose, const cv::Matx33d &R, const cv::Point3d &C)
{
	const cv::Vec3d p = R * cv::Vec3d(C.x, C.y, C.z) + pose.tvec;
	return { p[0], p[1], p[2] };
}

// The four outer corners of the board including its margin, board coordinates.
std::vector<cv::Point3d> outline(const PatternSpec &pattern, double marginSquares)
{
	const double a = pattern.squareSize;
	const double m = a * (1.0 + marginSquares);
	const double x0 = -m, y0 = -m;
	const double x1 = (pattern.cols - 1) * a + m, y1 = (pattern.rows - 1) * a + m;
	return { { x0, y0, 0 }, { x1, y0, 0 }, { x1, y1, 0 }, { x0, y1, 0 } };
}

} // namespace

Renderer::Renderer(const CameraModel &camera, RenderOptions options)
	: camera_(camera), options_(options)
{
	allocateRays(camera_.imageSize);

	// Pixel (i, j) covers [i - 0.5, i + 0.5] x [j - 0.5, j + 0.5]; grid point
	// (gi, gj) is the pixel corner (gi - 0.5, gj - 0.5).
	cv::parallel_for_(cv::Range(0, gridH_), [&](const cv::Range &range) {
		for (int gj = range.start; gj < range.end; ++gj) {
			for (int gi = 0; gi < gridW_; ++gi) {
				const size_t k = static_cast<size_t>(gj) * gridW_ + gi;
				cv::Point2d xy;
				if (camera_.undistort({ gi - 0.5, gj - 0.5 }, &xy)) {
					rays_[3 * k] = xy.x;
					rays_[3 * k + 1] = xy.y;
					rays_[3 * k + 2] = 1.0;
					rayOk_[k] = 1;
				}
			}
		}
	});
}

Renderer::Renderer(const LensModel &lens, RenderOptions options)
	: lens_(lens), options_(options)
{
	camera_.imageSize = lens.imageSize;
	allocateRays(lens.imageSize);
	const double rValid = lens.validRadius();
	cv::parallel_for_(cv::Range(0, gridH_), [&](const cv::Range &range) {
		for (int gj = range.start; gj < range.end; ++gj) {
			for (int gi = 0; gi < gridW_; ++gi) {
				const size_t k = static_cast<size_t>(gj) * gridW_ + gi;
				cv::Vec3d ray;
				if (lens.unproject({ gi - 0.5, gj - 0.5 }, &ray, rValid)) {
					// The OpenCV models see only z > 0: their rays as (x, y, 1),
					// interpolated as the 5-coefficient path does.
					if (!lensSeesBehind(lens.kind))
						ray /= ray[2];
					for (int c = 0; c < 3; ++c)
						rays_[3 * k + c] = ray[c];
					rayOk_[k] = 1;
				}
			}
		}
	});
}

void Renderer::allocateRays(cv::Size imageSize)
{
	options_.supersample = std::clamp(options_.supersample, 1, 16);
	options_.motionSteps = std::clamp(options_.motionSteps, 1, 256);
	gridW_ = imageSize.width + 1;
	gridH_ = imageSize.height + 1;
	rays_.assign(3 * static_cast<size_t>(gridW_) * gridH_, 0.0);
	rayOk_.assign(static_cast<size_t>(gridW_) * gridH_, 0);
}

std::optional<BoardImage> Renderer::texture(const PatternSpec &pattern) const
{
	if (!pattern.isAprilgrid())
		return std::nullopt;
	// Drawn as printed, with the quiet zone asked for; 24 px a tag bit.
	const int bitPx = 24;
	const double bit = pattern.tagSize / (cv::aruco::getPredefinedDictionary(pattern.dictionaryId)->markerSize +
					      2 * PatternSpec::kAprilgridBorderBits);
	return drawBoard(pattern, bitPx, options_.marginSquares * pattern.squareSize / bit);
}

RenderedView Renderer::render(const PatternSpec &pattern, const RtCamBoard &pose, uint64_t seed,
			      const RtCamBoard *poseEnd) const
{
	if (const std::optional<BoardImage> t = texture(pattern))
		return renderTexture(*t, pattern, pose, seed, poseEnd);
	const int W = camera_.imageSize.width, H = camera_.imageSize.height;
	const int ss = options_.supersample;
	const int steps = poseEnd ? options_.motionSteps : 1;
	const double a = pattern.squareSize;
	const double margin = a * options_.marginSquares;
	// Squares span [-a, cols * a] x [-a, rows * a]; the margin extends that.
	const double bx0 = -a, by0 = -a, bx1 = pattern.cols * a, by1 = pattern.rows * a;

	// Per sub-pose: R^T and R^T t, so a ray d meets the board at
	// C = s R^T d - R^T t with s = (R^T t)_z / (R^T d)_z.
	struct SubPose {
		cv::Matx33d Rt;
		cv::Vec3d b;
	};
	std::vector<SubPose> subs;
	for (int k = 0; k < steps; ++k) {
		RtCamBoard p = pose;
		if (poseEnd) {
			const double f = (k + 0.5) / steps;
			p.rvec = pose.rvec * (1.0 - f) + poseEnd->rvec * f;
			p.tvec = pose.tvec * (1.0 - f) + poseEnd->tvec * f;
		}
		const cv::Matx33d Rt = rotation(p.rvec).t();
		subs.push_back({ Rt, Rt * p.tvec });
	}

	const double black = options_.black, white = options_.white, bg = options_.background;
	// The ray (x, y, z) of a sample: z = 1 for normalized coordinates.
	auto shade = [&](const SubPose &sp, double x, double y, double z) {
		const cv::Matx33d &M = sp.Rt;
		const double az = M(2, 0) * x + M(2, 1) * y + M(2, 2) * z;
		if (std::abs(az) < 1e-12)
			return bg;
		const double s = sp.b[2] / az;
		if (!(s > 0.0))
			return bg;
		const double X = s * (M(0, 0) * x + M(0, 1) * y + M(0, 2) * z) - sp.b[0];
		const double Y = s * (M(1, 0) * x + M(1, 1) * y + M(1, 2) * z) - sp.b[1];
		if (X >= bx0 && X < bx1 && Y >= by0 && Y < by1) {
			const int ix = static_cast<int>(std::floor(X / a)) + 1;
			const int iy = static_cast<int>(std::floor(Y / a)) + 1;
			return ((ix + iy) & 1) ? white : black;
		}
		if (X >= bx0 - margin && X < bx1 + margin && Y >= by0 - margin && Y < by1 + margin)
			return white;
		return bg;
	};

	cv::Mat acc(H, W, CV_32FC1);
	const double norm = 1.0 / (ss * ss * steps);
	cv::parallel_for_(cv::Range(0, H), [&](const cv::Range &range) {
		for (int j = range.start; j < range.end; ++j) {
			float *row = acc.ptr<float>(j);
			for (int i = 0; i < W; ++i) {
				const size_t k00 = static_cast<size_t>(j) * gridW_ + i;
				const size_t k10 = k00 + 1, k01 = k00 + gridW_, k11 = k01 + 1;
				if (!rayOk_[k00] || !rayOk_[k10] || !rayOk_[k01] || !rayOk_[k11]) {
					row[i] = static_cast<float>(bg);
					continue;
				}
				const double *r00 = &rays_[3 * k00], *r10 = &rays_[3 * k10];
				const double *r01 = &rays_[3 * k01], *r11 = &rays_[3 * k11];
				if (options_.adaptive) {
					// A pixel whose four corners and centre see one shade
					// under every sub-pose holds no edge (a straight edge
					// through a pixel separates its corners): one value.
					const double cx = 0.25 * (r00[0] + r10[0] + r01[0] + r11[0]);
					const double cy = 0.25 * (r00[1] + r10[1] + r01[1] + r11[1]);
					const double cz = 0.25 * (r00[2] + r10[2] + r01[2] + r11[2]);
					const double first = shade(subs.front(), cx, cy, cz);
					bool uniform = true;
					for (const SubPose &sp : subs) {
						if (shade(sp, r00[0], r00[1], r00[2]) != first ||
						    shade(sp, r10[0], r10[1], r10[2]) != first ||
						    shade(sp, r01[0], r01[1], r01[2]) != first ||
						    shade(sp, r11[0], r11[1], r11[2]) != first || shade(sp, cx, cy, cz) != first) {
							uniform = false;
							break;
						}
					}
					if (uniform) {
						row[i] = static_cast<float>(first);
						continue;
					}
				}
				double sum = 0.0;
				for (int sy = 0; sy < ss; ++sy) {
					const double fy = (sy + 0.5) / ss;
					// Bilinear interpolation of the rays inside the pixel.
					const double lx0 = r00[0] + (r01[0] - r00[0]) * fy;
					const double ly0 = r00[1] + (r01[1] - r00[1]) * fy;
					const double lz0 = r00[2] + (r01[2] - r00[2]) * fy;
					const double lx1 = r10[0] + (r11[0] - r10[0]) * fy;
					const double ly1 = r10[1] + (r11[1] - r10[1]) * fy;
					const double lz1 = r10[2] + (r11[2] - r10[2]) * fy;
					for (int sx = 0; sx < ss; ++sx) {
						const double fx = (sx + 0.5) / ss;
						const double x = lx0 + (lx1 - lx0) * fx;
						const double y = ly0 + (ly1 - ly0) * fx;
						const double z = lz0 + (lz1 - lz0) * fx;
						for (const SubPose &sp : subs)
							sum += shade(sp, x, y, z);
					}
				}
				row[i] = static_cast<float>(sum * norm);
			}
		}
	});

	if (options_.blurSigma > 0.0)
		cv::GaussianBlur(acc, acc, cv::Size(0, 0), options_.blurSigma, options_.blurSigma, cv::BORDER_REPLICATE);
	if (options_.noiseSigma > 0.0) {
		cv::Mat noise(H, W, CV_32FC1);
		cv::RNG rng(seed ? seed : 0x9e3779b97f4a7c15ULL);
		rng.fill(noise, cv::RNG::NORMAL, 0.0, options_.noiseSigma);
		acc += noise;
	}

	RenderedView out;
	acc.convertTo(out.image, CV_8UC1); // rounds and saturates
	out.pose = pose;
	if (poseEnd) {
		out.pose.rvec = (pose.rvec + poseEnd->rvec) * 0.5;
		out.pose.tvec = (pose.tvec + poseEnd->tvec) * 0.5;
	}
	out.corners = lens_ ? projectBoard(*lens_, pattern, out.pose) : projectBoard(camera_, pattern, out.pose);
	out.cornersInside = std::all_of(out.corners.begin(), out.corners.end(), [&](const cv::Point2f &p) {
		return p.x >= 0.0f && p.y >= 0.0f && p.x <= W - 1.0f && p.y <= H - 1.0f;
	});
	return out;
}

RenderedView Renderer::renderTexture(const BoardImage &texture, const PatternSpec &pattern, const RtCamBoard &pose,
				     uint64_t seed, const RtCamBoard *poseEnd) const
{
	const int W = camera_.imageSize.width, H = camera_.imageSize.height;
	const int ss = options_.supersample;
	// Sub-poses over the exposure, as render() takes them.
	const int steps = poseEnd ? options_.motionSteps : 1;
	std::vector<std::pair<cv::Matx33d, cv::Vec3d>> subs;
	for (int k = 0; k < steps; ++k) {
		RtCamBoard p = pose;
		if (poseEnd) {
			const double f = (k + 0.5) / steps;
			p.rvec = pose.rvec * (1.0 - f) + poseEnd->rvec * f;
			p.tvec = pose.tvec * (1.0 - f) + poseEnd->tvec * f;
		}
		const cv::Matx33d Rt = rotation(p.rvec).t();
		subs.emplace_back(Rt, Rt * p.tvec);
	}
	const cv::Mat &tex = texture.image;
	const double black = options_.black, scale = (options_.white - options_.black) / 255.0;
	const double bg = options_.background;

	// Texel (u, v) covers board [origin + u m, origin + (u + 1) m); bilinear between texel centres.
	auto sampleAt = [&](const cv::Matx33d &Rt, const cv::Vec3d &b, double x, double y, double z) {
		const double az = Rt(2, 0) * x + Rt(2, 1) * y + Rt(2, 2) * z;
		const double s = std::abs(az) < 1e-12 ? -1.0 : b[2] / az;
		if (!(s > 0.0))
			return bg;
		const double X = s * (Rt(0, 0) * x + Rt(0, 1) * y + Rt(0, 2) * z) - b[0];
		const double Y = s * (Rt(1, 0) * x + Rt(1, 1) * y + Rt(1, 2) * z) - b[1];
		const double u = (X - texture.origin.x) / texture.metresPerPixel - 0.5;
		const double v = (Y - texture.origin.y) / texture.metresPerPixel - 0.5;
		if (!(u >= 0.0 && v >= 0.0 && u < tex.cols - 1 && v < tex.rows - 1))
			return bg;
		const int iu = static_cast<int>(u), iv = static_cast<int>(v);
		const double fu = u - iu, fv = v - iv;
		const uint8_t *r0 = tex.ptr<uint8_t>(iv) + iu, *r1 = tex.ptr<uint8_t>(iv + 1) + iu;
		const double t = (r0[0] * (1 - fu) + r0[1] * fu) * (1 - fv) + (r1[0] * (1 - fu) + r1[1] * fu) * fv;
		return black + scale * t;
	};
	auto sample = [&](double x, double y, double z) {
		double sum = 0.0;
		for (const auto &[Rt, b] : subs)
			sum += sampleAt(Rt, b, x, y, z);
		return sum / static_cast<double>(subs.size());
	};

	// A pixel's samples lie on the board inside the quadrilateral of its four
	// corner rays (a ray bundle's convex cone maps into the convex hull of its
	// points on the plane): when that hull's bounding box, under every
	// sub-pose, misses the texture or holds only black or only white texels,
	// every sample has one value, which is the pixel's (as render()'s adaptive
	// pixels; the same image, at a fraction of the samples).
	cv::Mat integral;
	cv::integral(tex, integral, CV_64F);
	auto uniformValue = [&](const double *const corners[4], double *value) {
		double u0 = 1e300, v0 = 1e300, u1 = -1e300, v1 = -1e300;
		for (const auto &[Rt, b] : subs)
			for (int c = 0; c < 4; ++c) {
				const double *r = corners[c];
				const double az = Rt(2, 0) * r[0] + Rt(2, 1) * r[1] + Rt(2, 2) * r[2];
				const double s = std::abs(az) < 1e-12 ? -1.0 : b[2] / az;
				if (!(s > 0.0))
					return false;
				const double X = s * (Rt(0, 0) * r[0] + Rt(0, 1) * r[1] + Rt(0, 2) * r[2]) - b[0];
				const double Y = s * (Rt(1, 0) * r[0] + Rt(1, 1) * r[1] + Rt(1, 2) * r[2]) - b[1];
				const double u = (X - texture.origin.x) / texture.metresPerPixel - 0.5;
				const double v = (Y - texture.origin.y) / texture.metresPerPixel - 0.5;
				u0 = std::min(u0, u), u1 = std::max(u1, u), v0 = std::min(v0, v), v1 = std::max(v1, v);
			}
		if (u1 < 0.0 || v1 < 0.0 || u0 >= tex.cols - 1 || v0 >= tex.rows - 1) {
			*value = bg; // the whole hull off the texture
			return true;
		}
		if (!(u0 >= 0.0 && v0 >= 0.0 && u1 < tex.cols - 1 && v1 < tex.rows - 1))
			return false;
		// The texels bilinear sampling reads there: [iu0, iu1 + 1] x [iv0, iv1 + 1].
		const int iu0 = static_cast<int>(u0), iv0 = static_cast<int>(v0);
		const int iu1 = static_cast<int>(u1) + 1, iv1 = static_cast<int>(v1) + 1;
		const double sum = integral.at<double>(iv1 + 1, iu1 + 1) - integral.at<double>(iv0, iu1 + 1) -
				   integral.at<double>(iv1 + 1, iu0) + integral.at<double>(iv0, iu0);
		const double area = static_cast<double>(iu1 - iu0 + 1) * (iv1 - iv0 + 1);
		if (sum == 0.0)
			*value = black;
		else if (sum == 255.0 * area)
			*value = black + scale * 255.0;
		else
			return false;
		return true;
	};

	cv::Mat acc(H, W, CV_32FC1);
	cv::parallel_for_(cv::Range(0, H), [&](const cv::Range &range) {
		for (int j = range.start; j < range.end; ++j) {
			float *row = acc.ptr<float>(j);
			for (int i = 0; i < W; ++i) {
				const size_t k00 = static_cast<size_t>(j) * gridW_ + i;
				const size_t k10 = k00 + 1, k01 = k00 + gridW_, k11 = k01 + 1;
				if (!rayOk_[k00] || !rayOk_[k10] || !rayOk_[k01] || !rayOk_[k11]) {
					row[i] = static_cast<float>(bg);
					continue;
				}
				const double *r00 = &rays_[3 * k00], *r10 = &rays_[3 * k10];
				const double *r01 = &rays_[3 * k01], *r11 = &rays_[3 * k11];
				const double *const corners[4] = { r00, r10, r01, r11 };
				double uniform = 0.0;
				if (options_.adaptive && uniformValue(corners, &uniform)) {
					row[i] = static_cast<float>(uniform);
					continue;
				}
				double sum = 0.0;
				for (int sy = 0; sy < ss; ++sy) {
					const double fy = (sy + 0.5) / ss;
					const double lx0 = r00[0] + (r01[0] - r00[0]) * fy, ly0 = r00[1] + (r01[1] - r00[1]) * fy;
					const double lx1 = r10[0] + (r11[0] - r10[0]) * fy, ly1 = r10[1] + (r11[1] - r10[1]) * fy;
					const double lz0 = r00[2] + (r01[2] - r00[2]) * fy, lz1 = r10[2] + (r11[2] - r10[2]) * fy;
					for (int sx = 0; sx < ss; ++sx) {
						const double fx = (sx + 0.5) / ss;
						sum += sample(lx0 + (lx1 - lx0) * fx, ly0 + (ly1 - ly0) * fx, lz0 + (lz1 - lz0) * fx);
					}
				}
				row[i] = static_cast<float>(sum / (ss * ss));
			}
		}
	});
	if (options_.blurSigma > 0.0)
		cv::GaussianBlur(acc, acc, cv::Size(0, 0), options_.blurSigma, options_.blurSigma, cv::BORDER_REPLICATE);
	if (options_.noiseSigma > 0.0) {
		cv::Mat noise(H, W, CV_32FC1);
		cv::RNG rng(seed ? seed : 0x9e3779b97f4a7c15ULL);
		rng.fill(noise, cv::RNG::NORMAL, 0.0, options_.noiseSigma);
		acc += noise;
	}
	RenderedView out;
	acc.convertTo(out.image, CV_8UC1);
	out.pose = pose;
	if (poseEnd) {
		out.pose.rvec = (pose.rvec + poseEnd->rvec) * 0.5;
		out.pose.tvec = (pose.tvec + poseEnd->tvec) * 0.5;
	}
	out.corners = lens_ ? projectBoard(*lens_, pattern, out.pose) : projectBoard(camera_, pattern, out.pose);
	out.cornersInside = std::all_of(out.corners.begin(), out.corners.end(), [&](const cv::Point2f &p) {
		return p.x >= 0.0f && p.y >= 0.0f && p.x <= W - 1.0f && p.y <= H - 1.0f;
	});
	return out;
}

std::vector<cv::Point2f> projectBoard(const CameraModel &camera, const PatternSpec &pattern, const RtCamBoard &pose)
{
	const cv::Matx33d R = rotation(pose.rvec);
	std::vector<cv::Point2f> pts;
	for (const cv::Point3d &C : pattern.boardPoints()) {
		const cv::Point2d uv = camera.project(toCamera(pose, R, C));
		pts.emplace_back(static_cast<float>(uv.x), static_cast<float>(uv.y));
	}
	return pts;
}

std::vector<cv::Point2f> projectBoard(const LensModel &lens, const PatternSpec &pattern, const RtCamBoard &pose)
{
	const cv::Matx33d R = rotation(pose.rvec);
	std::vector<cv::Point2f> pts;
	for (const cv::Point3d &C : pattern.boardPoints()) {
		cv::Point2d uv;
		if (!lens.project(toCamera(pose, R, C), &uv))
			uv = { std::nan(""), std::nan("") };
		pts.emplace_back(static_cast<float>(uv.x), static_cast<float>(uv.y));
	}
	return pts;
}

std::vector<RtCamBoard> generatePoses(const CameraModel &camera, const PatternSpec &pattern, int count,
				     uint32_t seed, const PoseSetOptions &o)
{
	std::mt19937 rng(seed);
	auto uniform = [&](double lo, double hi) { return std::uniform_real_distribution<double>(lo, hi)(rng); };
	const double W = camera.imageSize.width, H = camera.imageSize.height;
	const double a = pattern.squareSize;
	const double boardArea = (pattern.cols + 1) * a * (pattern.rows + 1) * a;
	const cv::Point3d centre((pattern.cols - 1) * a / 2.0, (pattern.rows - 1) * a / 2.0, 0.0);
	const double f = 0.5 * (camera.fx() + camera.fy());
	// Radius (normalized) beyond which the lens model is not trusted to be monotonic.
	const double maxR = std::hypot(0.5 * W / f, 0.5 * H / f) * 1.5;

	// The board outline with its margin, sampled along the edges (distortion bows them).
	std::vector<cv::Point3d> edge;
	{
		const std::vector<cv::Point3d> c = outline(pattern, o.marginSquares);
		for (int side = 0; side < 4; ++side)
			for (int k = 0; k < 8; ++k)
				edge.push_back(c[side] + (c[(side + 1) % 4] - c[side]) * (k / 8.0));
	}

	// Where the board goes, in turn: centre, the four corners, the four edges
	// (0 = touching the left/top border, 1 = right/bottom, 0.5 = centred).
	const double regions[9][2] = { { 0.5, 0.5 }, { 0.0, 0.0 }, { 1.0, 1.0 }, { 1.0, 0.0 }, { 0.0, 1.0 },
				       { 0.5, 0.0 }, { 1.0, 0.5 }, { 0.5, 1.0 }, { 0.0, 0.5 } };

	std::vector<RtCamBoard> poses;
	for (int n = 0; n < count; ++n) {
		const double *target = regions[n % 9];
		bool found = false;
		for (int attempt = 0; attempt < 400 && !found; ++attempt) {
			// Strong tilts determine the focal length; keep them and shrink the
			// board first as attempts fail, the tilt only late, so a pose is always found.
			const double shrink = 1.0 - 0.5 * std::min(1.0, attempt / 100.0);
			const double ease = 1.0 - 0.5 * std::clamp((attempt - 200) / 200.0, 0.0, 1.0);
			const double coverage = o.minCoverage + (o.maxCoverage - o.minCoverage) * uniform(0.0, 1.0) * shrink;
			const double tilt = uniform(o.minTiltDeg, o.maxTiltDeg) * kPi / 180.0 * ease;
			const double axis = uniform(0.0, 2.0 * kPi);
			const double roll = uniform(-o.maxRollDeg, o.maxRollDeg) * kPi / 180.0;

			const cv::Matx33d R = rotation(cv::Vec3d(std::cos(axis), std::sin(axis), 0.0) * tilt) *
					      rotation(cv::Vec3d(0.0, 0.0, roll));
			const double Z = f * std::sqrt(boardArea * std::cos(tilt) / (coverage * W * H));
			RtCamBoard pose;
			cv::Rodrigues(R, pose.rvec);
			pose.tvec = cv::Vec3d(0.0, 0.0, Z) - R * cv::Vec3d(centre.x, centre.y, centre.z);

			// Slide the board (parallel to the image plane) until its bounding box
			// sits where the region wants it, a few pixels from the border.
			const double gap = o.borderPx + uniform(0.0, 0.03) * W;
			bool ok = true;
			for (int it = 0; it < 8 && ok; ++it) {
				double u0 = 1e300, u1 = -1e300, v0 = 1e300, v1 = -1e300;
				for (const cv::Point3d &C : edge) {
					const cv::Point3d P = toCamera(pose, R, C);
					if (!(P.z > 0.05 * Z) || std::hypot(P.x / P.z, P.y / P.z) > maxR) {
						ok = false;
						break;
					}
					const cv::Point2d uv = camera.project(P);
					u0 = std::min(u0, uv.x);
					u1 = std::max(u1, uv.x);
					v0 = std::min(v0, uv.y);
					v1 = std::max(v1, uv.y);
				}
				if (!ok)
					break;
				auto shift = [&](double t, double lo, double hi, double size) {
					if (t == 0.0)
						return gap - lo;
					if (t == 1.0)
						return (size - 1.0 - gap) - hi;
					return 0.5 * (size - 1.0) + uniform(-0.05, 0.05) * size - 0.5 * (lo + hi);
				};
				const double du = shift(target[0], u0, u1, W);
				const double dv = shift(target[1], v0, v1, H);
				pose.tvec[0] += du / f * Z;
				pose.tvec[1] += dv / f * Z;
			}
			if (!ok)
				continue;

			bool inside = true;
			for (const cv::Point3d &C : edge) {
				const cv::Point3d P = toCamera(pose, R, C);
				const cv::Point2d uv = P.z > 0.0 ? camera.project(P) : cv::Point2d(-1, -1);
				if (!(P.z > 0.05 * Z) || std::hypot(P.x / P.z, P.y / P.z) > maxR || uv.x < o.borderPx ||
				    uv.y < o.borderPx || uv.x > W - 1 - o.borderPx || uv.y > H - 1 - o.borderPx) {
					inside = false;
					break;
				}
			}
			if (inside) {
				poses.push_back(pose);
				found = true;
			}
		}
	}
	return poses;
}

std::vector<ViewObservation> syntheticObservations(const CameraModel &camera, const PatternSpec &pattern,
						   const std::vector<RtCamBoard> &poses, double noiseSigma,
						   uint32_t seed)
{
	std::mt19937 rng(seed);
	std::normal_distribution<double> noise(0.0, noiseSigma > 0.0 ? noiseSigma : 1.0);
	std::vector<ViewObservation> out;
	for (size_t i = 0; i < poses.size(); ++i) {
		ViewObservation v;
		v.name = "view" + std::to_string(i);
		v.imagePoints = projectBoard(camera, pattern, poses[i]);
		if (noiseSigma > 0.0) {
			for (auto &p : v.imagePoints) {
				p.x += static_cast<float>(noise(rng));
				p.y += static_cast<float>(noise(rng));
			}
		}
		out.push_back(std::move(v));
	}
	return out;
}

namespace {

// The outline of the board with its margin, sampled along the edges.
std::vector<cv::Point3d> sampledOutline(const PatternSpec &pattern, double marginSquares)
{
	const std::vector<cv::Point3d> c = outline(pattern, marginSquares);
	std::vector<cv::Point3d> edge;
	for (int side = 0; side < 4; ++side)
		for (int k = 0; k < 8; ++k)
			edge.push_back(c[side] + (c[(side + 1) % 4] - c[side]) * (k / 8.0));
	return edge;
}

// A board whose centre lies on `ray` (unit) at `distance`, facing the
// camera, then tilted about an in-plane axis and rolled.
RtCamBoard poseOnRay(const PatternSpec &pattern, const cv::Vec3d &ray, double distance, double tilt, double axis,
		    double roll)
{
	const cv::Vec3d e1 = cv::normalize(cv::Vec3d(0, 1, 0).cross(ray));
	const cv::Vec3d e2 = ray.cross(e1);
	const cv::Matx33d facing(e1[0], e2[0], ray[0], e1[1], e2[1], ray[1], e1[2], e2[2], ray[2]);
	const cv::Matx33d R = facing * rotation(cv::Vec3d(std::cos(axis), std::sin(axis), 0.0) * tilt) *
			      rotation(cv::Vec3d(0.0, 0.0, roll));
	const double a = pattern.squareSize;
	RtCamBoard pose;
	cv::Rodrigues(R, pose.rvec);
	pose.tvec = ray * distance - R * cv::Vec3d((pattern.cols - 1) * a / 2.0, (pattern.rows - 1) * a / 2.0, 0.0);
	return pose;
}

} // namespace

std::vector<RtCamBoard> generatePoses(const LensModel &lens, const PatternSpec &pattern, int count, uint32_t seed,
				     const PoseSetOptions &o)
{
	std::mt19937 rng(seed);
	auto uniform = [&](double lo, double hi) { return std::uniform_real_distribution<double>(lo, hi)(rng); };
	const double W = lens.imageSize.width, H = lens.imageSize.height;
	const double a = pattern.squareSize;
	const double boardArea = (pattern.cols + 1) * a * (pattern.rows + 1) * a;
	const double f = 0.5 * (lens.fx() + lens.fy());
	const double rValid = lens.validRadius();
	const std::vector<cv::Point3d> edge = sampledOutline(pattern, o.marginSquares);
	// Where the board's centre goes, in turn (fractions of the image): the
	// centre, the four corners, the four edges.
	const double regions[9][2] = { { 0.5, 0.5 }, { 0.0, 0.0 }, { 1.0, 1.0 }, { 1.0, 0.0 }, { 0.0, 1.0 },
				       { 0.5, 0.0 }, { 1.0, 0.5 }, { 0.5, 1.0 }, { 0.0, 0.5 } };

	std::vector<RtCamBoard> poses;
	for (int n = 0; n < count; ++n) {
		const double *target = regions[n % 9];
		for (int attempt = 0; attempt < 400; ++attempt) {
			// Failed attempts shrink the board and pull its centre inwards.
			const double shrink = 1.0 - 0.6 * attempt / 400.0;
			const double coverage = o.minCoverage + (o.maxCoverage - o.minCoverage) * uniform(0.0, 1.0) * shrink;
			const double tilt = uniform(o.minTiltDeg, o.maxTiltDeg) * kPi / 180.0;
			const double inset = 0.12 + 0.25 * attempt / 400.0 + uniform(0.0, 0.05);
			const cv::Point2d centre((target[0] + (0.5 - target[0]) * 2.0 * inset) * (W - 1.0),
						 (target[1] + (0.5 - target[1]) * 2.0 * inset) * (H - 1.0));
			cv::Vec3d ray;
			if (!lens.unproject(centre, &ray, rValid))
				continue;
			const double distance = f * std::sqrt(boardArea * std::cos(tilt) / (coverage * W * H));
			const RtCamBoard pose = poseOnRay(pattern, ray, distance, tilt, uniform(0.0, 2.0 * kPi),
							 uniform(-o.maxRollDeg, o.maxRollDeg) * kPi / 180.0);
			const cv::Matx33d R = rotation(pose.rvec);
			// In the image, and within the radius where the model is one to one
			// (a rational lens folds back beyond it: no real lens is described
			// there, and its corners have two preimages).
			const bool inside = std::all_of(edge.begin(), edge.end(), [&](const cv::Point3d &C) {
				const cv::Point3d P = toCamera(pose, R, C);
				const bool behind = lensSeesBehind(lens.kind);
				const double radius = behind ? std::atan2(std::hypot(P.x, P.y), P.z) : std::hypot(P.x, P.y) / P.z;
				cv::Point2d uv;
				return (behind || P.z > 0.0) && radius < rValid && lens.project(P, &uv) &&
				       uv.x >= o.borderPx && uv.y >= o.borderPx && uv.x <= W - 1 - o.borderPx &&
				       uv.y <= H - 1 - o.borderPx;
			});
			if (inside) {
				poses.push_back(pose);
				break;
			}
		}
	}
	return poses;
}

RtCamBoard lerpPose(const RtCamBoard &a, const RtCamBoard &b, double s)
{
	RtCamBoard p;
	p.rvec = a.rvec * (1.0 - s) + b.rvec * s;
	p.tvec = a.tvec * (1.0 - s) + b.tvec * s;
	return p;
}

} // namespace calibd
