// Pipeline in-process, with all its threads (driver, detection worker, solver,
// supervisor) on replays of the bundled images, while other threads use it the way
// the daemon's loop and its calibrate workers do. Under TSan (scripts/test.sh --tsan)
// these are the tests that look at the pipeline's locking.
#include <algorithm>
#include <atomic>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <set>
#include <sys/resource.h>
#include <thread>
#include <unistd.h>
#include <vector>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

#include "detection_pool.h"
#include "frame_source.h"
#include "intrinsics_io.h"
#include "pictures.h"
#include "pipeline.h"
#include "view_journal.h"
#include "wait_for.h"

using namespace calibd;
using namespace std::chrono_literals;
namespace fs = std::filesystem;

namespace {

class PipelineThreads : public ::testing::Test {
protected:
	void SetUp() override
	{
		char tmpl[] = "/tmp/calibd-pipeline-XXXXXX";
		ASSERT_NE(mkdtemp(tmpl), nullptr);
		dir_ = tmpl;
		// A private copy of the images: a replay camera's identity is its directory.
		fs::create_directories(dir_ / "images");
		for (const auto &e : fs::directory_iterator(CALIBD_TEST_DATA "/opencv-left"))
			if (e.path().extension() == ".jpg")
				fs::copy_file(e.path(), dir_ / "images" / e.path().filename());
	}
	void TearDown() override
	{
		std::error_code ec;
		fs::remove_all(dir_, ec);
	}

	PipelineConfig config(const std::string &query = "") const
	{
		PipelineConfig c;
		c.name = "cam";
		c.sourceUri = "replay:" + (dir_ / "images").string() + query;
		std::string error;
		c.pattern = *PatternSpec::parse("chessboard:9x6:0.025", &error);
		c.outputPath = (dir_ / "out.yaml").string();
		c.stateDir = (dir_ / "state").string();
		// Loaded and instrumented machines: give the detector room.
		c.detector.timeBudgetMs = 5000;
		return c;
	}

	// Pipeline events arrive on the pipeline's threads.
	Pipeline::EventSink sink()
	{
		return [this](const PipelineEvent &e) {
			std::lock_guard lock(eventsMutex_);
			events_.insert(e.index());
		};
	}
	template<typename Event>
	bool sawEvent()
	{
		std::lock_guard lock(eventsMutex_);
		return events_.count(PipelineEvent(Event{}).index()) > 0;
	}

	fs::path dir_;
	std::mutex eventsMutex_;
	std::set<size_t> events_; // the kinds seen (their index in PipelineEvent)
};

// Everything the control server asks of a pipeline, in a loop.
void readEverything(Pipeline &p)
{
	(void)p.state();
	(void)p.status();
	(void)p.views();
	(void)p.calibration();
	(void)p.lastError();
	(void)p.assessment();
	(void)p.counters();
	(void)p.detectMedianMs();
	(void)p.lastSolveMs();
	(void)p.healthy();
	(void)p.done();
	(void)p.snapshotPng();
}

uint64_t framesDelivered(const Pipeline &p)
{
	return p.counters().frames.delivered;
}

} // namespace

TEST_F(PipelineThreads, ReplayFinishesWhileStatusIsPolled)
{
	Pipeline p(config(), sink());
	std::atomic<bool> stop{ false };
	std::atomic<int> polls{ 0 };
	// The driver's own counters while it captures (none once it is closed).
	std::atomic<uint64_t> driverFrames{ 0 };
	std::atomic<bool> driverCountersComplete{ true };
	std::thread reader([&] {
		while (!stop) {
			readEverything(p);
			if (const auto c = p.status().sourceCounters) {
				if (!c->count("frames") || !c->count("skipped_files") || !c->count("skipped_size"))
					driverCountersComplete = false;
				driverFrames = std::max<uint64_t>(driverFrames, c->count("frames") ? c->at("frames") : 0);
			}
			polls++;
			std::this_thread::sleep_for(5ms);
		}
	});
	std::string error;
	ASSERT_EQ(p.start(true, &error), 0) << error;
	p.waitFinished();
	stop = true;
	reader.join();
	EXPECT_GT(driverFrames.load(), 0u) << "status never showed the replay driver's frame counter";
	EXPECT_TRUE(driverCountersComplete.load());
	// The finished source keeps its final figures: every frame it read reached the pipeline.
	const auto final = p.status().sourceCounters;
	ASSERT_TRUE(final.has_value());
	EXPECT_EQ(final->at("frames"), framesDelivered(p));
	EXPECT_EQ(final->at("skipped_files"), 0u);

	const Pipeline::State s = p.state();
	EXPECT_TRUE(s == Pipeline::State::Finished || s == Pipeline::State::Done) << pipelineStateName(s);
	EXPECT_GE(p.views().size(), 3u);
	const auto calib = p.calibration();
	ASSERT_TRUE(calib.has_value());
	EXPECT_LT(calib->rms, 1.0);
	EXPECT_GT(polls.load(), 0);
	EXPECT_TRUE(sawEvent<events::StateChanged>());
	EXPECT_TRUE(sawEvent<events::ViewAccepted>());
	EXPECT_TRUE(sawEvent<events::Calibrated>());
	EXPECT_TRUE(sawEvent<events::Assessed>());
	p.shutdown();
}

// Two paced cameras on one shared detection thread: both are looked at, and
// neither much more than the other (the thread takes the oldest frame first).
TEST_F(PipelineThreads, TwoCamerasShareOneDetectionThreadFairly)
{
	auto pool = std::make_shared<DetectionPool>(1);
	std::vector<std::unique_ptr<Pipeline>> cams;
	for (const char *name : { "a", "b" }) {
		PipelineConfig c = config("?fps=30&loop=1");
		c.name = name;
		c.outputPath = (dir_ / (std::string(name) + ".yaml")).string();
		c.stateDir = (dir_ / ("state-" + std::string(name))).string();
		c.detectionPool = pool;
		cams.push_back(std::make_unique<Pipeline>(c, sink()));
	}
	std::string error;
	for (auto &p : cams)
		ASSERT_EQ(p->start(true, &error), 0) << error;
	const auto processed = [&](size_t i) { return cams[i]->counters().frames.processed; };
	EXPECT_TRUE(calibd::test::waitFor([&] { return processed(0) >= 30 && processed(1) >= 30; }, 30s))
		<< processed(0) << " and " << processed(1) << " frames looked at";
	const DetectionPoolStats s = pool->stats();
	EXPECT_EQ(s.cameras, 2u);
	EXPECT_EQ(s.dedicated, 0u) << "a paced replay is no lossless source";
	EXPECT_GE(s.steps, processed(0) + processed(1));
	const double a = double(processed(0)), b = double(processed(1));
	EXPECT_GE(std::min(a, b) / std::max(a, b), 0.5) << a << " against " << b;
	for (auto &p : cams) {
		EXPECT_TRUE(p->healthy());
		p->shutdown();
	}
	EXPECT_EQ(pool->stats().cameras, 0u) << "a pipeline shut down leaves the pool";
}

// A stills camera's searches take seconds: in a shared pool it gets a thread of
// its own, so that the paced camera beside it on the pool's one thread goes on
// being looked at meanwhile, and the stills run is as it is alone.
TEST_F(PipelineThreads, AStillsCameraInASharedPoolHasAThreadOfItsOwn)
{
	auto pool = std::make_shared<DetectionPool>(1);
	PipelineConfig sc = config();
	// Stills enough to outlast a third of a second on an idle machine (the 13
	// views alone take a quarter): each copy is searched as the views are.
	const fs::path stillsDir = dir_ / "stills";
	fs::create_directories(stillsDir);
	for (int copy = 0; copy < 6; ++copy)
		for (const auto &e : fs::directory_iterator(dir_ / "images"))
			fs::copy_file(e.path(), stillsDir / (std::to_string(copy) + "-" + e.path().filename().string()));
	sc.sourceUri = "replay:" + stillsDir.string();
	sc.detectionPool = pool;
	PipelineConfig vc = config("?fps=30&loop=1");
	vc.name = "video";
	vc.outputPath = (dir_ / "video.yaml").string();
	vc.stateDir = (dir_ / "state-video").string();
	vc.detectionPool = pool;
	Pipeline video(vc, sink());
	Pipeline stills(sc, sink());
	std::string error;
	ASSERT_EQ(video.start(true, &error), 0) << error;
	ASSERT_EQ(stills.start(true, &error), 0) << error;
	EXPECT_EQ(pool->stats().dedicated, 1u);
	// While the stills are searched, the video's frames go on being looked at.
	const uint64_t before = video.counters().frames.processed;
	stills.waitFinished();
	EXPECT_GT(video.counters().frames.processed, before + 10);
	EXPECT_TRUE(video.healthy());
	const PipelineCounters c = stills.counters();
	EXPECT_EQ(c.frames.processed, c.frames.delivered) << "a lossless source loses no frame";
	EXPECT_EQ(c.frames.skipped, 0u);
	EXPECT_GE(stills.views().size(), 3u);
	ASSERT_TRUE(stills.calibration().has_value());
	EXPECT_LT(stills.calibration()->rms, 1.0);
	stills.shutdown();
	video.shutdown();
}

// The end of a paced source waits for the last solves: on a thread of its own,
// so that the shared one goes on with the other cameras.
TEST_F(PipelineThreads, AFiniteLiveSourceEndsOnAThreadOfItsOwn)
{
	auto pool = std::make_shared<DetectionPool>(1);
	PipelineConfig c = config("?fps=30");
	c.detectionPool = pool;
	Pipeline p(c, sink());
	std::string error;
	ASSERT_EQ(p.start(true, &error), 0) << error;
	p.waitFinished();
	EXPECT_EQ(pool->stats().dedicated, 1u);
	const Pipeline::State s = p.state();
	EXPECT_TRUE(s == Pipeline::State::Finished || s == Pipeline::State::Done) << pipelineStateName(s);
	EXPECT_GT(p.counters().frames.processed, 0u);
	p.shutdown();
	EXPECT_EQ(pool->stats().cameras, 0u);
}

// A journal that takes no record (its file may not grow past the header:
// RLIMIT_FSIZE, which binds root too): the views are kept in memory, but none
// is announced as kept, and status says why.
TEST_F(PipelineThreads, AViewTheJournalCouldNotTakeIsNotAnnounced)
{
	rlimit before{};
	ASSERT_EQ(getrlimit(RLIMIT_FSIZE, &before), 0);
	const auto handler = std::signal(SIGXFSZ, SIG_IGN); // a write past the limit then fails with EFBIG
	rlimit small = before;
	small.rlim_cur = 8; // the journal's header, written when it is made
	ASSERT_EQ(setrlimit(RLIMIT_FSIZE, &small), 0);
	CameraStatus status;
	size_t views = 0;
	{
		Pipeline p(config(), sink());
		std::string error;
		const int rc = p.start(true, &error);
		if (rc == 0) {
			p.waitFinished();
			status = p.status();
			views = p.views().size();
		}
		p.shutdown();
		EXPECT_EQ(rc, 0) << error;
	}
	setrlimit(RLIMIT_FSIZE, &before);
	std::signal(SIGXFSZ, handler);
	EXPECT_GE(views, 3u) << "the views are no longer kept in memory";
	EXPECT_FALSE(sawEvent<events::ViewAccepted>()) << "a view that is not on disk was announced as kept";
	EXPECT_TRUE(sawEvent<events::Warning>()) << "the operator is told";
	EXPECT_NE(status.persistError.find("cannot append to view journal"), std::string::npos) << status.persistError;
}

TEST_F(PipelineThreads, TheLiveImageIsTheLastFrameDownscaled)
{
	Pipeline p(config(), sink());
	EXPECT_FALSE(p.liveImage(0).has_value()) << "a picture before the first frame";
	std::string error;
	ASSERT_EQ(p.start(true, &error), 0) << error;
	p.waitFinished();
	uint64_t seq = ~uint64_t{ 0 };
	const std::optional<cv::Mat> full = p.liveImage(0, &seq);
	ASSERT_TRUE(full.has_value());
	EXPECT_NE(seq, ~uint64_t{ 0 }) << "the frame's sequence number was not given";
	EXPECT_EQ(full->type(), CV_8UC3);
	const std::optional<cv::Mat> small = p.liveImage(full->cols / 4);
	ASSERT_TRUE(small.has_value());
	EXPECT_EQ(small->cols, full->cols / 4);
	EXPECT_NEAR(small->rows, full->rows / 4, 1);
	const std::optional<cv::Mat> same = p.liveImage(full->cols * 2);
	ASSERT_TRUE(same.has_value());
	EXPECT_EQ(same->size(), full->size()) << "a picture is never upscaled";
	p.shutdown();
}

// The replay ends on a frame without a board: its picture still tells the
// operator something (the decision, the coverage, where to go next), the
// report draws the session, and the status names the last frame.
TEST_F(PipelineThreads, APictureWithoutABoardIsNotTheBareFrame)
{
	cv::imwrite((dir_ / "images" / "left99.png").string(), cv::Mat(480, 640, CV_8UC1, cv::Scalar(128)));
	Pipeline p(config(), sink());
	std::string error;
	ASSERT_EQ(p.start(true, &error), 0) << error;
	p.waitFinished();
	const std::optional<LastFrame> last = p.status().lastFrame;
	ASSERT_TRUE(last.has_value());
	EXPECT_FALSE(last->found);
	EXPECT_EQ(last->decision, "no_board");
	const std::optional<cv::Mat> pic = p.liveImage(0);
	ASSERT_TRUE(pic.has_value());
	std::vector<cv::Mat> ch;
	cv::split(*pic, ch);
	cv::Mat spread = cv::abs(ch[0] - ch[1]) + cv::abs(ch[1] - ch[2]);
	EXPECT_GT(cv::countNonZero(spread > 20), 5000) << "the picture is the grey frame";
	// The guidance's outline colour (blue and red well above green) is on it.
	EXPECT_GT(cv::countNonZero((ch[0] > 200) & (ch[2] > 200) & (ch[1] < 150)), 200);

	const auto png = p.reportPng();
	ASSERT_TRUE(png.has_value());
	const cv::Mat report = cv::imdecode(*png, cv::IMREAD_COLOR);
	ASSERT_FALSE(report.empty());
	EXPECT_GE(report.cols, 1000);
	for (const cv::Rect &r : { reportLayout({ 640, 480 }).coverageMap, reportLayout({ 640, 480 }).uncertaintyMap }) {
		cv::Scalar mean, sd;
		cv::meanStdDev(report(r), mean, sd);
		EXPECT_GT(sd[0] + sd[1] + sd[2], 30.0) << r << ": a map of one colour";
	}
	p.shutdown();
}

TEST_F(PipelineThreads, OperatorCommandsRaceTheSupervisorAndStopWins)
{
	// A paced, looping replay: a live-like source the supervisor keeps open.
	Pipeline p(config("?fps=30&loop=1"), sink());
	std::string error;
	ASSERT_EQ(p.start(true, &error), 0) << error;

	std::atomic<bool> stop{ false };
	std::thread reader([&] {
		while (!stop) {
			readEverything(p);
			std::this_thread::sleep_for(2ms);
		}
	});
	std::thread commands([&] {
		uint64_t n = 0;
		while (!stop) {
			p.requestCapture();
			p.calibrateNow(false, nullptr);
			if (++n % 7 == 0)
				p.discard(n / 7);
			if (n % 23 == 0)
				p.reset();
			std::this_thread::sleep_for(3ms);
		}
	});
	// The operator's start and stop from two clients at once, against the supervisor.
	auto toggle = [&](int rounds, std::chrono::milliseconds pause) {
		for (int i = 0; i < rounds; ++i) {
			std::string err;
			p.startCapture(&err);
			std::this_thread::sleep_for(pause);
			p.stopCapture();
		}
	};
	std::thread other([&] { toggle(15, 7ms); });
	toggle(20, 5ms);
	other.join();
	stop = true;
	reader.join();
	commands.join();

	// The last word was stop: the source is closed, no frame arrives. (That the
	// supervisor's loop does not reopen it later is test_source_supervisor's.)
	p.stopCapture();
	EXPECT_EQ(p.state(), Pipeline::State::Idle);
	const uint64_t before = framesDelivered(p);
	EXPECT_FALSE(p.status().sourceCounters.has_value()) << "no source is open";
	EXPECT_EQ(framesDelivered(p), before);
	EXPECT_EQ(p.state(), Pipeline::State::Idle);

	// And start still works afterwards.
	ASSERT_EQ(p.startCapture(&error), 0) << error;
	const auto deadline = std::chrono::steady_clock::now() + 20s;
	while (framesDelivered(p) == before && std::chrono::steady_clock::now() < deadline)
		std::this_thread::sleep_for(20ms);
	EXPECT_GT(framesDelivered(p), before);
	EXPECT_EQ(p.state(), Pipeline::State::Capturing);
	p.shutdown();
}

TEST_F(PipelineThreads, ShutdownReleasesAWaitingCalibrate)
{
	Pipeline p(config("?fps=30&loop=1"), sink());
	std::string error;
	ASSERT_EQ(p.start(true, &error), 0) << error;
	// Calibrate workers wait on the solver, as the daemon's do, while it shuts down.
	std::atomic<int> entered{ 0 };
	std::atomic<int> returned{ 0 };
	std::vector<std::thread> waiters;
	for (int i = 0; i < 3; ++i)
		waiters.emplace_back([&] {
			CalibrationError err;
			entered++;
			p.calibrateNow(true, &err);
			returned++;
		});
	ASSERT_TRUE(calibd::test::waitFor([&] { return entered == 3; }, 10000ms));
	p.shutdown();
	const auto deadline = std::chrono::steady_clock::now() + 30s;
	while (returned < 3 && std::chrono::steady_clock::now() < deadline)
		std::this_thread::sleep_for(10ms);
	EXPECT_EQ(returned.load(), 3);
	for (auto &t : waiters)
		t.join();
}

// A video whose board is held still for three frames at each pose (each image
// three times over, 30 fps timestamps, every frame looked at): the gate takes
// a pose's view on its second frame (the first moved from the pose before, or
// has no frame before it), and the frame after it is averaged in; the store,
// the journal and status say so.
TEST_F(PipelineThreads, StillFramesOfAHoldAreAveragedIntoItsView)
{
	const fs::path held = dir_ / "held";
	fs::create_directories(held);
	std::vector<fs::path> images;
	for (const auto &e : fs::directory_iterator(dir_ / "images"))
		images.push_back(e.path());
	std::sort(images.begin(), images.end());
	int n = 0;
	for (const auto &img : images)
		for (int k = 0; k < 3; k++) {
			char name[32];
			snprintf(name, sizeof(name), "f%03d.jpg", n++);
			fs::copy_file(img, held / name);
		}
	PipelineConfig c = config();
	c.sourceUri = "replay:" + held.string() + "?fps=30&realtime=0";
	c.gate.average.maxFrames = 8;
	c.saveWhenDone = false;
	Pipeline p(c, sink());
	std::string error;
	ASSERT_EQ(p.start(true, &error), 0) << error;
	p.waitFinished();
	const auto views = p.views();
	ASSERT_GE(views.size(), 3u);
	int merged = 0;
	for (const auto &v : views) {
		EXPECT_EQ(v.frames, 2) << v.frameName;
		EXPECT_NE(v.frameName, "f000.jpg") << "a video's first frame has not been shown to be still";
		merged += v.frames - 1;
	}
	const std::map<std::string, uint64_t> decisions = p.status().decisions;
	EXPECT_EQ(decisions.count("averaged") ? decisions.at("averaged") : 0, uint64_t(merged));
	EXPECT_TRUE(sawEvent<events::ViewAveraged>());
	p.shutdown();

	// The journal holds the averaged views.
	std::vector<View> journaled;
	for (const auto &e : fs::recursive_directory_iterator(dir_ / "state"))
		if (e.path().filename() == "views.journal") {
			std::ifstream in(e.path(), std::ios::binary);
			const std::string data((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
			ViewJournal::LoadReport rep;
			journaled = ViewJournal::replay(data, &rep);
		}
	ASSERT_EQ(journaled.size(), views.size());
	for (size_t i = 0; i < views.size(); i++) {
		EXPECT_EQ(journaled[i].frames, views[i].frames);
		EXPECT_EQ(journaled[i].corners, views[i].corners);
	}
}

// The output's provenance has one key for each thing: the camera's identity
// once (source_driver, source_card, ...), the driver's settings under the keys
// every driver shares, nothing doubled (no source_source.driver).
TEST_F(PipelineThreads, TheWrittenProvenanceNamesEachSettingOnce)
{
	PipelineConfig c = config();
	c.saveWhenDone = false;
	Pipeline p(c, sink());
	std::string error;
	ASSERT_EQ(p.start(true, &error), 0) << error;
	p.waitFinished();
	std::string written;
	ASSERT_EQ(p.save("", &written, &error), 0) << error;
	p.shutdown();
	const auto back = readIntrinsics(written, &error);
	ASSERT_TRUE(back) << error;
	const auto &prov = back->provenance;
	size_t images = 0;
	for (const auto &e : fs::directory_iterator(dir_ / "images"))
		images += e.path().extension() == ".jpg";
	EXPECT_EQ(prov.at("source_driver"), "replay");
	EXPECT_EQ(prov.at("source_device"), fs::canonical(dir_ / "images").string());
	EXPECT_EQ(prov.at("source_files"), std::to_string(images));
	EXPECT_EQ(prov.at("source_fps"), "unpaced");
	EXPECT_EQ(prov.at("camera_name"), "cam");
	const std::set<std::string> fromPipeline = { "source", "source_description", "source_identity", "source_driver",
						    "source_card", "source_bus_info", "source_vendor_product",
						    "source_serial" };
	for (const auto &[k, v] : prov) {
		EXPECT_EQ(k.find("source_source"), std::string::npos) << k;
		if (k.rfind("source", 0) != 0 || fromPipeline.count(k))
			continue;
		EXPECT_TRUE(provenance_key::isKnown(k.substr(7))) << k << " is not a shared provenance key";
	}
}

// With the camera away at start-up, status shows what the state directory
// holds (the journaled views, the last calibration), marked as from disk, until
// the camera is back.
TEST_F(PipelineThreads, StatusShowsTheStateDirectoryWhileTheCameraIsAway)
{
	size_t views = 0;
	double rms = 0.0;
	{
		Pipeline p(config(), sink());
		std::string error;
		ASSERT_EQ(p.start(true, &error), 0) << error;
		p.waitFinished();
		views = p.views().size();
		ASSERT_GE(views, 3u);
		ASSERT_TRUE(p.calibration());
		rms = p.calibration()->rms;
		EXPECT_FALSE(p.status().fromDisk);
		p.shutdown();
	}
	const fs::path away = dir_ / "away";
	fs::rename(dir_ / "images", away);
	fs::create_directories(dir_ / "images");

	Pipeline p(config(), sink());
	std::string error;
	EXPECT_LT(p.start(true, &error), 0) << "the camera is away";
	CameraStatus st = p.status();
	EXPECT_TRUE(st.fromDisk);
	EXPECT_EQ(st.views, views);
	ASSERT_TRUE(st.calibration.has_value()) << "the last calibration is shown";
	EXPECT_NEAR(st.calibration->rms, rms, 1e-3);
	EXPECT_EQ(st.state, PipelineState::Failed);
	const Pipeline::Summary sum = p.summary();
	EXPECT_TRUE(sum.fromDisk);
	EXPECT_EQ(sum.views, views);
	ASSERT_TRUE(sum.rms);

	// The camera comes back: the supervisor opens it, and the views are its own again.
	fs::remove_all(dir_ / "images");
	fs::rename(away, dir_ / "images");
	const auto deadline = std::chrono::steady_clock::now() + 60s;
	while (p.status().fromDisk && std::chrono::steady_clock::now() < deadline)
		std::this_thread::sleep_for(50ms);
	st = p.status();
	EXPECT_FALSE(st.fromDisk);
	EXPECT_GE(st.views, views);
	p.shutdown();
}

// A ChArUco board seen in part, through the whole pipeline: the real caliscope
// frames (an inverted 4x5 board, 12 corners) are detected, gated, journaled and
// solved as partial views, and the views come back from the state directory
// with their corner ids.
TEST_F(PipelineThreads, PartialChArUcoViewsCalibrateAndSurviveARestart)
{
	const fs::path charuco = CALIBD_TEST_DATA "/caliscope-charuco-720p";
	if (!fs::exists(charuco))
		GTEST_SKIP() << "no " << charuco;
	fs::remove_all(dir_ / "images");
	fs::create_directories(dir_ / "images");
	for (const auto &e : fs::directory_iterator(charuco))
		if (e.path().extension() == ".png")
			fs::copy_file(e.path(), dir_ / "images" / e.path().filename());
	PipelineConfig c = config();
	std::string error;
	c.pattern = *PatternSpec::parse("charuco:4x5:0.054:0.0405:DICT_4X4_1000:inverted", &error);
	c.gate.minCharucoCorners = 6;
	c.saveWhenDone = false;
	std::vector<std::vector<int>> ids;
	{
		Pipeline p(c, sink());
		ASSERT_EQ(p.start(true, &error), 0) << error;
		p.waitFinished();
		const auto views = p.views();
		size_t partial = 0;
		for (const View &v : views) {
			ids.push_back(v.ids);
			partial += v.ids.empty() ? 0 : 1;
		}
		printf("%zu views kept, %zu partial\n", views.size(), partial);
		EXPECT_GE(partial, 3u);
		ASSERT_TRUE(p.calibration());
		EXPECT_TRUE(p.calibration()->summary.usable) << p.calibration()->summary.brief();
		EXPECT_LT(p.calibration()->rms, 0.5);
		p.shutdown();
	}
	fs::rename(dir_ / "images", dir_ / "away");
	fs::create_directories(dir_ / "images");
	Pipeline p(c, sink());
	EXPECT_LT(p.start(true, &error), 0) << "the camera is away";
	const auto back = p.views();
	ASSERT_EQ(back.size(), ids.size());
	for (size_t i = 0; i < back.size(); ++i)
		EXPECT_EQ(back[i].ids, ids[i]) << i;
	p.shutdown();
}
