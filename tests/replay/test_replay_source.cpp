#include "replay_source.h"
#include "source_factory.h"
#include "image_file.h"

#include <unistd.h>

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <filesystem>
#include <cstdint>
#include <cstdio>
#include <fstream>
#include <map>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

#include "time_scale.h"
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

using namespace calibd;
namespace fs = std::filesystem;

namespace {

const std::string kData = std::string(CALIBD_TEST_DATA) + "/opencv-left";

// Collects what a source delivers, and waits for the end of the stream.
struct Sink {
	std::mutex mutex;
	std::condition_variable cv;
	std::vector<std::string> names;
	std::vector<uint64_t> sequences;
	std::vector<int64_t> timestamps;
	std::vector<cv::Size> sizes;
	bool allGrey = true;
	int ends = 0;
	std::string endMessage;

	FrameSource::FrameCallback frames()
	{
		return [this](const Frame &f) {
			std::lock_guard<std::mutex> lock(mutex);
			names.push_back(f.name);
			sequences.push_back(f.sequence);
			timestamps.push_back(f.timestampNs);
			sizes.push_back(f.grey.size());
			allGrey = allGrey && f.grey.type() == CV_8UC1 && f.format == PixelFormat::Grey;
			cv.notify_all();
		};
	}
	FrameSource::EventCallback events()
	{
		return [this](FrameSource::Event e, const std::string &m) {
			std::lock_guard<std::mutex> lock(mutex);
			if (e == FrameSource::Event::EndOfStream) {
				++ends;
				endMessage = m;
			}
			cv.notify_all();
		};
	}
	bool waitEnd(std::chrono::seconds t = std::chrono::seconds(30))
	{
		std::unique_lock<std::mutex> lock(mutex);
		return cv.wait_for(lock, t, [&] { return ends > 0; });
	}
	bool waitFrames(size_t n, std::chrono::seconds t = std::chrono::seconds(30))
	{
		std::unique_lock<std::mutex> lock(mutex);
		return cv.wait_for(lock, t, [&] { return names.size() >= n; });
	}
};

std::unique_ptr<FrameSource> make(const std::string &rest)
{
	std::string err;
	auto s = ReplaySource::create(rest, &err);
	EXPECT_TRUE(s) << rest << ": " << err;
	return s;
}

struct TempDir {
	std::string path;
	TempDir()
	{
		char tmpl[] = "/tmp/calibd-replay-XXXXXX";
		path = mkdtemp(tmpl);
	}
	~TempDir() { fs::remove_all(path); }
};

} // namespace

TEST(ReplaySource, DirectoryInNaturalOrderAsStills)
{
	// Names that sort differently as text and as numbers.
	TempDir t;
	const cv::Mat img = cv::imread(kData + "/left01.jpg", cv::IMREAD_GRAYSCALE);
	for (const char *n : { "img10.png", "img2.png", "img1.png", "img02b.png", "IMG3.png" })
		ASSERT_TRUE(cv::imwrite(t.path + "/" + n, img));
	std::ofstream(t.path + "/notes.txt") << "not an image";
	fs::create_directory(t.path + "/sub.png"); // a directory with an image name is not a file

	auto src = make(t.path);
	ASSERT_TRUE(src);
	EXPECT_FALSE(src->isVideo());
	EXPECT_TRUE(src->isLossless());
	ASSERT_EQ(src->open(), 0);
	Sink sink;
	ASSERT_EQ(src->start(sink.frames(), sink.events()), 0);
	ASSERT_TRUE(sink.waitEnd());
	src->stop();
	EXPECT_EQ(sink.names, (std::vector<std::string>{ "img1.png", "img2.png", "img02b.png", "IMG3.png", "img10.png" }));
	EXPECT_EQ(sink.sequences, (std::vector<uint64_t>{ 0, 1, 2, 3, 4 }));
	EXPECT_TRUE(sink.allGrey);
	for (size_t i = 1; i < sink.timestamps.size(); ++i)
		EXPECT_GE(sink.timestamps[i], sink.timestamps[i - 1]);
	EXPECT_EQ(sink.ends, 1);
}

TEST(ReplaySource, BundledSetInOrderWithIdentityAndProvenance)
{
	auto src = make(kData);
	ASSERT_TRUE(src);
	ASSERT_EQ(src->open(), 0);
	Sink sink;
	ASSERT_EQ(src->start(sink.frames(), sink.events()), 0);
	ASSERT_TRUE(sink.waitEnd());
	src->close();
	ASSERT_EQ(sink.names.size(), 13u);
	EXPECT_EQ(sink.names.front(), "left01.jpg");
	EXPECT_EQ(sink.names[9], "left11.jpg");
	EXPECT_EQ(sink.names.back(), "left14.jpg");
	for (const auto &s : sink.sizes)
		EXPECT_EQ(s, cv::Size(640, 480));
	const SourceIdentity id = src->identity();
	EXPECT_EQ(id.driver, "replay");
	EXPECT_EQ(id.busInfo, fs::canonical(kData).string());
	const auto prov = src->provenance();
	EXPECT_EQ(prov.at(provenance_key::kDevice), fs::canonical(kData).string());
	EXPECT_EQ(prov.at("frames_delivered"), "13");
	EXPECT_EQ(prov.at("skipped_unreadable"), "0");
	EXPECT_EQ(prov.at("skipped_size"), "0");
	EXPECT_NE(src->describe().find("13 image files"), std::string::npos);
}

TEST(ReplaySource, SkipsCorruptAndOtherSizedFilesAndCountsThem)
{
	TempDir t;
	for (const auto &e : fs::directory_iterator(kData))
		if (e.path().extension() == ".jpg")
			fs::copy_file(e.path(), t.path + "/" + e.path().filename().string());
	// Garbage bytes under an image name, a truncated JPEG, an image of another size (in colour).
	std::ofstream(t.path + "/left05.jpg", std::ios::binary | std::ios::trunc) << "\x01\x02garbage\xff\xd8\xff";
	{
		std::ifstream in(kData + "/left06.jpg", std::ios::binary);
		std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
		std::ofstream(t.path + "/left06.jpg", std::ios::binary | std::ios::trunc) << bytes.substr(0, 200);
	}
	cv::Mat big(600, 800, CV_8UC3, cv::Scalar(10, 200, 30));
	ASSERT_TRUE(cv::imwrite(t.path + "/left07.png", big));
	fs::remove(t.path + "/left07.jpg");
	// A malformed DICOM file under an image name (the fuzzer's find): OpenCV
	// would give it to GDCM, whose reader aborts the process.
	fs::copy_file(std::string(CALIBD_SOURCE_DIR) + "/tests/fuzz/regressions/image/gdcm_assert_dicm_signature",
		      t.path + "/left08.jpg", fs::copy_options::overwrite_existing);

	std::string err;
	auto created = ReplaySource::create(t.path, &err);
	ASSERT_TRUE(created) << err;
	auto *src = static_cast<ReplaySource *>(created.get());
	ASSERT_EQ(src->open(), 0);
	Sink sink;
	ASSERT_EQ(src->start(sink.frames(), sink.events()), 0);
	ASSERT_TRUE(sink.waitEnd());
	src->stop();
	EXPECT_EQ(sink.names.size(), 9u);
	for (const auto &n : sink.names) {
		EXPECT_NE(n, "left05.jpg");
		EXPECT_NE(n, "left07.png");
		EXPECT_NE(n, "left08.jpg");
	}
	EXPECT_EQ(src->skippedSize(), 1u);
	// The truncated JPEG may decode partially (libjpeg pads it) or not at all.
	EXPECT_GE(src->skippedFiles(), 2u);
	EXPECT_EQ(src->skippedFiles() + sink.names.size() + src->skippedSize(), 13u);
	EXPECT_EQ(src->provenance().at("skipped_size"), "1");
	EXPECT_EQ(src->provenance().at("skipped_unreadable"), std::to_string(src->skippedFiles()));
	EXPECT_NE(sink.endMessage.find("skipped"), std::string::npos);
}

TEST(ReplaySource, GlobPattern)
{
	auto src = make(kData + "/left1*.jpg");
	ASSERT_TRUE(src);
	ASSERT_EQ(src->open(), 0);
	Sink sink;
	ASSERT_EQ(src->start(sink.frames(), sink.events()), 0);
	ASSERT_TRUE(sink.waitEnd());
	src->stop();
	EXPECT_EQ(sink.names, (std::vector<std::string>{ "left11.jpg", "left12.jpg", "left13.jpg", "left14.jpg" }));

	// A '?' wildcard is not taken for the query.
	auto one = make(kData + "/left0?.jpg?fps=1000");
	ASSERT_TRUE(one);
	EXPECT_EQ(static_cast<ReplaySource *>(one.get())->files().size(), 9u); // left01 .. left09
	EXPECT_TRUE(one->isVideo());
}

TEST(ReplaySource, PacedReplayIsAVideoStreamAtTheRequestedRate)
{
	auto src = make(kData + "?fps=20");
	ASSERT_TRUE(src);
	EXPECT_TRUE(src->isVideo());
	EXPECT_FALSE(src->isLossless());
	ASSERT_EQ(src->open(), 0);
	Sink sink;
	const auto t0 = std::chrono::steady_clock::now();
	ASSERT_EQ(src->start(sink.frames(), sink.events()), 0);
	ASSERT_TRUE(sink.waitEnd());
	const double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
	src->stop();
	ASSERT_EQ(sink.timestamps.size(), 13u);
	// 12 intervals of 50 ms. Loose bounds: the machine is shared.
	const double span = (sink.timestamps.back() - sink.timestamps.front()) * 1e-9;
	EXPECT_GT(span, 12 * 0.050 * 0.9);
	EXPECT_LT(span, 12 * 0.050 * 2.0);
	EXPECT_GT(elapsed, 0.5);
	int inRange = 0;
	for (size_t i = 1; i < sink.timestamps.size(); ++i) {
		const double dt = (sink.timestamps[i] - sink.timestamps[i - 1]) * 1e-9;
		EXPECT_GT(dt, 0.030);
		inRange += dt > 0.040 && dt < 0.065;
	}
	EXPECT_GE(inRange, 8);
}

TEST(ReplaySource, StopInterruptsPacingPromptly)
{
	auto src = make(kData + "?fps=0.5&loop=1");
	ASSERT_TRUE(src);
	ASSERT_EQ(src->open(), 0);
	Sink sink;
	ASSERT_EQ(src->start(sink.frames(), sink.events()), 0);
	ASSERT_TRUE(sink.waitFrames(1));
	// The next frame is 2 s away; stop() must not wait for it.
	const auto t0 = std::chrono::steady_clock::now();
	src->stop();
	const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
	EXPECT_LT(ms, calibd::test::scaled(500.0));
	EXPECT_EQ(sink.names.size(), 1u);
	EXPECT_EQ(sink.ends, 0); // stopped, not ended
	src->close();
}

TEST(ReplaySource, LoopRepeatsAndRestartResumes)
{
	auto src = make(kData + "/left0[12].jpg?loop=1");
	ASSERT_TRUE(src);
	ASSERT_EQ(src->open(), 0);
	Sink sink;
	ASSERT_EQ(src->start(sink.frames(), sink.events()), 0);
	ASSERT_TRUE(sink.waitFrames(7));
	src->stop();
	const size_t n = sink.names.size();
	ASSERT_GE(n, 7u);
	for (size_t i = 0; i < n; ++i)
		EXPECT_EQ(sink.names[i], i % 2 ? "left02.jpg" : "left01.jpg");
	EXPECT_EQ(sink.ends, 0);
	// Sequence numbers keep increasing over a stop/start.
	ASSERT_EQ(src->start(sink.frames(), sink.events()), 0);
	ASSERT_TRUE(sink.waitFrames(n + 2));
	src->stop();
	for (size_t i = 1; i < sink.sequences.size(); ++i)
		EXPECT_EQ(sink.sequences[i], sink.sequences[i - 1] + 1);
}

TEST(ReplaySource, VideoFile)
{
	TempDir t;
	const std::string path = t.path + "/clip.avi";
	cv::VideoWriter w(path, cv::VideoWriter::fourcc('M', 'J', 'P', 'G'), 10.0, cv::Size(640, 480), true);
	if (!w.isOpened())
		GTEST_SKIP() << "this OpenCV build cannot write MJPG/AVI";
	cv::Mat img = cv::imread(kData + "/left01.jpg"), colour;
	for (int i = 0; i < 5; ++i)
		w.write(img);
	w.release();

	auto src = make(path);
	ASSERT_TRUE(src);
	EXPECT_TRUE(src->isVideo());
	EXPECT_TRUE(src->isLossless());
	ASSERT_EQ(src->open(), 0);
	Sink sink;
	ASSERT_EQ(src->start(sink.frames(), sink.events()), 0);
	ASSERT_TRUE(sink.waitEnd());
	src->close();
	EXPECT_EQ(sink.names, (std::vector<std::string>{ "clip.avi#0", "clip.avi#1", "clip.avi#2", "clip.avi#3", "clip.avi#4" }));
	EXPECT_TRUE(sink.allGrey);
}

TEST(ReplaySource, UnpacedVideoSessionIsLosslessWithVideoTimestamps)
{
	// fps=2 paced would take 6 s; not paced it takes what reading the files takes.
	auto src = make(kData + "?fps=2&realtime=0");
	ASSERT_TRUE(src);
	EXPECT_TRUE(src->isVideo());
	EXPECT_TRUE(src->isLossless());
	EXPECT_EQ(src->provenance().at("realtime"), "0");
	ASSERT_EQ(src->open(), 0);
	Sink sink;
	const auto t0 = std::chrono::steady_clock::now();
	ASSERT_EQ(src->start(sink.frames(), sink.events()), 0);
	ASSERT_TRUE(sink.waitEnd());
	const double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
	src->stop();
	ASSERT_EQ(sink.timestamps.size(), 13u);
	EXPECT_LT(elapsed, calibd::test::scaled(5.0));
	// Exactly half a second apart, whatever the delivery took.
	for (size_t i = 1; i < sink.timestamps.size(); ++i)
		EXPECT_NEAR((sink.timestamps[i] - sink.timestamps[i - 1]) * 1e-9, 0.5, 1e-6) << i;
}

// clock=recording: frame N is stamped N periods after a fixed epoch, so two
// replays started apart (a rig's cameras) stamp the same frame alike.
TEST(ReplaySource, RecordingClockStampsTheSameFrameAlikeInEveryReplay)
{
	std::vector<std::vector<int64_t>> stamps;
	for (int run = 0; run < 2; ++run) {
		auto src = make(kData + "?fps=20&realtime=0&clock=recording");
		ASSERT_TRUE(src);
		ASSERT_EQ(src->open(), 0);
		Sink sink;
		ASSERT_EQ(src->start(sink.frames(), sink.events()), 0);
		ASSERT_TRUE(sink.waitEnd());
		src->stop();
		stamps.push_back(sink.timestamps);
	}
	ASSERT_EQ(stamps[0].size(), 13u);
	EXPECT_EQ(stamps[0], stamps[1]);
	for (size_t i = 1; i < stamps[0].size(); ++i)
		EXPECT_EQ(stamps[0][i] - stamps[0][i - 1], 50000000) << i;
}

TEST(ReplaySource, BadUrisFailWithAMessage)
{
	TempDir t;
	std::ofstream(t.path + "/readme.txt") << "text";
	fs::create_directory(t.path + "/empty");
	const std::pair<std::string, std::string> cases[] = {
		{ "/no/such/path", "cannot access" },
		{ t.path + "/empty", "no image files" },
		{ t.path, "no image files" },
		{ kData + "?fps=abc", "fps" },
		{ kData + "?fps=0", "fps" },
		{ kData + "?fps=-5", "fps" },
		{ kData + "?speed=2", "unknown option 'speed'" },
		{ kData + "?loop=maybe", "loop" },
		{ kData + "?fps=30&realtime=sometimes", "realtime" },
		{ kData + "?realtime=0", "needs fps" },
		{ kData + "?clock=recording", "clock=recording needs fps" },
		{ kData + "?fps=5&clock=wall", "clock 'wall' must be recording or delivery" },
		{ kData + "/nothing*.png", "matches no files" },
		{ "", "no path" },
		{ t.path + "/readme.txt", "video" },
	};
	for (const auto &[uri, what] : cases) {
		std::string err;
		EXPECT_FALSE(ReplaySource::create(uri, &err)) << uri;
		EXPECT_NE(err.find(what), std::string::npos) << uri << " -> " << err;
	}
	// Through the factory too.
	std::string err;
	EXPECT_FALSE(createFrameSource("replay:/no/such/path", &err));
	EXPECT_NE(err.find("/no/such/path"), std::string::npos) << err;
	EXPECT_TRUE(createFrameSource("replay:" + kData, &err)) << err;
}

TEST(ReplaySource, StartTwiceIsRefusedAndStopIsIdempotent)
{
	auto src = make(kData + "?fps=2");
	ASSERT_TRUE(src);
	ASSERT_EQ(src->open(), 0);
	Sink sink;
	ASSERT_EQ(src->start(sink.frames(), sink.events()), 0);
	EXPECT_EQ(src->start(sink.frames(), sink.events()), -EBUSY);
	EXPECT_FALSE(src->lastError().empty());
	src->stop();
	src->stop();
	src->close();
}

TEST(ImageFile, OnlyCameraFormatsReachOpenCv)
{
	std::vector<uint8_t> png, jpg;
	const cv::Mat img(48, 64, CV_8UC1, cv::Scalar(128));
	ASSERT_TRUE(cv::imencode(".png", img, png));
	ASSERT_TRUE(cv::imencode(".jpg", img, jpg));
	EXPECT_STREQ(imageFormatOf(png.data(), png.size()), "png");
	EXPECT_STREQ(imageFormatOf(jpg.data(), jpg.size()), "jpeg");
	std::string err;
	for (const auto *bytes : { &png, &jpg }) {
		const cv::Mat g = decodeGreyImage(bytes->data(), bytes->size(), &err);
		ASSERT_FALSE(g.empty()) << err;
		EXPECT_EQ(g.size(), img.size());
		EXPECT_EQ(g.type(), CV_8UC1);
	}

	// DICOM (a 128-byte preamble, then "DICM"), HDR, EXR, Sun raster: refused by signature.
	std::string dicom(128, '\0');
	dicom += "DICM";
	dicom += std::string(64, '\x01');
	for (const std::string &bytes : { dicom, std::string("#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n"),
					  std::string("\x76\x2f\x31\x01\x02\x00\x00\x00", 8),
					  std::string("\x59\xa6\x6a\x95\x00\x00\x00\x10", 8) }) {
		const auto *p = reinterpret_cast<const uint8_t *>(bytes.data());
		EXPECT_EQ(imageFormatOf(p, bytes.size()), nullptr);
		err.clear();
		EXPECT_TRUE(decodeGreyImage(p, bytes.size(), &err).empty());
		EXPECT_NE(err.find("not a JPEG"), std::string::npos) << err;
	}

	// A PNG signature on garbage: OpenCV's own decoder says no.
	std::vector<uint8_t> bad(png.begin(), png.begin() + 8);
	bad.resize(64, 0xAB);
	err.clear();
	EXPECT_TRUE(decodeGreyImage(bad.data(), bad.size(), &err).empty());
	EXPECT_NE(err.find("corrupt png"), std::string::npos) << err;
	err.clear();
	EXPECT_TRUE(readGreyImage("/nonexistent/x.png", &err).empty());
	EXPECT_NE(err.find("cannot open"), std::string::npos) << err;
}

namespace {

// Frames of a paced replay as the callback saw them, with the source's drop
// count at each; `holdMs` > 0 holds up the callback of frame `holdAt` that long.
struct PacedSink {
	std::mutex mutex;
	std::condition_variable cv;
	std::vector<uint64_t> sequences;
	std::vector<int64_t> timestamps;
	std::vector<int64_t> received;
	std::vector<std::string> names;
	std::vector<uint64_t> droppedSoFar;
	const ReplaySource *src = nullptr;
	size_t holdAt = SIZE_MAX;
	int holdMs = 0;

	FrameSource::FrameCallback frames()
	{
		return [this](const Frame &f) {
			{
				std::lock_guard<std::mutex> lock(mutex);
				sequences.push_back(f.sequence);
				timestamps.push_back(f.timestampNs);
				received.push_back(monotonicNs());
				names.push_back(f.name);
				droppedSoFar.push_back(src->droppedFrames());
			}
			cv.notify_all();
			if (sequences.size() == holdAt + 1)
				std::this_thread::sleep_for(std::chrono::milliseconds(holdMs));
		};
	}
	bool waitFrames(size_t n)
	{
		std::unique_lock<std::mutex> lock(mutex);
		return cv.wait_for(lock, std::chrono::seconds(30), [&] { return sequences.size() >= n; });
	}
};

// `n` noisy images of `size` (in colour: PNG decoding them is slow) named f0.png, ...
void writeNoisyFrames(const std::string &dir, int n, cv::Size size)
{
	cv::RNG rng(7);
	for (int i = 0; i < n; ++i) {
		cv::Mat img(size, CV_8UC3);
		rng.fill(img, cv::RNG::UNIFORM, 0, 256);
		cv::putText(img, std::to_string(i), { 50, 200 }, cv::FONT_HERSHEY_SIMPLEX, 5.0, { 255, 255, 255 }, 8);
		ASSERT_TRUE(cv::imwrite(dir + "/f" + std::to_string(i) + ".png", img));
	}
}

} // namespace

// A frame that misses its slot by more than the replay's buffers (here: the
// callback held up for 9.5 periods) is dropped as a camera's driver drops it:
// its sequence number is left out, the next frame is the file of its own slot,
// and every timestamp stays on the grid of periods from the start.
TEST(ReplaySource, PacedFrameThatMissesItsSlotIsDroppedAndCounted)
{
	std::string err;
	auto created = ReplaySource::create(kData + "?fps=100&loop=1", &err);
	ASSERT_TRUE(created) << err;
	auto *src = static_cast<ReplaySource *>(created.get());
	const size_t files = src->files().size();
	PacedSink sink;
	sink.src = src;
	sink.holdAt = 4;
	sink.holdMs = 95;
	ASSERT_EQ(src->open(), 0);
	ASSERT_EQ(src->start(sink.frames(), nullptr), 0);
	ASSERT_TRUE(sink.waitFrames(30));
	src->stop();
	const int64_t periodNs = 10000000;
	const auto buffers = static_cast<int64_t>(ReplaySource::kDecodeAhead);
	uint64_t gaps = 0;
	ASSERT_FALSE(sink.sequences.empty());
	EXPECT_EQ(sink.sequences[0], sink.droppedSoFar[0]); // frames lost before the first one (a busy start)
	for (size_t i = 1; i < sink.sequences.size(); ++i) {
		const uint64_t step = sink.sequences[i] - sink.sequences[i - 1];
		ASSERT_GE(step, 1u);
		gaps += step - 1;
		EXPECT_EQ(sink.timestamps[i] - sink.timestamps[i - 1], static_cast<int64_t>(step) * periodNs) << i;
		EXPECT_EQ(gaps, sink.droppedSoFar[i] - sink.droppedSoFar[0]) << i;
		// Delivered in its slot or less than `buffers` periods (and a decode) after it.
		EXPECT_GE(sink.received[i], sink.timestamps[i]) << i;
		EXPECT_LT(sink.received[i] - sink.timestamps[i], (buffers + 1) * periodNs) << i;
	}
	// The frames more than `buffers` periods late when the callback returned: the
	// 9 slots it held up, less the last `buffers` of them.
	ASSERT_GT(sink.sequences.size(), 5u);
	EXPECT_GE(sink.sequences[5] - sink.sequences[4], static_cast<uint64_t>(9 - buffers + 1));
	for (size_t i = 0; i < sink.sequences.size(); ++i)
		EXPECT_EQ(sink.names[i], fs::path(src->files()[sink.sequences[i] % files]).filename().string()) << i;
	EXPECT_EQ(src->counters().at("sequence_gaps"), src->droppedFrames());
	EXPECT_GE(src->droppedFrames(), static_cast<uint64_t>(9 - buffers));
	std::printf("100 fps, callback held 95 ms once: %zu delivered, %llu dropped\n", sink.sequences.size(),
		    static_cast<unsigned long long>(src->droppedFrames()));
	src->close();
}

// A looping replay keeps its decoded frames when they fit the cache budget, and
// decodes every frame of every pass when they do not (or with cache=0).
TEST(ReplaySource, LoopingReplayKeepsDecodedFramesWithinItsBudget)
{
	// Five 640x480 images: 1.5 MB decoded.
	const std::string five = kData + "/left0[1-5].jpg";
	struct Case {
		std::string query;
		bool cached;
	};
	for (const Case &c : { Case{ "?loop=1", true }, Case{ "?loop=1&cache=2", true }, Case{ "?loop=1&cache=1", false },
			       Case{ "?loop=1&cache=0", false } }) {
		std::string err;
		auto created = ReplaySource::create(five + c.query, &err);
		ASSERT_TRUE(created) << err;
		auto *src = static_cast<ReplaySource *>(created.get());
		ASSERT_EQ(src->open(), 0);
		std::mutex mutex;
		std::condition_variable cv;
		std::map<std::string, cv::Mat> firstSeen;
		size_t n = 0, differing = 0;
		ASSERT_EQ(src->start(
				  [&](const Frame &f) {
					  std::lock_guard<std::mutex> lock(mutex);
					  auto [it, inserted] = firstSeen.emplace(f.name, f.grey.clone());
					  differing += !inserted && cv::norm(it->second, f.grey, cv::NORM_INF) != 0.0;
					  ++n;
					  cv.notify_all();
				  },
				  nullptr),
			  0);
		{
			std::unique_lock<std::mutex> lock(mutex);
			ASSERT_TRUE(cv.wait_for(lock, std::chrono::seconds(30), [&] { return n >= 15; }));
		}
		src->stop();
		EXPECT_EQ(src->cachingFrames(), c.cached) << c.query;
		if (c.cached)
			EXPECT_EQ(src->decodedFrames(), 5u) << c.query;
		else
			EXPECT_GE(src->decodedFrames(), n) << c.query;
		EXPECT_EQ(differing, 0u) << c.query;
		src->close();
	}
	std::string err;
	EXPECT_FALSE(ReplaySource::create(five + "?cache=-1", &err));
	EXPECT_NE(err.find("cache '-1'"), std::string::npos) << err;
	EXPECT_FALSE(ReplaySource::create(five + "?cache=big", &err));
}

// Decoding these frames takes longer than their period; a looping replay that
// keeps them decoded still delivers its rate once the first pass is done.
TEST(ReplaySource, PacedReplayDeliversItsRateWhenDecodingIsSlowerThanItsPeriod)
{
	TempDir t;
	const int kFiles = 4;
	writeNoisyFrames(t.path, kFiles, cv::Size(1920, 1080));
	std::string err;
	const auto d0 = std::chrono::steady_clock::now();
	ASSERT_FALSE(readGreyImage(t.path + "/f0.png", &err).empty()) << err;
	const double decodeMs = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - d0).count();

	auto created = ReplaySource::create(t.path + "?fps=100&loop=1", &err);
	ASSERT_TRUE(created) << err;
	auto *src = static_cast<ReplaySource *>(created.get());
	PacedSink sink;
	sink.src = src;
	ASSERT_EQ(src->open(), 0);
	ASSERT_EQ(src->start(sink.frames(), nullptr), 0);
	ASSERT_TRUE(sink.waitFrames(2 * kFiles)); // the first pass, decoded
	uint64_t dropped0, delivered0;
	{
		std::lock_guard<std::mutex> lock(sink.mutex);
		delivered0 = sink.sequences.size();
		dropped0 = src->droppedFrames();
	}
	const auto t0 = std::chrono::steady_clock::now();
	ASSERT_TRUE(sink.waitFrames(delivered0 + 100));
	const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
	src->stop();
	const uint64_t dropped = src->droppedFrames() - dropped0;
	EXPECT_TRUE(src->cachingFrames());
	EXPECT_EQ(src->decodedFrames(), static_cast<uint64_t>(kFiles));
	std::printf("1920x1080 PNG: decoding one takes %.1f ms; at 100 fps 100 frames delivered in %.2f s, %llu dropped\n",
		    decodeMs, seconds, static_cast<unsigned long long>(dropped));
	// 100 periods are 1 s: slower only by the frames dropped on a busy machine.
	EXPECT_LT(seconds, 1.0 + 0.01 * static_cast<double>(dropped) + 0.05);
	EXPECT_LT(static_cast<double>(dropped), 100.0 * (1.0 - 1.0 / calibd::test::timeScale()) + 5.0);
	src->close();
}
