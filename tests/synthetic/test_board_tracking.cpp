// Following the board from frame to frame (BoardTracker) on rendered
// sequences with known truth: as accurate as the search on a hand-held
// session, never a wrong board (jumps by whole squares and more, occlusion,
// the board leaving the image and coming back), and a still board followed;
// a chessboard, and a ChArUco board followed by ids (with as many corners a
// frame as the search finds); an AprilGrid never followed.

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <functional>
#include <string>

#include <gtest/gtest.h>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

#include "board_tracker.h"
#include "detector.h"
#include "renderer.h"

using namespace calibd;

namespace {

PatternSpec board96()
{
	std::string error;
	return *PatternSpec::parse("chessboard:9x6:0.025", &error);
}

CameraModel camera640()
{
	return CameraModel::fromOpenCv(cv::Matx33d(520.0, 0.0, 321.4, 0.0, 519.0, 238.7, 0.0, 0.0, 1.0),
				       { -0.28, 0.09, 0.0006, -0.0004, 0.0 }, { 640, 480 });
}

RenderOptions handHeldLook()
{
	RenderOptions ro;
	ro.supersample = 4;
	ro.blurSigma = 0.5;
	ro.noiseSigma = 2.0;
	ro.motionSteps = 4;
	return ro;
}

DetectorOptions searchOptions()
{
	DetectorOptions o;
	o.timeBudgetMs = 5000.0; // a loaded machine must not turn a search into a Timeout
	return o;
}

// The pose moved by (du, dv) squares in the board's own plane.
RtCamBoard shiftedOnBoard(const RtCamBoard &pose, double du, double dv, double square)
{
	cv::Matx33d r;
	cv::Rodrigues(pose.rvec, r);
	RtCamBoard s = pose;
	s.tvec += r * cv::Vec3d(du * square, dv * square, 0.0);
	return s;
}

struct SeqFrame {
	cv::Mat image;
	std::vector<cv::Point2f> truth;
	bool inside = false;   // every true corner inside the image
	bool occluded = false; // part of the board covered
	bool jump = false;     // the board moved several squares (or whole squares) since the frame before
	cv::Rect covered;      // where an occluder covers it
};

// Renders the board at a pose (with the pose at the end of the exposure, or null).
using Draw = std::function<RenderedView(const RtCamBoard &, uint64_t, const RtCamBoard *)>;

double rmsError(const std::vector<cv::Point2f> &c, const std::vector<cv::Point2f> &truth)
{
	double s = 0.0;
	for (size_t k = 0; k < c.size(); ++k) {
		const cv::Point2f d = c[k] - truth[k];
		s += d.dot(d);
	}
	return std::sqrt(s / c.size());
}

double worstError(const std::vector<cv::Point2f> &c, const std::vector<cv::Point2f> &truth)
{
	double w = 0.0;
	for (size_t k = 0; k < c.size(); ++k)
		w = std::max(w, static_cast<double>(cv::norm(c[k] - truth[k])));
	return w;
}

// Tracking with a ChArUco board followed too (TrackerOptions::charuco).
TrackerOptions followEveryBoard()
{
	TrackerOptions o;
	o.charuco = true;
	return o;
}

// The detection path the pipeline runs: follow the board, else search.
struct TrackedRun {
	std::vector<Detection> detections;
	int tracked = 0;
};

TrackedRun runTracked(const PatternSpec &pattern, const std::vector<SeqFrame> &frames,
		       const DetectorOptions &search = searchOptions())
{
	const Detector detector(pattern, search);
	BoardTracker tracker(pattern, searchOptions(), followEveryBoard());
	TrackedRun run;
	for (size_t i = 0; i < frames.size(); ++i) {
		Detection d = tracker.track(frames[i].image, i);
		if (!d.found)
			d = detector.detect(frames[i].image);
		d.sequence = i;
		tracker.update(frames[i].image, d);
		run.tracked += d.tracked;
		run.detections.push_back(std::move(d));
	}
	return run;
}

// A hand-held board: between a few informative poses, steps of 3-14 px a frame
// (median 9, a brisk hand at 640x480) with a little jitter and the motion blur
// of each step; where a leg ends the board turns to the next pose.
std::vector<SeqFrame> handHeldSequence(const CameraModel &cam, const PatternSpec &pattern, int framesPerLeg)
{
	const Renderer renderer(cam, handHeldLook());
	PoseSetOptions po;
	po.maxTiltDeg = 35.0;
	const std::vector<RtCamBoard> anchors = generatePoses(cam, pattern, 4, 11, po);
	cv::RNG rng(3);
	std::vector<SeqFrame> frames;
	for (size_t leg = 0; leg + 1 < anchors.size(); ++leg)
		for (int i = 0; i < framesPerLeg; ++i) {
			const double s0 = static_cast<double>(i) / framesPerLeg, s1 = (i + 1.0) / framesPerLeg;
			RtCamBoard a = lerpPose(anchors[leg], anchors[leg + 1], s0);
			RtCamBoard b = lerpPose(anchors[leg], anchors[leg + 1], 0.5 * (s0 + s1));
			for (int j = 0; j < 3; ++j) {
				a.tvec[j] += rng.gaussian(0.0003);
				b.tvec[j] += rng.gaussian(0.0003);
			}
			const RenderedView rv = renderer.render(pattern, a, 100 + frames.size(), &b);
			frames.push_back({ rv.image, rv.corners, rv.cornersInside, false, false, {} });
		}
	return frames;
}

} // namespace

// The corners of the frames followed are as accurate as the search's on the
// same frames (within 5 % RMS against the truth), and most frames are followed.
TEST(BoardTracking, HandHeldCornersAsAccurateAsTheSearch)
{
	const CameraModel cam = camera640();
	const PatternSpec pattern = board96();
	const std::vector<SeqFrame> frames = handHeldSequence(cam, pattern, 20);
	const Detector detector(pattern, searchOptions());
	const TrackedRun run = runTracked(pattern, frames);

	double sumTracked = 0.0, sumSearched = 0.0;
	int n = 0, searchedFound = 0;
	for (size_t i = 0; i < frames.size(); ++i) {
		const Detection s = detector.detect(frames[i].image);
		searchedFound += s.found;
		const Detection &t = run.detections[i];
		if (!t.tracked || !s.found)
			continue;
		const double et = rmsError(t.corners, frames[i].truth), es = rmsError(s.corners, frames[i].truth);
		sumTracked += et * et;
		sumSearched += es * es;
		++n;
	}
	const double rmsTracked = std::sqrt(sumTracked / n), rmsSearched = std::sqrt(sumSearched / n);
	std::printf("hand-held 640x480, %zu frames: followed %d, searched and found %d; corner RMS vs truth on the %d "
		    "frames both found: followed %.4f px, searched %.4f px (ratio %.3f)\n",
		    frames.size(), run.tracked, searchedFound, n, rmsTracked, rmsSearched, rmsTracked / rmsSearched);
	ASSERT_GE(n, static_cast<int>(frames.size()) * 8 / 10);
	EXPECT_LE(rmsTracked, 1.05 * rmsSearched);
	EXPECT_GE(run.tracked, static_cast<int>(frames.size()) * 9 / 10);
}

namespace {

// Covers the board's corners of columns p >= fromCol (and a little around
// them) with a flat patch of grey `level`: a hand or an object in front of it.
void occlude(SeqFrame *f, int cols, int fromCol, int level)
{
	std::vector<cv::Point> covered;
	for (size_t k = 0; k < f->truth.size(); ++k)
		if (static_cast<int>(k) % cols >= fromCol)
			covered.emplace_back(f->truth[k]);
	const cv::Rect box = cv::boundingRect(covered);
	f->covered = cv::Rect(box.x - 8, box.y - 8, box.width + 16, box.height + 16);
	cv::rectangle(f->image, f->covered, cv::Scalar(level), cv::FILLED);
	f->occluded = true;
}

// Small steps from `from` to `to` (n frames), motion-blurred.
void walk(const Draw &draw, const RtCamBoard &from, const RtCamBoard &to, int n, std::vector<SeqFrame> *frames)
{
	for (int i = 1; i <= n; ++i) {
		const RtCamBoard a = lerpPose(from, to, (i - 0.5) / n), b = lerpPose(from, to, static_cast<double>(i) / n);
		const RenderedView rv = draw(b, 500 + frames->size(), &a);
		frames->push_back({ rv.image, rv.corners, rv.cornersInside, false, false, {} });
	}
}

// A session that tries to make the tracker keep a wrong board: jumps by whole
// squares (the corners land on other saddles of the same board) and by several,
// a hand over part of the board (background grey, dark), the board leaving the
// image sideways and coming back.
std::vector<SeqFrame> adversarialSequence(const CameraModel &cam, const PatternSpec &pattern, int restAtEnd = 0)
{
	const Renderer renderer(cam, handHeldLook());
	const std::optional<BoardImage> texture =
		pattern.isCharuco() ? std::optional<BoardImage>(drawBoard(pattern, 96)) : std::nullopt;
	const Draw draw = [&](const RtCamBoard &at, uint64_t seed, const RtCamBoard *end) {
		return texture ? renderer.renderTexture(*texture, pattern, at, seed, end) : renderer.render(pattern, at, seed, end);
	};
	const double sq = pattern.squareSize;
	RtCamBoard pose;
	pose.rvec = cv::Vec3d(0.25, -0.2, 0.05);
	pose.tvec = cv::Vec3d(-0.1, -0.06, 0.42);
	std::vector<SeqFrame> frames;
	auto still = [&](const RtCamBoard &at, bool jump) {
		const RenderedView rv = draw(at, 500 + frames.size(), nullptr);
		frames.push_back({ rv.image, rv.corners, rv.cornersInside, false, jump, {} });
	};
	still(pose, false);
	const double jumps[][2] = { { 1, 0 }, { 0, 1 }, { 1, 1 }, { -2, 0 }, { 0, -1 }, { -1, -1 }, { 3.4, 0.6 },
				    { -3.4, -0.6 } };
	for (const auto &j : jumps) {
		const RtCamBoard next = shiftedOnBoard(pose, j[0], j[1], sq);
		still(next, true);
		walk(draw, next, shiftedOnBoard(next, 0.05, 0.05, sq), 3, &frames);
		pose = shiftedOnBoard(next, 0.05, 0.05, sq);
	}
	const int hands[][2] = { { 6, 128 }, { 6, 30 }, { 8, 200 }, { 4, 128 } };
	for (const auto &h : hands) {
		walk(draw, pose, shiftedOnBoard(pose, 0.05, 0.0, sq), 3, &frames);
		pose = shiftedOnBoard(pose, 0.05, 0.0, sq);
		for (int i = 0; i < 2; ++i) {
			still(pose, false);
			occlude(&frames.back(), pattern.cols, h[0], h[1]);
		}
	}
	// Out of the image's right side by about five squares, and back.
	RtCamBoard out = pose;
	out.tvec[0] += 0.35;
	walk(draw, pose, out, 30, &frames);
	walk(draw, out, pose, 30, &frames);
	for (int i = 0; i < restAtEnd; ++i)
		still(pose, false);
	return frames;
}

} // namespace

// No corner kept by following is farther than 0.5 px from the truth; jumps and
// occluded frames are never followed; a board not wholly in view is not found;
// the board is followed again once it is back in view.
TEST(BoardTracking, NeverKeepsAWrongBoard)
{
	const CameraModel cam = camera640();
	const PatternSpec pattern = board96();
	const std::vector<SeqFrame> frames = adversarialSequence(cam, pattern);
	// The fast stage alone: adaptive thresholds spend seconds on a board partly out of view.
	DetectorOptions fast = searchOptions();
	fast.adaptiveThreshold = fast.fallbackToSB = false;
	const TrackedRun run = runTracked(pattern, frames, fast);
	int jumps = 0, occluded = 0, outside = 0, trackedAfterReturn = 0;
	double worst = 0.0;
	for (size_t i = 0; i < frames.size(); ++i) {
		const Detection &d = run.detections[i];
		const SeqFrame &f = frames[i];
		jumps += f.jump;
		occluded += f.occluded;
		outside += !f.inside;
		if (d.tracked) {
			worst = std::max(worst, worstError(d.corners, f.truth));
			EXPECT_LE(worstError(d.corners, f.truth), 0.5) << "frame " << i;
		}
		EXPECT_FALSE(f.jump && d.tracked) << "frame " << i << " followed across a jump";
		EXPECT_FALSE(f.occluded && d.tracked) << "frame " << i << " followed under an occluder";
		EXPECT_FALSE(!f.inside && d.found) << "frame " << i << " found with the board out of view";
		if (d.found && !d.tracked) {
			EXPECT_LE(worstError(d.corners, f.truth), 0.5) << "frame " << i << " (searched)";
		}
		trackedAfterReturn += i + 10 >= frames.size() && d.tracked;
	}
	std::printf("%zu frames (%d jumps, %d occluded, %d with the board partly out of view): followed %d, worst "
		    "followed corner %.3f px from the truth\n",
		    frames.size(), jumps, occluded, outside, run.tracked, worst);
	EXPECT_GE(outside, 10);
	EXPECT_GE(trackedAfterReturn, 8);
	EXPECT_GE(run.tracked, static_cast<int>(frames.size()) / 2);
}

// A board held still (new sensor noise each frame) is followed on every frame
// after the first, to where the search puts its corners.
TEST(BoardTracking, StillBoardIsFollowed)
{
	const CameraModel cam = camera640();
	const PatternSpec pattern = board96();
	const Renderer renderer(cam, handHeldLook());
	const RtCamBoard pose = generatePoses(cam, pattern, 1, 5).at(0);
	std::vector<SeqFrame> frames;
	for (int i = 0; i < 8; ++i) {
		const RenderedView rv = renderer.render(pattern, pose, 900 + i);
		frames.push_back({ rv.image, rv.corners, rv.cornersInside, false, false, {} });
	}
	const TrackedRun run = runTracked(pattern, frames);
	const Detector detector(pattern, searchOptions());
	EXPECT_FALSE(run.detections[0].tracked);
	double worstFromSearch = 0.0;
	for (size_t i = 1; i < frames.size(); ++i) {
		const Detection &t = run.detections[i];
		ASSERT_TRUE(t.tracked) << "frame " << i;
		const Detection s = detector.detect(frames[i].image);
		ASSERT_TRUE(s.found);
		worstFromSearch = std::max(worstFromSearch, worstError(t.corners, s.corners));
	}
	std::printf("still board: followed %d of %zu frames, at most %.4f px from the search's corners\n", run.tracked,
		    frames.size(), worstFromSearch);
	EXPECT_LE(worstFromSearch, 0.04);
}

// An AprilGrid is searched in every frame: its outer tag corners have no
// black square beyond them to refine as a junction, so the tracker takes none
// of its views to follow.
TEST(BoardTracking, AprilgridIsNeverFollowed)
{
	const CameraModel cam = camera640();
	std::string error;
	const auto pattern = PatternSpec::parse("aprilgrid:4x3:0.04:0.3", &error);
	ASSERT_TRUE(pattern) << error;
	const Renderer renderer(cam, handHeldLook());
	RtCamBoard pose;
	pose.rvec = cv::Vec3d(0.1, -0.05, 0.02);
	pose.tvec = cv::Vec3d(-0.1, -0.07, 0.35);
	const Detector detector(*pattern, searchOptions());
	BoardTracker tracker(*pattern, searchOptions(), followEveryBoard());
	for (uint64_t i = 0; i < 3; ++i) {
		const RenderedView rv = renderer.render(*pattern, pose, 900 + i);
		Detection d = detector.detect(rv.image);
		d.sequence = i;
		ASSERT_TRUE(d.found) << "frame " << i;
		tracker.update(rv.image, d);
		EXPECT_FALSE(tracker.following());
		EXPECT_FALSE(tracker.track(rv.image, i + 1).found);
	}
}

namespace {

// The gate's ChArUco board: the 9x6 chessboard's corners and squares.
PatternSpec charuco107()
{
	std::string error;
	return *PatternSpec::parse("charuco:10x7:0.025:0.015:DICT_4X4_50", &error);
}

// A frame's corners by id: the RMS and the worst distance from the truth.
void idErrors(const Detection &d, const std::vector<cv::Point2f> &truth, double *sumSq, double *worst)
{
	for (size_t i = 0; i < d.ids.size(); ++i) {
		const double e = cv::norm(d.corners[i] - truth[static_cast<size_t>(d.ids[i])]);
		*sumSq += e * e;
		*worst = std::max(*worst, e);
	}
}

// A hand-held ChArUco board (rendered as a texture, as the gate's sessions):
// between informative poses, some of them partly out of view (ChArUco's
// partial views), steps of a few px a frame with their motion blur.
std::vector<SeqFrame> charucoHandHeld(const CameraModel &cam, const PatternSpec &pattern, int framesPerLeg)
{
	RenderOptions ro = handHeldLook();
	const Renderer renderer(cam, ro);
	const BoardImage texture = drawBoard(pattern, 96);
	PoseSetOptions po;
	po.maxTiltDeg = 35.0;
	std::vector<RtCamBoard> anchors = generatePoses(cam, pattern, 5, 11, po);
	// Two of them pushed towards the image's sides: a part of the board out of view.
	anchors[1].tvec[0] += 0.3 * anchors[1].tvec[2];
	anchors[3].tvec[1] -= 0.28 * anchors[3].tvec[2];
	cv::RNG rng(5);
	std::vector<SeqFrame> frames;
	for (size_t leg = 0; leg + 1 < anchors.size(); ++leg)
		for (int i = 0; i < framesPerLeg; ++i) {
			const double s0 = static_cast<double>(i) / framesPerLeg, s1 = (i + 1.0) / framesPerLeg;
			RtCamBoard a = lerpPose(anchors[leg], anchors[leg + 1], s0);
			RtCamBoard b = lerpPose(anchors[leg], anchors[leg + 1], 0.5 * (s0 + s1));
			for (int j = 0; j < 3; ++j) {
				a.tvec[j] += rng.gaussian(0.0003);
				b.tvec[j] += rng.gaussian(0.0003);
			}
			const RenderedView rv = renderer.renderTexture(texture, pattern, a, 100 + frames.size(), &b);
			frames.push_back({ rv.image, rv.corners, rv.cornersInside, false, false, {} });
		}
	return frames;
}

} // namespace

// A ChArUco board followed by ids: its corners as accurate as the search's on
// the same frames (within 5 % RMS against the truth), as many a frame as the
// search finds (the ids the grid predicts are tried too: a board followed only
// by the ids found before keeps fewer), none of them far from its id's truth,
// and most frames followed.
TEST(BoardTracking, CharucoHandHeldCornersAsAccurateAsTheSearch)
{
	const CameraModel cam = camera640();
	const PatternSpec pattern = charuco107();
	const std::vector<SeqFrame> frames = charucoHandHeld(cam, pattern, 28);
	const Detector detector(pattern, searchOptions());
	const TrackedRun run = runTracked(pattern, frames);

	double sumTracked = 0.0, sumSearched = 0.0, worst = 0.0, worstSearched = 0.0;
	int n = 0, searchedFound = 0, partial = 0;
	size_t cornersTracked = 0, cornersSearched = 0, nTracked = 0, nSearched = 0;
	for (size_t i = 0; i < frames.size(); ++i) {
		const Detection s = detector.detect(frames[i].image);
		searchedFound += s.found;
		partial += !frames[i].inside;
		const Detection &t = run.detections[i];
		if (t.tracked) {
			double ignored = 0.0;
			idErrors(t, frames[i].truth, &ignored, &worst);
		}
		if (!t.tracked || !s.found)
			continue;
		double ignored = 0.0;
		idErrors(t, frames[i].truth, &sumTracked, &ignored);
		idErrors(s, frames[i].truth, &sumSearched, &worstSearched);
		nTracked += t.ids.size();
		nSearched += s.ids.size();
		cornersTracked += t.ids.size();
		cornersSearched += s.ids.size();
		++n;
	}
	const double rmsTracked = std::sqrt(sumTracked / nTracked), rmsSearched = std::sqrt(sumSearched / nSearched);
	const double perTracked = static_cast<double>(cornersTracked) / n, perSearched = static_cast<double>(cornersSearched) / n;
	std::printf("ChArUco hand-held 640x480, %zu frames (%d partly out of view): followed %d, searched and found %d; "
		    "on the %d frames both found: corners a frame followed %.2f, searched %.2f; RMS vs truth followed "
		    "%.4f px, searched %.4f px (ratio %.3f); worst followed (on every frame followed) %.3f px, searched %.3f px\n",
		    frames.size(), partial, run.tracked, searchedFound, n, perTracked, perSearched, rmsTracked, rmsSearched,
		    rmsTracked / rmsSearched, worst, worstSearched);
	ASSERT_GE(n, static_cast<int>(frames.size()) * 7 / 10);
	EXPECT_GE(partial, 8);
	EXPECT_LE(rmsTracked, 1.05 * rmsSearched);
	EXPECT_GE(perTracked, perSearched - 0.25);
	EXPECT_LE(worst, 0.5);
	EXPECT_GE(run.tracked, static_cast<int>(frames.size()) * 8 / 10);
}

// The ChArUco board on the session that tries to make the tracker keep a wrong
// board (jumps by whole squares and more, occluders, the board leaving the
// image and coming back): every corner followed is its id's (within 0.5 px of
// its truth), none under an occluder, no jump followed; the board partly out
// of view is followed as a partial view, and again once back in view.
TEST(BoardTracking, CharucoNeverKeepsAWrongCorner)
{
	const CameraModel cam = camera640();
	const PatternSpec pattern = charuco107();
	// At the end the board comes to rest: a ChArUco board's search reads no
	// marker in the blur of the way back.
	const std::vector<SeqFrame> frames = adversarialSequence(cam, pattern, 12);
	const TrackedRun run = runTracked(pattern, frames);
	int jumps = 0, occluded = 0, outside = 0, followedOutside = 0, followedOccluded = 0, trackedAfterReturn = 0;
	double worst = 0.0;
	for (size_t i = 0; i < frames.size(); ++i) {
		const Detection &d = run.detections[i];
		const SeqFrame &f = frames[i];
		jumps += f.jump;
		occluded += f.occluded;
		outside += !f.inside;
		double ignored = 0.0, w = 0.0;
		idErrors(d, f.truth, &ignored, &w);
		if (d.tracked) {
			worst = std::max(worst, w);
			EXPECT_LE(w, 0.5) << "frame " << i << ": a corner followed onto another's place";
			followedOutside += !f.inside;
			followedOccluded += f.occluded;
			for (const cv::Point2f &c : d.corners)
				EXPECT_FALSE(f.covered.contains(cv::Point(c))) << "frame " << i << ": a corner under the occluder";
		} else if (d.found) {
			EXPECT_LE(w, 0.5) << "frame " << i << " (searched)";
		}
		EXPECT_FALSE(f.jump && d.tracked) << "frame " << i << " followed across a jump";
		trackedAfterReturn += i + 10 >= frames.size() && d.tracked;
	}
	std::printf("ChArUco: %zu frames (%d jumps, %d occluded, %d with the board partly out of view): followed %d "
		    "(%d occluded, %d partly out of view), worst followed corner %.3f px from its truth\n",
		    frames.size(), jumps, occluded, outside, run.tracked, followedOccluded, followedOutside, worst);
	EXPECT_GE(outside, 10);
	EXPECT_GE(followedOutside, outside / 2);
	EXPECT_GE(trackedAfterReturn, 8);
	EXPECT_GE(run.tracked, static_cast<int>(frames.size()) / 2);
}

// A ChArUco board held still, partly out of view, is followed on every frame
// after the first, with the search's corners (the same ids), to within 0.04 px
// of where it puts them: the windows, short of the markers, are placed from the
// prediction rather than the markers' homographies, and a window a pixel
// smaller moves a corner by a hundredth or two (the chessboard's: 0.02).
TEST(BoardTracking, CharucoStillBoardIsFollowed)
{
	const CameraModel cam = camera640();
	const PatternSpec pattern = charuco107();
	const Renderer renderer(cam, handHeldLook());
	const BoardImage texture = drawBoard(pattern, 96);
	RtCamBoard pose = generatePoses(cam, pattern, 1, 5).at(0);
	pose.tvec[0] += 0.45 * pose.tvec[2]; // partly out of view
	std::vector<SeqFrame> frames;
	for (int i = 0; i < 8; ++i) {
		const RenderedView rv = renderer.renderTexture(texture, pattern, pose, 900 + i);
		frames.push_back({ rv.image, rv.corners, rv.cornersInside, false, false, {} });
	}
	ASSERT_FALSE(frames[0].inside);
	const TrackedRun run = runTracked(pattern, frames);
	const Detector detector(pattern, searchOptions());
	EXPECT_FALSE(run.detections[0].tracked);
	double worstFromSearch = 0.0;
	for (size_t i = 1; i < frames.size(); ++i) {
		const Detection &t = run.detections[i];
		ASSERT_TRUE(t.tracked) << "frame " << i;
		const Detection s = detector.detect(frames[i].image);
		ASSERT_TRUE(s.found);
		EXPECT_EQ(t.ids, s.ids) << "frame " << i;
		if (t.ids == s.ids)
			worstFromSearch = std::max(worstFromSearch, worstError(t.corners, s.corners));
	}
	std::printf("ChArUco still board, partly out of view: followed %d of %zu frames with %zu corners, at most %.4f px "
		    "from the search's\n",
		    run.tracked, frames.size(), run.detections.back().ids.size(), worstFromSearch);
	EXPECT_LE(worstFromSearch, 0.04);

	// By default (TrackerOptions::charuco off) the same board is searched in every frame.
	BoardTracker byDefault(pattern, searchOptions());
	Detection first = detector.detect(frames[0].image);
	ASSERT_TRUE(first.found);
	first.sequence = 0;
	byDefault.update(frames[0].image, first);
	EXPECT_FALSE(byDefault.following());
	EXPECT_FALSE(byDefault.track(frames[1].image, 1).found);
}
