// The pose gate: quality checks, the reason vocabulary, coverage novelty before
// an estimate and information gain after.

#include <gtest/gtest.h>

#include <set>

#include "../gate/synthetic_views.h"
#include "pose_gate.h"

using namespace calibd;
using namespace calibd::testing;

namespace {

// Nine kept views: centre, edges and three of the four image corners (not
// the bottom-right), tilted.
void nineViewsButTheBottomRight(const CameraModel &m, const PatternSpec &p, std::vector<RtCamBoard> *poses,
				std::vector<View> *kept)
{
	const int dirs[][2] = { { 0, 0 }, { -1, -1 }, { 1, -1 }, { -1, 1 }, { 0, -1 }, { 0, 1 }, { -1, 0 }, { 1, 0 }, { 0, 0 } };
	const double tilts[][2] = { { 0, 0 }, { 30, 0 }, { -30, 0 }, { 0, 35 }, { 0, -35 }, { 20, 20 }, { -20, 25 },
				    { 25, -20 }, { -30, -30 } };
	for (int i = 0; i < 9; i++) {
		poses->push_back(poseReaching(m, p, dirs[i][0], dirs[i][1], 0.4, tilts[i][0], tilts[i][1]));
		kept->push_back(viewOf(cornersAt(m, p, poses->back()), m.imageSize, i, "v" + std::to_string(i)));
	}
}


GateOptions gainOnly()
{
	GateOptions o;
	o.acceptMissingImageCorners = false;
	return o;
}

struct Fixture : ::testing::Test {
	CameraModel m = trueCamera();
	PatternSpec p = board9x6();
	PoseGate gate{ p, GateOptions{} };
	// The information gain alone, without the image-corner rule.
	PoseGate gainGate{ p, gainOnly() };

	Detection at(const RtCamBoard &pose, uint64_t seq = 1) const
	{
		return detectionOf(cornersAt(m, p, pose), m.imageSize, seq);
	}
	static Detection shifted(Detection d, double dx, double dy, uint64_t seq)
	{
		for (auto &c : d.corners) {
			c.x += static_cast<float>(dx);
			c.y += static_cast<float>(dy);
		}
		d.sequence = seq;
		d.frameName = "f" + std::to_string(seq);
		return d;
	}
};

using PoseGateTest = Fixture;

} // namespace

TEST(GateReasons, FixedVocabulary)
{
	const std::vector<std::string> expected = { "all",	"coverage", "gain",	 "forced",   "no_board",
						    "timeout",	"partial",  "moving",	 "blurry",   "duplicate",
						    "low_gain", "off_grid", "done",	 "averaged" };
	const auto &names = gateReasonNames();
	ASSERT_EQ(names.size(), expected.size());
	std::set<std::string> unique;
	for (int i = 0; i < kGateReasonCount; i++) {
		EXPECT_EQ(names[i], expected[i]);
		EXPECT_STREQ(gateReasonName(static_cast<GateReason>(i)), expected[i].c_str());
		unique.insert(names[i]);
	}
	EXPECT_EQ(unique.size(), expected.size());
	EXPECT_TRUE(gateReasonAccepts(GateReason::Gain));
	EXPECT_FALSE(gateReasonAccepts(GateReason::Duplicate));
	// The pipeline's own two keep no new view.
	EXPECT_FALSE(gateReasonAccepts(GateReason::Done));
	EXPECT_FALSE(gateReasonAccepts(GateReason::Averaged));
}

TEST(GateOptionsTest, Validation)
{
	GateOptions o;
	std::string why;
	EXPECT_TRUE(o.isValid(&why)) << why;
	o.minGain = 1.5;
	EXPECT_FALSE(o.isValid(&why));
	o = {};
	o.quality.maxMotionPxPerFrame = 0;
	EXPECT_FALSE(o.isValid(&why));
	EXPECT_NE(why.find("motion"), std::string::npos);
	o = {};
	o.minViewsForGain = 1;
	EXPECT_FALSE(o.isValid(&why));
}

TEST_F(PoseGateTest, DetectorFailuresMapToReasons)
{
	Detection d;
	d.failure = Detection::Failure::NoBoard;
	EXPECT_EQ(gate.evaluate(d, nullptr, {}, nullptr, false).reason, "no_board");
	d.failure = Detection::Failure::Timeout;
	EXPECT_EQ(gate.evaluate(d, nullptr, {}, nullptr, false).reason, "timeout");
	d.failure = Detection::Failure::Partial;
	const GateDecision g = gate.evaluate(d, nullptr, {}, nullptr, true); // force does not rescue it
	EXPECT_EQ(g.reason, "partial");
	EXPECT_FALSE(g.accept);

	// Found, but a corner outside the image, or the wrong count.
	Detection out = at(poseAt(m, p, { 320, 240 }, 0.4, 0, 0));
	out.corners[5].x = 641;
	EXPECT_EQ(gate.evaluate(out, nullptr, {}, nullptr, false).reason, "partial");
	out.corners[5].x = std::nanf("");
	EXPECT_EQ(gate.evaluate(out, nullptr, {}, nullptr, false).reason, "partial");
	Detection few = at(poseAt(m, p, { 320, 240 }, 0.4, 0, 0));
	few.corners.resize(20);
	EXPECT_EQ(gate.evaluate(few, nullptr, {}, nullptr, false).reason, "partial");
}

TEST_F(PoseGateTest, StillnessOnVideoOnly)
{
	const Detection d = at(poseAt(m, p, { 320, 240 }, 0.4, 10, 10), 10);
	const Detection still = shifted(d, 0.3, -0.2, 9);
	const Detection moving = shifted(d, 2.0, 0.0, 9);
	EXPECT_TRUE(gate.evaluate(d, &still, {}, nullptr, false).accept);
	GateDecision g = gate.evaluate(d, &moving, {}, nullptr, false);
	EXPECT_EQ(g.reason, "moving");
	EXPECT_NE(g.detail.find("px/frame"), std::string::npos);
	// Forcing does not accept a moving board.
	EXPECT_EQ(gate.evaluate(d, &moving, {}, nullptr, true).reason, "moving");
	// Frames skipped in between: the displacement over the gap is the last
	// frame's, as a board speeding up moves most in it. 3 px over 4 frames is
	// moving (it would be 0.75 px/frame spread evenly); 0.6 px over 3 is still.
	const Detection slow = shifted(d, 3.0, 0.0, 6);
	g = gate.evaluate(d, &slow, {}, nullptr, false);
	EXPECT_EQ(g.reason, "moving");
	EXPECT_NE(g.detail.find("over the 4 frames"), std::string::npos) << g.detail;
	const Detection slower = shifted(d, 0.6, 0.0, 7);
	EXPECT_TRUE(gate.evaluate(d, &slower, {}, nullptr, false).accept);
	// A frame looked at too long before says nothing of this one's motion.
	const Detection old = shifted(d, 0.1, 0.0, 10 - kMaxStillnessGapFrames - 1);
	g = gate.evaluate(d, &old, {}, nullptr, false);
	EXPECT_EQ(g.reason, "moving");
	EXPECT_NE(g.detail.find("frames ago"), std::string::npos) << g.detail;
	const Detection recent = shifted(d, 0.1, 0.0, 10 - kMaxStillnessGapFrames);
	EXPECT_TRUE(gate.evaluate(d, &recent, {}, nullptr, false).accept);
	// No board in the previous video frame: stillness unknown, not accepted.
	Detection lost;
	lost.sequence = 9;
	EXPECT_EQ(gate.evaluate(d, &lost, {}, nullptr, false).reason, "moving");
	// Stills (no previous): no stillness check.
	EXPECT_TRUE(gate.evaluate(d, nullptr, {}, nullptr, false).accept);
}

TEST_F(PoseGateTest, BlurryAndDuplicate)
{
	Detection d = at(poseAt(m, p, { 320, 240 }, 0.4, 10, 10));
	d.sharpness = 0.1;
	EXPECT_EQ(gate.evaluate(d, nullptr, {}, nullptr, false).reason, "blurry");
	d.sharpness = 0.8;

	std::vector<View> kept = { viewOf(d.corners, m.imageSize, 7) };
	const Detection near = shifted(d, 1.5, 1.0, 2);
	GateDecision g = gate.evaluate(near, nullptr, kept, nullptr, false);
	EXPECT_EQ(g.reason, "duplicate");
	EXPECT_NE(g.detail.find("7"), std::string::npos);
	// The operator's capture overrides duplicate and gain checks.
	g = gate.evaluate(near, nullptr, kept, nullptr, true);
	EXPECT_TRUE(g.accept);
	EXPECT_EQ(g.reason, "forced");
	// Mode None accepts any complete board.
	GateOptions none;
	none.mode = GateOptions::Mode::None;
	PoseGate all(p, none);
	Detection blurry = near;
	blurry.sharpness = 0.01;
	g = all.evaluate(blurry, nullptr, kept, nullptr, false);
	EXPECT_TRUE(g.accept);
	EXPECT_EQ(g.reason, "all");
}

TEST_F(PoseGateTest, CoverageNoveltyBeforeAnEstimate)
{
	const Detection first = at(poseAt(m, p, { 320, 240 }, 0.45, 0, 0));
	GateDecision g = gate.evaluate(first, nullptr, {}, nullptr, false);
	EXPECT_TRUE(g.accept);
	EXPECT_EQ(g.reason, "coverage");
	std::vector<View> kept = { viewOf(first.corners, m.imageSize, 0) };

	// Same place and tilt, 5 px to the side: no new cells, no new tilt or size.
	const Detection same = shifted(first, 5, 0, 2);
	g = gate.evaluate(same, nullptr, kept, nullptr, false);
	EXPECT_FALSE(g.accept);
	EXPECT_EQ(g.reason, "low_gain");
	// Tilted by 40 degrees in the same place: a new tilt.
	g = gate.evaluate(at(poseAt(m, p, { 320, 240 }, 0.45, 0, 40)), nullptr, kept, nullptr, false);
	EXPECT_TRUE(g.accept) << g.detail;
	EXPECT_NE(g.detail.find("new tilt"), std::string::npos) << g.detail;
	// Moved to a corner: new cells.
	g = gate.evaluate(at(poseReaching(m, p, -1, -1, 0.45, 0, 0)), nullptr, kept, nullptr, false);
	EXPECT_TRUE(g.accept) << g.detail;
}

// What a candidate is weighed against is cached by the values it was computed
// from, not by where they are: a calibration put in the place of the one
// before, alike in all but its covariance, and kept views alike in number and
// last id but not in one view's corners, are each weighed as a fresh gate
// weighs them.
TEST_F(PoseGateTest, TheGatesCacheIsKeyedByValueNotByAddress)
{
	std::vector<RtCamBoard> poses;
	std::vector<View> kept;
	nineViewsButTheBottomRight(m, p, &poses, &kept);
	const Calibration first = calibrationFrom(m, p, poses, 0.1);
	Calibration second = first; // twice as uncertain in every direction
	for (double &c : second.covariance)
		c *= 4.0;
	for (double &sd : second.stddev)
		sd *= 2.0;
	const Detection det = at(poseReaching(m, p, 0, 0, 0.42, 3, -3));
	Calibration current = first;
	const GateDecision before = gainGate.evaluate(det, nullptr, kept, &current, false);
	current = second;
	const GateDecision after = gainGate.evaluate(det, nullptr, kept, &current, false);
	const GateDecision fresh = PoseGate(p, gainOnly()).evaluate(det, nullptr, kept, &second, false);
	ASSERT_NE(before.detail, fresh.detail) << "the two calibrations weigh the candidate alike";
	EXPECT_EQ(after.detail, fresh.detail);

	// One kept view's corners replaced (as a hold's average replaces them):
	// the bottom-right image corner is reached now.
	const Detection corner = at(poseReaching(m, p, 1, 1, 0.4, 0, -30));
	std::vector<View> moved = kept;
	moved[4].corners = cornersAt(m, p, poseReaching(m, p, 1, 1, 0.45, 20, 0));
	const GateDecision missing = gate.evaluate(corner, nullptr, kept, &current, false);
	const GateDecision reached = gate.evaluate(corner, nullptr, moved, &current, false);
	const GateDecision freshReached = PoseGate(p, GateOptions{}).evaluate(corner, nullptr, moved, &current, false);
	ASSERT_NE(missing.detail, freshReached.detail) << missing.detail;
	EXPECT_EQ(reached.detail, freshReached.detail);
	EXPECT_EQ(reached.reason, freshReached.reason);
}

TEST_F(PoseGateTest, GainAfterAnEstimate)
{
	// Nine views: centre, edges and three of the four image corners.
	std::vector<RtCamBoard> poses;
	std::vector<View> kept;
	nineViewsButTheBottomRight(m, p, &poses, &kept);
	const Calibration calib = calibrationFrom(m, p, poses, 0.1);

	// A view reaching the missing image corner lowers the worst uncertainty a lot.
	const GateDecision corner = gainGate.evaluate(at(poseReaching(m, p, 1, 1, 0.4, 0, -30)), nullptr, kept, &calib, false);
	EXPECT_TRUE(corner.accept) << corner.detail;
	EXPECT_EQ(corner.reason, "gain");
	EXPECT_GT(corner.gain, GateOptions{}.minGainStill);
	ASSERT_TRUE(corner.pose);

	// Another centred view a little apart from the first (not a duplicate) adds little.
	const GateDecision centre =
		gainGate.evaluate(at(poseReaching(m, p, 0, 0, 0.42, 3, -3)), nullptr, kept, &calib, false);
	EXPECT_LT(2.0 * centre.gain, corner.gain) << centre.detail;
	// As a still it still adds something measurable; on a stream, where a
	// better view can be waited for, it is not kept.
	EXPECT_EQ(centre.reason, centre.gain >= GateOptions{}.minGainStill ? "gain" : "low_gain") << centre.detail;
	Detection centreFrame = at(poseReaching(m, p, 0, 0, 0.42, 3, -3), 7), before = centreFrame;
	before.sequence = 6;
	EXPECT_EQ(gainGate.evaluate(centreFrame, &before, kept, &calib, false).reason, "low_gain");

	// A kept view the calibration has not used yet counts: the corner view
	// gains less once a nearly identical one (4 px apart) is waiting for the solver.
	auto withPending = kept;
	withPending.push_back(viewOf(shifted(at(poseReaching(m, p, 1, 1, 0.4, 0, -30)), -4, -1, 5).corners, m.imageSize,
				     99, "pending"));
	const GateDecision again = gainGate.evaluate(at(poseReaching(m, p, 1, 1, 0.4, 0, -30)), nullptr, withPending, &calib, false);
	EXPECT_LT(again.gain, 0.75 * corner.gain) << again.detail;
	EXPECT_EQ(again.reason == "gain", again.gain >= GateOptions{}.minGainStill);

	// The threshold is what decides.
	GateOptions strict = gainOnly();
	strict.minGainStill = 0.95;
	EXPECT_EQ(PoseGate(p, strict).evaluate(at(poseReaching(m, p, 1, 1, 0.4, 0, -30)), nullptr, kept, &calib, false).reason,
		  "low_gain");

	// An unusable calibration falls back to coverage novelty.
	Calibration unusable = calib;
	unusable.summary.usable = false;
	EXPECT_EQ(gainGate.evaluate(at(poseReaching(m, p, 1, 1, 0.4, 0, -30)), nullptr, kept, &unusable, false).reason,
		  "coverage");
}

TEST_F(PoseGateTest, OnAStreamAViewMustComeNearTheBestOneCouldAskFor)
{
	// Five views, all in the middle of the image: the image corners are
	// what is missing, and the best hypothetical view takes a lot off.
	std::vector<RtCamBoard> poses;
	std::vector<View> kept;
	const double tilts[][2] = { { 0, 0 }, { 30, 0 }, { -30, 0 }, { 0, 35 }, { 0, -35 } };
	for (int i = 0; i < 5; i++) {
		poses.push_back(poseReaching(m, p, 0, 0, 0.4, tilts[i][0], tilts[i][1]));
		kept.push_back(viewOf(cornersAt(m, p, poses.back()), m.imageSize, i, "v" + std::to_string(i)));
	}
	const Calibration calib = calibrationFrom(m, p, poses, 0.1);

	// A further view in the middle, tilted a new way, gains more than minGain...
	const Detection middle = at(poseReaching(m, p, 0, 0, 0.45, 20, 20), 10);
	Detection before = middle;
	before.sequence = 9; // the frame before, the board as still
	const GateDecision still = gainGate.evaluate(middle, nullptr, kept, &calib, false);
	ASSERT_GT(still.gain, GateOptions{}.minGain) << still.detail;
	EXPECT_EQ(still.reason, "gain") << still.detail;
	// ...but on a stream it is far from what a view in a corner would give.
	const GateDecision streamed = gainGate.evaluate(middle, &before, kept, &calib, false);
	EXPECT_EQ(streamed.reason, "low_gain") << streamed.detail;
	EXPECT_DOUBLE_EQ(streamed.gain, still.gain);

	// A view reaching an image corner is what the stream waits for.
	const Detection corner = at(poseReaching(m, p, -1, 1, 0.4, 0, 35, 0.0, 45.0), 20);
	Detection cornerBefore = corner;
	cornerBefore.sequence = 19;
	const GateDecision good = gainGate.evaluate(corner, &cornerBefore, kept, &calib, false);
	EXPECT_EQ(good.reason, "gain") << good.detail;

	// 0 turns the rule off.
	GateOptions off = gainOnly();
	off.minGainOfBest = 0.0;
	EXPECT_EQ(PoseGate(p, off).evaluate(middle, &before, kept, &calib, false).reason, "gain");
}

TEST_F(PoseGateTest, AViewOfAnImageCornerNoViewReachedIsKept)
{
	// Nine views: centre, edges and three of the four image corners (not the bottom-right).
	std::vector<RtCamBoard> poses;
	std::vector<View> kept;
	nineViewsButTheBottomRight(m, p, &poses, &kept);
	const Calibration calib = calibrationFrom(m, p, poses, 0.1);

	// A far, flat board in the bottom-right corner: on gain alone it is not
	// kept on a stream, which waits for better views...
	const RtCamBoard far = poseReaching(m, p, 1, 1, 0.9, 0, 0);
	Detection corner = at(far, 20), before = corner;
	before.sequence = 19;
	const GateDecision byGain = gainGate.evaluate(corner, &before, kept, &calib, false);
	ASSERT_EQ(byGain.reason, "low_gain") << byGain.detail;
	// ...but the stop rule needs the image corner: the gate keeps it.
	const GateDecision d = gate.evaluate(corner, &before, kept, &calib, false);
	EXPECT_TRUE(d.accept);
	EXPECT_EQ(d.reason, "coverage");
	EXPECT_NE(d.detail.find("bottom-right"), std::string::npos) << d.detail;

	// Once a kept view reaches that corner, the next one there is judged on its gain.
	auto withCorner = kept;
	withCorner.push_back(viewOf(corner.corners, m.imageSize, 9, "v9"));
	const Detection another = at(poseReaching(m, p, 1, 1, 0.85, 5, -5), 30);
	Detection anotherBefore = another;
	anotherBefore.sequence = 29;
	EXPECT_EQ(gate.evaluate(another, &anotherBefore, withCorner, &calib, false).reason, "low_gain");
	// A view in the middle reaches no image corner: the rule does not apply.
	const Detection middle = at(poseReaching(m, p, 0, 0, 0.42, 3, -3), 40);
	Detection middleBefore = middle;
	middleBefore.sequence = 39;
	EXPECT_EQ(gate.evaluate(middle, &middleBefore, kept, &calib, false).reason, "low_gain");
}

namespace {

// A ChArUco board with the 9x6 inner corners of board9x6(): 10x7 squares.
PatternSpec charuco9x6()
{
	std::string why;
	return *PatternSpec::parse("charuco:10x7:0.025:0.018:DICT_4X4_50", &why);
}

// The corners of `pose` that fall at least `marginPx` inside the image, with their ids.
Detection partialAt(const CameraModel &m, const PatternSpec &p, const RtCamBoard &pose, uint64_t seq,
		    double marginPx = 3.0)
{
	const std::vector<cv::Point2f> all = cornersAt(m, p, pose);
	Detection d = detectionOf({}, m.imageSize, seq);
	for (size_t k = 0; k < all.size(); ++k) {
		const cv::Point2f c = all[k];
		if (c.x >= marginPx && c.y >= marginPx && c.x <= m.imageSize.width - 1 - marginPx &&
		    c.y <= m.imageSize.height - 1 - marginPx) {
			d.corners.push_back(c);
			d.ids.push_back(static_cast<int>(k));
		}
	}
	return d;
}

} // namespace

// A ChArUco board half out of the bottom-right corner of the image: the part
// in view is a view (the corner the stop rule asks for), weighed by its own
// corners' information; too few corners, or corners on one line, are not.
TEST(PoseGateCharuco, KeepsAPartialViewOfAnImageCorner)
{
	const CameraModel m = trueCamera();
	const PatternSpec p = charuco9x6();
	std::vector<RtCamBoard> poses;
	std::vector<View> kept;
	nineViewsButTheBottomRight(m, p, &poses, &kept);
	const Calibration calib = calibrationFrom(m, p, poses, 0.1);

	// The board's centre near the bottom-right image corner: about a quarter of it in view.
	const RtCamBoard truth = poseAt(m, p, { 600, 440 }, 0.4, 10, -15);
	const Detection part = partialAt(m, p, truth, 20);
	ASSERT_GE(part.corners.size(), 12u);
	ASSERT_LT(part.corners.size(), 40u);
	Detection before = part;
	before.sequence = 19;

	const GateDecision d = PoseGate(p, GateOptions{}).evaluate(part, &before, kept, &calib, false);
	EXPECT_TRUE(d.accept) << d.reason << ": " << d.detail;
	EXPECT_EQ(d.reason, "coverage");
	EXPECT_NE(d.detail.find("bottom-right"), std::string::npos) << d.detail;

	// Its gain comes from its own board points: the pose found is the true one.
	const GateDecision g = PoseGate(p, gainOnly()).evaluate(part, nullptr, kept, &calib, false);
	ASSERT_TRUE(g.reason == "gain" || g.reason == "low_gain") << g.reason << ": " << g.detail;
	EXPECT_GT(g.gain, 0.0) << g.detail;
	ASSERT_TRUE(g.pose);
	EXPECT_LT(cv::norm(g.pose->tvec - truth.tvec), 1e-3);

	// The same corners of a chessboard are no view: a chessboard is whole or nothing.
	Detection chess = part;
	chess.ids.clear();
	EXPECT_EQ(PoseGate(board9x6(), GateOptions{}).evaluate(chess, &before, {}, nullptr, false).reason, "partial");

	// Fewer corners than the minimum, or all on one row of the board: partial.
	Detection few = part;
	few.corners.resize(11);
	few.ids.resize(11);
	const GateDecision f = PoseGate(p, GateOptions{}).evaluate(few, nullptr, kept, &calib, false);
	EXPECT_EQ(f.reason, "partial");
	EXPECT_NE(f.detail.find("needs 12"), std::string::npos) << f.detail;
	GateOptions six;
	six.minCharucoCorners = 6;
	EXPECT_TRUE(PoseGate(p, six).evaluate(few, nullptr, kept, &calib, false).accept);
	Detection row = partialAt(m, p, poseAt(m, p, { 320, 240 }, 0.4, 0, 0), 30);
	row.corners.resize(9); // ids 0..8: the first row of the board
	row.ids.resize(9);
	const GateDecision r = PoseGate(p, six).evaluate(row, nullptr, {}, nullptr, false);
	EXPECT_EQ(r.reason, "partial");
	EXPECT_NE(r.detail.find("one line"), std::string::npos) << r.detail;
	// Ids that do not fit the board are refused, not read out of bounds.
	Detection bad = part;
	bad.ids.back() = 54;
	EXPECT_EQ(PoseGate(p, GateOptions{}).evaluate(bad, nullptr, kept, &calib, false).reason, "partial");

	// Kept, the same part of the board again is a duplicate (compared by corner id).
	auto withPart = kept;
	View v = viewOf(part.corners, m.imageSize, 9, "v9");
	v.ids = part.ids;
	withPart.push_back(v);
	Detection again = part;
	again.corners.pop_back(); // one corner fewer found this time
	again.ids.pop_back();
	EXPECT_EQ(PoseGate(p, GateOptions{}).evaluate(again, nullptr, withPart, &calib, false).reason, "duplicate");
}
