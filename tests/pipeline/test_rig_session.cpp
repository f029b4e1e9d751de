// The live rig session: still detections of two cameras offered with their
// capture times, paired within the sync tolerance, kept when they are no
// duplicates, solved jointly, journaled and reloaded after a restart.
#include <atomic>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <random>

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

#include "assessment.h"
#include "rig_session.h"
#include "uncertainty.h"

using namespace calibd;

namespace {

constexpr int64_t kMs = 1000000;

PatternSpec board()
{
	PatternSpec p;
	p.cols = 9;
	p.rows = 6;
	p.squareSize = 0.03;
	return p;
}

CameraModel camera(double fx, double cx)
{
	return CameraModel::fromOpenCv(LensKind::OpenCv5, { fx, 0, cx, 0, fx + 1.0, 240.0, 0, 0, 1 },
				       { -0.1, 0.02, 0.0, 0.0, 0.0 }, { 640, 480 });
}

// Two cameras 10 cm apart, the right one turned 2 degrees about y.
struct Rig {
	CameraModel left = camera(520.0, 321.0), right = camera(530.0, 318.0);
	RtCamBoard rightFromLeft{ { 0.0, 0.035, 0.0 }, { -0.10, 0.002, 0.001 } };
};

// The board at instant i, in the left camera's frame: in front of both, turned.
RtCamBoard boardPose(int i)
{
	const double a = 0.35 * std::sin(1.3 * i), b = 0.35 * std::cos(0.9 * i);
	return { { a, b, 0.1 * std::sin(0.5 * i) }, { -0.17 + 0.05 * std::sin(0.7 * i), -0.08 + 0.03 * std::cos(1.1 * i),
						       0.55 + 0.1 * std::sin(0.3 * i) } };
}

Detection detectionOf(const CameraModel &m, const RtCamBoard &pose, int64_t t, uint32_t seed)
{
	Detection d;
	std::vector<cv::Point2d> px;
	EXPECT_TRUE(projectBoard(m, pose, board().boardPoints(), &px));
	std::mt19937 rng(seed);
	std::normal_distribution<double> noise(0.0, 0.1);
	for (const auto &p : px)
		d.corners.emplace_back(float(p.x + noise(rng)), float(p.y + noise(rng)));
	d.found = true;
	d.failure = Detection::Failure::None;
	d.imageSize = m.imageSize;
	d.timestampNs = t;
	d.frameName = "f" + std::to_string(t / kMs);
	return d;
}

Calibration calibrationOf(const CameraModel &m)
{
	Calibration c;
	c.model = m;
	c.summary.usable = true;
	return c;
}

RigConfig config(const std::string &stateDir)
{
	RigConfig c;
	c.name = "front";
	c.cameras = { "left", "right" };
	c.pattern = board();
	c.stateDir = stateDir;
	c.saveWhenDone = false;
	return c;
}

// Offers `n` instants, the right camera 3 ms after the left, each board twice
// (a duplicate), and a frame of the left camera alone in between.
void offerInstants(RigSession *s, const Rig &rig, int n)
{
	for (int i = 0; i < n; ++i) {
		const RtCamBoard b = boardPose(i);
		const RtCamBoard inRight = composePoses(rig.rightFromLeft, b);
		for (int copy = 0; copy < 2; ++copy) {
			const int64_t t = (i * 1000 + copy * 33) * kMs;
			s->offer(0, detectionOf(rig.left, b, t, 2 * i + copy));
			s->offer(1, detectionOf(rig.right, inRight, t + 3 * kMs, 1000 + 2 * i + copy));
		}
		s->offer(0, detectionOf(rig.left, b, (i * 1000 + 500) * kMs, 7));
	}
	s->finish();
}

std::string tempDir()
{
	char tmpl[] = "/tmp/calibd-rig-XXXXXX";
	return mkdtemp(tmpl);
}

} // namespace

TEST(RigSession, PairsKeepsAndSolvesTheRig)
{
	const Rig rig;
	const std::string dir = tempDir();
	RigSession s(config(dir), [&](size_t c) { return calibrationOf(c ? rig.right : rig.left); }, nullptr);
	std::string error;
	ASSERT_EQ(s.start(&error), 0) << error;
	offerInstants(&s, rig, 10);
	const RigStatus st = s.status();
	EXPECT_EQ(st.instants, 10u);
	EXPECT_EQ(st.duplicates, 10u); // each board's second frame
	EXPECT_EQ(st.cameras[0].offered, 30u);
	EXPECT_EQ(st.cameras[0].unpaired, 10u); // the left camera's lone frames
	EXPECT_EQ(st.cameras[1].unpaired, 0u);
	ASSERT_TRUE(st.rms.has_value()) << st.message;
	EXPECT_LT(*st.rms, 0.2);
	const auto cal = s.calibration();
	ASSERT_TRUE(cal.has_value());
	EXPECT_LT(cv::norm(cal->rtCamRef[1].tvec - rig.rightFromLeft.tvec), 0.002);
	EXPECT_LT(cv::norm(cal->rtCamRef[1].rvec - rig.rightFromLeft.rvec), 0.002);
	EXPECT_TRUE(st.cameras[1].posed);
	EXPECT_GT(st.cameras[1].projectionSigmaPx, 0.0);
	EXPECT_NEAR(st.cameras[1].baselineM, cv::norm(rig.rightFromLeft.tvec), 0.002);
	EXPECT_TRUE(st.persistError.empty()) << st.persistError;

	// A restart loads every kept instant from the journal; discard and reset reach it too.
	s.shutdown();
	RigSession again(config(dir), [&](size_t c) { return calibrationOf(c ? rig.right : rig.left); }, nullptr);
	ASSERT_EQ(again.start(&error), 0);
	again.finish();
	ASSERT_EQ(again.instants().size(), 10u);
	EXPECT_TRUE(again.calibration().has_value());
	EXPECT_TRUE(again.discard(again.instants()[3].id));
	EXPECT_FALSE(again.discard(9999));
	again.finish();
	again.shutdown();
	RigSession third(config(dir), [&](size_t c) { return calibrationOf(c ? rig.right : rig.left); }, nullptr);
	ASSERT_EQ(third.start(&error), 0);
	EXPECT_EQ(third.instants().size(), 9u);
	third.reset();
	third.finish();
	third.shutdown();
	std::ifstream journal(dir + "/rig-front.jsonl");
	std::string line;
	EXPECT_FALSE(std::getline(journal, line) && !line.empty()) << "the journal still holds " << line;
	std::filesystem::remove_all(dir);
}

// Until every camera has its own calibration the rig waits and says for whom;
// a torn last journal line (kill -9 during an append) is dropped, the rest kept.
TEST(RigSession, WaitsForTheCamerasAndSurvivesATornJournal)
{
	const Rig rig;
	const std::string dir = tempDir();
	std::atomic<bool> rightCalibrated = false;
	RigSession s(config(dir),
		     [&](size_t c) -> std::optional<Calibration> {
			     if (c == 1 && !rightCalibrated)
				     return std::nullopt;
			     return calibrationOf(c ? rig.right : rig.left);
		     },
		     nullptr);
	std::string error;
	ASSERT_EQ(s.start(&error), 0);
	offerInstants(&s, rig, 4);
	RigStatus st = s.status();
	EXPECT_EQ(st.state, RigStatus::State::Waiting);
	EXPECT_NE(st.message.find("right"), std::string::npos) << st.message;
	EXPECT_EQ(st.instants, 4u);
	rightCalibrated = true;
	s.finish();
	st = s.status();
	EXPECT_EQ(st.state, RigStatus::State::Collecting) << st.message; // 4 of at least 6
	EXPECT_NE(st.guidance.find("left and right"), std::string::npos) << st.guidance;
	s.shutdown();
	{
		std::ofstream torn(dir + "/rig-front.jsonl", std::ios::app);
		torn << "{\"id\":77,\"t\":5,\"views\":[{\"camera\":\"left\",\"fra";
	}
	RigSession again(config(dir), [&](size_t c) { return calibrationOf(c ? rig.right : rig.left); }, nullptr);
	ASSERT_EQ(again.start(&error), 0);
	again.finish();
	EXPECT_EQ(again.instants().size(), 4u);
	again.shutdown();
	std::filesystem::remove_all(dir);
}

// Clocks that never pair: the right camera's frames 20 ms after the left's,
// the tolerance 8 ms. No instant, every frame unpaired, and the status says
// how far apart the frames were.
TEST(RigSession, ClocksThatNeverPairAreNamedInTheStatus)
{
	const Rig rig;
	RigSession s(config(""), [&](size_t c) { return calibrationOf(c ? rig.right : rig.left); }, nullptr);
	std::string error;
	ASSERT_EQ(s.start(&error), 0);
	for (int i = 0; i < 8; ++i) {
		const RtCamBoard b = boardPose(i);
		s.offer(0, detectionOf(rig.left, b, i * 100 * kMs, i));
		s.offer(1, detectionOf(rig.right, composePoses(rig.rightFromLeft, b), i * 100 * kMs + 20 * kMs, 50 + i));
	}
	s.finish();
	const RigStatus st = s.status();
	EXPECT_EQ(st.instants, 0u);
	EXPECT_EQ(st.cameras[0].unpaired, 8u);
	EXPECT_EQ(st.cameras[1].unpaired, 8u);
	EXPECT_NE(st.message.find("20.0 ms apart"), std::string::npos) << st.message;
}

namespace {

// A board whose centre is at (x, y, z) in the left camera's frame, turned by
// small angles: every instant on the left half of the left camera's picture.
RtCamBoard boardCentredAt(double x, double y, double z, double ax, double ay)
{
	const PatternSpec p = board();
	return boardPoseAt(p, { x, y, z }, ax, ay);
}

bool insidePicture(const std::vector<cv::Point2d> &px, cv::Size size)
{
	for (const auto &p : px)
		if (!(p.x >= 0 && p.y >= 0 && p.x <= size.width - 1 && p.y <= size.height - 1))
			return false;
	return !px.empty();
}

bool onABoard(const cv::Point2d &p, const std::vector<std::vector<cv::Point2f>> &boards)
{
	for (const auto &b : boards) {
		std::vector<cv::Point2f> hull;
		cv::convexHull(b, hull);
		if (cv::pointPolygonTest(hull, cv::Point2f(p), false) >= 0)
			return true;
	}
	return false;
}

} // namespace

// Every kept instant on the left of the left camera's picture: the target the
// guidance asks for is seen whole by both cameras (its outline in each is the
// board at that pose projected through the true rig), its centre lies on no
// kept board in either picture, and it is predicted to lower the right
// camera's pose sigma.
TEST(RigSession, GuidanceAsksForABoardBothSeeWhereNoInstantWasKept)
{
	const Rig rig;
	RigConfig cfg = config("");
	cfg.stop.minInstants = 20; // still collecting after the 8 below
	RigSession s(cfg, [&](size_t c) { return calibrationOf(c ? rig.right : rig.left); }, nullptr);
	std::string error;
	ASSERT_EQ(s.start(&error), 0) << error;
	std::vector<std::vector<cv::Point2f>> leftBoards, rightBoards;
	for (int i = 0; i < 8; ++i) {
		const RtCamBoard b = boardCentredAt(-0.07 - 0.01 * (i % 3), 0.03 * std::sin(1.7 * i),
						    0.6 + 0.02 * std::cos(1.1 * i), 12.0 * std::sin(0.9 * i),
						    12.0 * std::cos(1.3 * i));
		const int64_t t = i * 1000 * kMs;
		const Detection l = detectionOf(rig.left, b, t, 3 * i), r = detectionOf(rig.right, composePoses(rig.rightFromLeft, b),
											  t + 2 * kMs, 3 * i + 1);
		leftBoards.push_back(l.corners);
		rightBoards.push_back(r.corners);
		s.offer(0, l);
		s.offer(1, r);
	}
	s.finish();
	const RigStatus st = s.status();
	ASSERT_EQ(st.instants, 8u);
	ASSERT_EQ(st.state, RigStatus::State::Collecting) << st.message;
	ASSERT_TRUE(st.target.valid) << st.guidance;
	EXPECT_EQ(st.target.camera, 1u);
	for (size_t c = 0; c < 2; ++c)
		EXPECT_EQ(st.cameras[c].keptOutlines.size(), 8u);

	const std::vector<cv::Point2d> &inLeft = st.cameras[0].targetOutline, &inRight = st.cameras[1].targetOutline;
	ASSERT_EQ(inLeft.size(), 4u);
	ASSERT_EQ(inRight.size(), 4u);
	EXPECT_TRUE(insidePicture(inLeft, rig.left.imageSize));
	EXPECT_TRUE(insidePicture(inRight, rig.right.imageSize));
	const auto trueLeft = boardOutline(board(), rig.left, st.target.rtRefBoard);
	const auto trueRight = boardOutline(board(), rig.right, composePoses(rig.rightFromLeft, st.target.rtRefBoard));
	ASSERT_EQ(trueRight.size(), 4u);
	// Within what the solve's intrinsics, fitted on boards away from there, allow:
	// the two cameras' outlines are ~70 px apart, an outline through the wrong camera's pose further.
	for (size_t k = 0; k < 4; ++k) {
		EXPECT_LT(cv::norm(inLeft[k] - trueLeft[k]), 5.0) << k;
		EXPECT_LT(cv::norm(inRight[k] - trueRight[k]), 5.0) << k;
	}
	const cv::Point2d centreLeft = (inLeft[0] + inLeft[1] + inLeft[2] + inLeft[3]) / 4.0;
	const cv::Point2d centreRight = (inRight[0] + inRight[1] + inRight[2] + inRight[3]) / 4.0;
	EXPECT_FALSE(onABoard(centreLeft, leftBoards)) << centreLeft;
	EXPECT_FALSE(onABoard(centreRight, rightBoards)) << centreRight;
	EXPECT_GT(st.target.sigmaPx, 0.0);
	EXPECT_GT(st.target.predictedSigmaPx, 0.0);
	EXPECT_LT(st.target.predictedSigmaPx, st.target.sigmaPx);
	EXPECT_NE(st.guidance.find("where left and right both see it, in the " + st.target.region), std::string::npos)
		<< st.guidance;
	std::printf("target: %s (left centre %.0f,%.0f; right %.0f,%.0f); right's pose %.4f -> %.4f px\n",
		    st.guidance.c_str(), centreLeft.x, centreLeft.y, centreRight.x, centreRight.y, st.target.sigmaPx,
		    st.target.predictedSigmaPx);
}
