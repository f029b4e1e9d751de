#include "sequence.h"

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <random>

#include <nlohmann/json.hpp>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgcodecs.hpp>

#include "renderer.h"
#include "synthetic_views.h"

namespace calibd::testing {

namespace {

struct Hold {
	int sx, sy;        // which image edges it reaches (see poseReaching)
	double z;          // depth, m
	double tiltX, tiltY, roll;
};

// Informative holds: corners and edges of the image, tilted 30-45 degrees in
// every direction, near and far, and each image corner reached by a smaller,
// nearly flat board. Between them, the holds an operator makes that add little:
// the board near the centre again, a little nearer or farther, a little tilted.
const Hold kInformative[] = {
	{ 0, 0, 0.45, 0, 0, 0 },      { -1, -1, 0.40, 0, 40, 5 },    { 1, -1, 0.40, 0, -40, -5 },
	{ 1, 1, 0.40, 35, 0, 5 },     { -1, 1, 0.40, -35, 0, -5 },   { 0, 0, 0.36, 40, 0, 0 },
	{ 0, 0, 0.36, 0, 45, 0 },     { 0, -1, 0.38, -30, 20, 8 },   { 0, 1, 0.38, 30, -20, -8 },
	{ -1, 0, 0.34, 0, 40, 0 },    { 1, 0, 0.34, 0, -40, 0 },     { -1, -1, 0.50, 30, -20, 0 },
	{ 1, 1, 0.50, -30, 20, 0 },   { 1, -1, 0.36, 20, 30, 10 },   { -1, 1, 0.36, -20, -30, -10 },
	{ 0, 0, 0.30, 15, 15, 15 },   { 0, 0, 0.60, -20, 30, -10 },  { -1, 0, 0.40, 30, 30, 0 },
	{ 1, 0, 0.40, -30, -30, 0 },  { 0, -1, 0.32, 0, 0, 0 },
	{ -1, -1, 0.55, -10, 10, 0 }, { 1, -1, 0.55, -10, -10, 0 },  { 1, 1, 0.55, 10, -10, 0 },
	{ -1, 1, 0.55, 10, 10, 0 },   { -1, -1, 0.45, -35, 0, 0 },   { 1, 1, 0.45, 35, 0, 0 },
	{ 1, -1, 0.45, 0, -35, 0 },   { -1, 1, 0.45, 0, 35, 0 },
	{ 1, 1, 0.44, 0, 40, 0 },     { -1, 1, 0.44, 0, -40, 0 },    { 1, -1, 0.44, 0, 40, 0 },
	{ -1, -1, 0.44, 0, -40, 0 },
};
const Hold kRedundant[] = {
	{ 0, 0, 0.42, 5, -5, 0 },  { 0, 0, 0.50, -5, 5, 3 },   { 0, 0, 0.38, 0, 10, -3 }, { 0, 0, 0.46, 8, 0, 0 },
	{ 0, 0, 0.55, -8, -8, 5 }, { 0, 0, 0.40, 10, 10, 0 },  { 0, 0, 0.48, 0, -10, -5 }, { 0, 0, 0.44, -10, 0, 2 },
};

// The session's order: after every second informative hold, a redundant one.
std::vector<std::pair<Hold, bool>> sessionHolds()
{
	std::vector<std::pair<Hold, bool>> out;
	size_t r = 0;
	for (size_t i = 0; i < std::size(kInformative); i++) {
		out.push_back({ kInformative[i], true });
		if (i % 2 == 1 && r < std::size(kRedundant))
			out.push_back({ kRedundant[r++], false });
	}
	return out;
}

double smooth(double s)
{
	return s * s * (3.0 - 2.0 * s);
}

RtCamBoard jittered(const RtCamBoard &p, double z, double jitterPx, double f, std::mt19937 *rng)
{
	std::normal_distribution<double> n(0.0, 1.0);
	RtCamBoard q = p;
	const double dt = jitterPx * z / f / 2.0; // metres that move the image by ~jitterPx / 2
	const double dr = jitterPx / f / 2.0;
	for (int i = 0; i < 3; i++) {
		q.tvec[i] += dt * n(*rng);
		q.rvec[i] += dr * n(*rng);
	}
	return q;
}

} // namespace

Sequence renderSequence(const std::string &dir, const SequenceOptions &o)
{
	Sequence seq;
	seq.camera = o.camera ? *o.camera : trueCamera();
	seq.pattern = o.pattern ? *o.pattern : board9x6();
	const CameraModel &m = seq.camera;
	const PatternSpec &p = seq.pattern;
	std::filesystem::create_directories(dir);

	RenderOptions ro;
	ro.supersample = o.supersample;
	ro.blurSigma = o.blurSigma;
	ro.noiseSigma = o.noiseSigma;
	ro.motionSteps = 8;
	// A fisheye renders through its lens' rays, which reach beyond 90 degrees.
	auto rendererOf = [&](const RenderOptions &r) {
		return m.kind == LensKind::Fisheye ? Renderer(m.lens(), r) : Renderer(m, r);
	};
	const Renderer renderer = rendererOf(ro);
	// Moving frames are smeared anyway; they get fewer samples per pixel.
	RenderOptions rm = ro;
	rm.supersample = std::min(o.supersample, o.supersampleMoving);
	const Renderer movingRenderer = rendererOf(rm);
	std::mt19937 rng(o.jitterSeed);
	// A ChArUco board's texture: a few texels per image pixel at the nearest
	// holds; an AprilGrid's the renderer's own (drawn once here, not per frame).
	const std::optional<BoardImage> texture =
		p.isCharuco() ? std::optional<BoardImage>(drawBoard(p, 96)) : renderer.texture(p);
	auto renderFrame = [&](const RtCamBoard &from, const RtCamBoard *to, uint64_t seed) {
		const Renderer &r = to ? movingRenderer : renderer;
		return texture ? r.renderTexture(*texture, p, from, seed, to) : r.render(p, from, seed, to);
	};

	// The board's outer squares and white margin must stay in the image for
	// the detector: keep its corners ~1.8 squares from the edges.
	auto holdPose = [&](const Hold &h) {
		const double z = h.z * o.depthScale;
		const double spacing = m.fx() * p.squareSize / z;
		return poseReaching(m, p, h.sx, h.sy, z, h.tiltX, h.tiltY, h.roll, o.edgeMarginSquares * spacing);
	};
	// Partly out of view: a hold pushed over the right and the top edge.
	const double W = m.imageSize.width, H = m.imageSize.height, zPartial = 0.40 * o.depthScale;
	const RtCamBoard partialRight = poseAt(m, p, { W * 0.94, H / 2 }, zPartial, 0, -20);
	const RtCamBoard partialTop = poseAt(m, p, { W / 2, H * 0.02 }, zPartial, 25, 0);
	// Out of view altogether.
	RtCamBoard away = poseAt(m, p, { W / 2, H / 2 }, zPartial, 0, 0);
	away.tvec[0] += 3.0;

	struct Segment {
		SequenceFrame::Kind kind;
		RtCamBoard pose;
		int hold;
	};
	std::vector<Segment> plan;
	const auto holds = sessionHolds();
	for (int i = 0; i < static_cast<int>(holds.size()); i++) {
		seq.holdPoses.push_back(holdPose(holds[i].first));
		seq.holdInformative.push_back(holds[i].second);
		plan.push_back({ SequenceFrame::Kind::Hold, seq.holdPoses.back(), i });
		if (i == 6)
			plan.push_back({ SequenceFrame::Kind::Partial, partialRight, -1 });
		if (i == 9)
			plan.push_back({ SequenceFrame::Kind::Empty, away, -1 });
		if (i == 13)
			plan.push_back({ SequenceFrame::Kind::Partial, partialTop, -1 });
	}

	nlohmann::json truth = nlohmann::json::array();
	std::vector<cv::Point2f> last;
	auto emit = [&](SequenceFrame::Kind kind, int hold, const RtCamBoard &from, const RtCamBoard *to) {
		SequenceFrame f;
		char name[32];
		snprintf(name, sizeof(name), "frame_%04zu.png", seq.frames.size());
		f.name = name;
		f.kind = kind;
		f.hold = hold;
		const RenderedView rv = renderFrame(from, to, o.noiseSeed + seq.frames.size());
		if (kind != SequenceFrame::Kind::Empty) {
			f.corners = rv.corners;
			f.cornersInside = rv.cornersInside;
		}
		if (!f.corners.empty() && last.size() == f.corners.size()) {
			for (size_t k = 0; k < f.corners.size(); k++)
				f.motionPx = std::max<double>(f.motionPx, cv::norm(f.corners[k] - last[k]));
		}
		if (to && !f.corners.empty()) {
			// The motion during the exposure (one frame), also when the frame
			// before showed no board.
			const auto a = cornersAt(m, p, from), b = cornersAt(m, p, *to);
			for (size_t k = 0; k < a.size() && k < b.size(); k++)
				f.motionPx = std::max<double>(f.motionPx, cv::norm(a[k] - b[k]));
		}
		last = f.corners;
		cv::imwrite(dir + "/" + f.name, rv.image);
		nlohmann::json c = nlohmann::json::array();
		for (const auto &q : f.corners)
			c.push_back({ q.x, q.y });
		truth.push_back({ { "name", f.name },
				  { "kind", static_cast<int>(kind) },
				  { "hold", hold },
				  { "inside", f.cornersInside },
				  { "motion_px", f.motionPx },
				  { "corners", c } });
		seq.frames.push_back(std::move(f));
	};

	RtCamBoard current = plan.front().pose;
	for (size_t s = 0; s < plan.size(); s++) {
		const Segment &seg = plan[s];
		if (s > 0 && seg.kind != SequenceFrame::Kind::Empty) {
			// A fast move from where the board is, slowing down at both ends;
			// each frame's exposure spans half a frame either side.
			for (int i = 0; i < o.framesPerMove; i++) {
				const double a = smooth((i + 0.0) / o.framesPerMove);
				const double b = smooth((i + 1.0) / o.framesPerMove);
				const RtCamBoard from = lerpPose(current, seg.pose, a), to = lerpPose(current, seg.pose, b);
				emit(SequenceFrame::Kind::Move, -1, from, &to);
			}
		}
		const int n = seg.kind == SequenceFrame::Kind::Empty ? o.emptyFrames : o.framesPerHold;
		const double z = seg.pose.tvec[2];
		for (int i = 0; i < n; i++) {
			const RtCamBoard j = seg.kind == SequenceFrame::Kind::Empty
						    ? seg.pose
						    : jittered(seg.pose, z, o.jitterPx, m.fx(), &rng);
			emit(seg.kind, seg.hold, j, nullptr);
		}
		current = seg.pose;
	}

	std::ofstream(dir + "/truth.json") << nlohmann::json{ { "fps", 30 },
							    { "camera", m.params },
							    { "size", { m.imageSize.width, m.imageSize.height } },
							    { "pattern", p.toString() },
							    { "frames", truth } }
						       .dump();
	return seq;
}

void writeStills(const Sequence &seq, const std::string &fromDir, const std::string &toDir,
		 std::vector<std::string> *names)
{
	std::filesystem::create_directories(toDir);
	names->clear();
	int lastHold = -1;
	std::vector<size_t> firstOfHold;
	for (size_t i = 0; i < seq.frames.size(); i++) {
		const auto &f = seq.frames[i];
		if (f.kind == SequenceFrame::Kind::Hold && f.hold != lastHold) {
			lastHold = f.hold;
			firstOfHold.push_back(i);
		}
	}
	for (size_t i : firstOfHold) {
		const size_t mid = i + 6 < seq.frames.size() ? i + 6 : i;
		const auto &f = seq.frames[mid];
		std::filesystem::copy_file(fromDir + "/" + f.name, toDir + "/" + f.name,
					   std::filesystem::copy_options::overwrite_existing);
		names->push_back(f.name);
	}
}

double cornerModelError(const CameraModel &truth, const CameraModel &est)
{
	constexpr int kCols = 16, kRows = 12;
	std::vector<cv::Point2d> px, diff;
	if (!projectionDifferences(truth, est, kCols, kRows, true, &px, &diff))
		return INFINITY;
	const double W = truth.imageSize.width, H = truth.imageSize.height;
	double worst = 0.0;
	for (size_t i = 0; i < px.size(); i++) {
		const bool nearX = px[i].x < 2.0 * W / kCols || px[i].x > W - 2.0 * W / kCols;
		const bool nearY = px[i].y < 2.0 * H / kRows || px[i].y > H - 2.0 * H / kRows;
		if (nearX && nearY)
			worst = std::max(worst, cv::norm(diff[i]));
	}
	return worst;
}

CameraModel modelOf(const nlohmann::json &r, const CameraModel &like)
{
	CameraModel m = like;
	const auto K = r.at("camera_matrix");
	const auto d = r.at("distortion");
	m.params = { K[0][0], K[1][1], K[0][2], K[1][2], K[0][1], d[0], d[1], d[2], d[3], d[4] };
	return m;
}

} // namespace calibd::testing
