#include <cerrno>
#include <cstdio>
#include <fcntl.h>
#include <fstream>
#include <random>
#include <sstream>
#include <sys/stat.h>
#include <unistd.h>

#include <gtest/gtest.h>

#include "view_journal.h"

using namespace calibd;

namespace {

class JournalTest : public ::testing::Test {
protected:
	void SetUp() override
	{
		char tmpl[] = "/tmp/calibd-journal-XXXXXX";
		ASSERT_NE(mkdtemp(tmpl), nullptr);
		dir_ = tmpl;
		path_ = dir_ + "/cam.journal";
	}
	void TearDown() override
	{
		std::remove(path_.c_str());
		std::remove((path_ + ".corrupt").c_str());
		rmdir(dir_.c_str());
	}

	std::string readAll() const
	{
		std::ifstream f(path_, std::ios::binary);
		std::stringstream ss;
		ss << f.rdbuf();
		return ss.str();
	}
	void writeAll(const std::string &data) const
	{
		std::ofstream f(path_, std::ios::binary | std::ios::trunc);
		f << data;
	}

	std::string dir_;
	std::string path_;
};

View makeView(uint64_t id, std::mt19937 &rng)
{
	std::uniform_real_distribution<float> d(0.0f, 640.0f);
	View v;
	v.id = id;
	v.frameName = "left" + std::to_string(id) + ".jpg";
	v.sequence = id * 7;
	v.timestampNs = int64_t(id) * 33333333 + 12345;
	v.acceptedUnixMs = 1700000000000 + int64_t(id);
	v.imageSize = { 640, 480 };
	for (int k = 0; k < 54; ++k)
		v.corners.emplace_back(d(rng), d(rng) * 0.75f);
	// Values whose decimal forms are long: the round trip must still be exact.
	v.corners[0] = { 1.0f / 3.0f, 0.1f };
	v.corners[1] = { 1e-30f, 639.99994f };
	v.reason = id % 2 ? "coverage" : "gain";
	v.gain = 0.123456789012345678;
	v.heldOut = id == 3;
	v.frames = id == 2 ? 8 : 1;
	return v;
}

// A journal image holding one record with this payload (see view_journal.cpp's layout).
std::string journalOf(const std::string &payload)
{
	uint32_t crc = 0xFFFFFFFFu;
	for (unsigned char ch : payload) {
		crc ^= ch;
		for (int k = 0; k < 8; k++)
			crc = (crc >> 1) ^ (0xEDB88320u & (0u - (crc & 1u)));
	}
	crc ^= 0xFFFFFFFFu;
	std::string out = "CALIBDJ1";
	const uint32_t len = static_cast<uint32_t>(payload.size());
	for (uint32_t v : { len, crc })
		for (int b = 0; b < 4; b++)
			out.push_back(static_cast<char>((v >> (8 * b)) & 0xFF));
	return out + payload;
}

void expectSame(const View &a, const View &b)
{
	EXPECT_EQ(a.id, b.id);
	EXPECT_EQ(a.frameName, b.frameName);
	EXPECT_EQ(a.sequence, b.sequence);
	EXPECT_EQ(a.timestampNs, b.timestampNs);
	EXPECT_EQ(a.acceptedUnixMs, b.acceptedUnixMs);
	EXPECT_EQ(a.imageSize, b.imageSize);
	ASSERT_EQ(a.corners.size(), b.corners.size());
	for (size_t i = 0; i < a.corners.size(); ++i) {
		// Bit-exact, not approximately equal.
		EXPECT_EQ(a.corners[i].x, b.corners[i].x) << i;
		EXPECT_EQ(a.corners[i].y, b.corners[i].y) << i;
	}
	EXPECT_EQ(a.reason, b.reason);
	EXPECT_EQ(a.gain, b.gain);
	EXPECT_EQ(a.heldOut, b.heldOut);
	EXPECT_EQ(a.frames, b.frames);
	EXPECT_EQ(a.ids, b.ids);
	ASSERT_EQ(a.cornerCovariance.size(), b.cornerCovariance.size());
	for (size_t i = 0; i < a.cornerCovariance.size(); ++i)
		EXPECT_EQ(a.cornerCovariance[i], b.cornerCovariance[i]) << i; // bit-exact
}

} // namespace

TEST_F(JournalTest, RoundTripIsExact)
{
	std::mt19937 rng(1);
	std::vector<View> written;
	{
		std::vector<View> views;
		ViewJournal::LoadReport rep;
		std::string err;
		auto j = ViewJournal::open(path_, &views, &rep, &err);
		ASSERT_TRUE(j) << err;
		EXPECT_TRUE(views.empty());
		for (uint64_t id = 1; id <= 5; ++id) {
			written.push_back(makeView(id, rng));
			ASSERT_EQ(j->appendView(written.back(), &err), 0) << err;
		}
	}
	std::vector<View> views;
	ViewJournal::LoadReport rep;
	std::string err;
	auto j = ViewJournal::open(path_, &views, &rep, &err);
	ASSERT_TRUE(j) << err;
	EXPECT_EQ(rep.records, 5u);
	EXPECT_FALSE(rep.tornTail);
	EXPECT_FALSE(rep.corrupt);
	EXPECT_EQ(rep.lastViewId, 5u);
	ASSERT_EQ(views.size(), written.size());
	for (size_t i = 0; i < views.size(); ++i)
		expectSame(views[i], written[i]);
}

TEST_F(JournalTest, DiscardAndResetReplayInOrder)
{
	std::mt19937 rng(2);
	std::string err;
	{
		auto j = ViewJournal::open(path_, nullptr, nullptr, &err);
		ASSERT_TRUE(j) << err;
		for (uint64_t id = 1; id <= 3; ++id)
			ASSERT_EQ(j->appendView(makeView(id, rng), &err), 0);
		ASSERT_EQ(j->appendReset(&err), 0);
		for (uint64_t id = 4; id <= 7; ++id)
			ASSERT_EQ(j->appendView(makeView(id, rng), &err), 0);
		ASSERT_EQ(j->appendDiscard(5, &err), 0);
		ASSERT_EQ(j->appendDiscard(7, &err), 0);
		ASSERT_EQ(j->appendDiscard(42, &err), 0); // unknown id: harmless
	}
	std::vector<View> views;
	ViewJournal::LoadReport rep;
	auto j = ViewJournal::open(path_, &views, &rep, &err);
	ASSERT_TRUE(j) << err;
	ASSERT_EQ(views.size(), 2u);
	EXPECT_EQ(views[0].id, 4u);
	EXPECT_EQ(views[1].id, 6u);
	EXPECT_EQ(rep.lastViewId, 7u); // discarded ids are still never reused
	EXPECT_EQ(rep.records, 11u);
}

// A view averaged over its hold is appended again with the same id: the
// replay keeps the later record, in the view's place.
TEST_F(JournalTest, AveragedViewReplacesTheAcceptedOne)
{
	std::mt19937 rng(3);
	std::string err;
	View averaged;
	{
		auto j = ViewJournal::open(path_, nullptr, nullptr, &err);
		ASSERT_TRUE(j) << err;
		for (uint64_t id = 1; id <= 3; ++id)
			ASSERT_EQ(j->appendView(makeView(id, rng), &err), 0);
		averaged = makeView(2, rng);
		averaged.frames = 6;
		averaged.corners[5] = { 12.25f, 34.5f };
		ASSERT_EQ(j->appendView(averaged, &err), 0);
	}
	std::vector<View> views;
	ViewJournal::LoadReport rep;
	auto j = ViewJournal::open(path_, &views, &rep, &err);
	ASSERT_TRUE(j) << err;
	ASSERT_EQ(views.size(), 3u);
	EXPECT_EQ(views[0].id, 1u);
	expectSame(views[1], averaged);
	EXPECT_EQ(views[2].id, 3u);
}

TEST_F(JournalTest, BadFrameCountIsARejectedRecord)
{
	{
		// The same record with a good count is read: the helper is right.
		ViewJournal::LoadReport rep;
		const auto views = ViewJournal::replay(
			journalOf(R"({"t":"view","id":1,"frame":"a","seq":0,"ts":0,"at":0,"w":640,"h":480,"reason":"gain",)"
				  R"("held":false,"n":5,"c":[1,2,3,4]})"),
			&rep);
		ASSERT_EQ(views.size(), 1u) << rep.warning;
		EXPECT_EQ(views[0].frames, 5);
	}
	for (const char *n : { "0", "-3", "1.5", "\"8\"", "10000001" }) {
		const std::string rec = std::string(R"({"t":"view","id":1,"frame":"a","seq":0,"ts":0,"at":0,"w":640,"h":480,)") +
					R"("reason":"gain","held":false,"n":)" + n + R"(,"c":[1,2,3,4]})";
		ViewJournal::LoadReport rep;
		const std::vector<View> views = ViewJournal::replay(journalOf(rec), &rep);
		EXPECT_TRUE(views.empty()) << n;
	}
}

// A partial view (some of a ChArUco board's corners) keeps its corner ids
// across a restart; a record without ids (a whole view, as every journal
// before partial views holds) still loads, with none; bad ids are refused.
TEST_F(JournalTest, PartialViewsKeepTheirCornerIds)
{
	std::mt19937 rng(7);
	View partial = makeView(1, rng);
	partial.corners.resize(20);
	for (int i = 0; i < 20; ++i)
		partial.ids.push_back(3 * i + 1);
	const View whole = makeView(2, rng);
	std::string err;
	{
		auto j = ViewJournal::open(path_, nullptr, nullptr, &err);
		ASSERT_TRUE(j) << err;
		ASSERT_EQ(j->appendView(partial, &err), 0) << err;
		ASSERT_EQ(j->appendView(whole, &err), 0) << err;
		View mismatched = partial;
		mismatched.ids.pop_back();
		EXPECT_EQ(j->appendView(mismatched, &err), -EINVAL);
		EXPECT_NE(err.find("corner ids"), std::string::npos) << err;
	}
	std::vector<View> views;
	ViewJournal::LoadReport rep;
	auto j = ViewJournal::open(path_, &views, &rep, &err);
	ASSERT_TRUE(j) << err;
	ASSERT_EQ(views.size(), 2u) << rep.warning;
	expectSame(views[0], partial);
	expectSame(views[1], whole);
	EXPECT_TRUE(views[1].ids.empty());
	EXPECT_EQ(readAll().find("\"k\""), readAll().rfind("\"k\"")) << "only the partial view carries ids";

	const std::string head = R"({"t":"view","id":1,"frame":"a","seq":0,"ts":0,"at":0,"w":640,"h":480,)"
				 R"("reason":"gain","held":false,"c":[1,2,3,4,5,6])";
	ViewJournal::LoadReport r;
	const std::vector<View> old = ViewJournal::replay(journalOf(head + "}"), &r);
	ASSERT_EQ(old.size(), 1u) << r.warning;
	EXPECT_TRUE(old[0].ids.empty());
	const std::vector<View> withIds = ViewJournal::replay(journalOf(head + R"(,"k":[0,4,9]})"), &r);
	ASSERT_EQ(withIds.size(), 1u) << r.warning;
	EXPECT_EQ(withIds[0].ids, (std::vector<int>{ 0, 4, 9 }));
	for (const char *k : { "[0,4]", "[0,4,9,10]", "[4,0,9]", "[0,0,9]", "[-1,4,9]", "[0,4.5,9]", "\"0\"" }) {
		const std::vector<View> bad = ViewJournal::replay(journalOf(head + ",\"k\":" + k + "}"), &r);
		EXPECT_TRUE(bad.empty()) << k;
	}
}

// Each corner's covariance (the solver weighs the corners by it) survives
// the journal bit for bit; journals without it replay as views without one,
// and a malformed one refuses the record.
TEST_F(JournalTest, CornerCovariancesSurviveTheJournal)
{
	std::mt19937 rng(9);
	View measured = makeView(1, rng);
	for (size_t k = 0; k < measured.corners.size(); ++k)
		measured.cornerCovariance.push_back(cv::Vec3f(1.0f / (3.0f + k), -1e-7f * k, 2.5e-5f + 1e-9f * k));
	const View plain = makeView(2, rng);
	std::string err;
	{
		auto j = ViewJournal::open(path_, nullptr, nullptr, &err);
		ASSERT_TRUE(j) << err;
		ASSERT_EQ(j->appendView(measured, &err), 0) << err;
		ASSERT_EQ(j->appendView(plain, &err), 0) << err;
	}
	std::vector<View> views;
	ViewJournal::LoadReport rep;
	auto j = ViewJournal::open(path_, &views, &rep, &err);
	ASSERT_TRUE(j) << err;
	ASSERT_EQ(views.size(), 2u) << rep.warning;
	expectSame(views[0], measured);
	expectSame(views[1], plain);
	EXPECT_TRUE(views[1].cornerCovariance.empty());
	EXPECT_EQ(views[0].observation().cornerCovariance.size(), measured.corners.size());

	const std::string head = R"({"t":"view","id":1,"frame":"a","seq":0,"ts":0,"at":0,"w":640,"h":480,)"
				 R"("reason":"gain","held":false,"c":[1,2,3,4])";
	ViewJournal::LoadReport r;
	const std::vector<View> ok = ViewJournal::replay(journalOf(head + R"(,"s":[1e-4,0,2e-4,3e-4,-1e-5,4e-4]})"), &r);
	ASSERT_EQ(ok.size(), 1u) << r.warning;
	ASSERT_EQ(ok[0].cornerCovariance.size(), 2u);
	EXPECT_EQ(ok[0].cornerCovariance[1], cv::Vec3f(3e-4f, -1e-5f, 4e-4f));
	for (const char *s : { "[1,0,2]", "[1,0,2,3,0,4,5]", "[1,0,\"2\",3,0,4]", "[1,0,2,3,0,1e999]", "{}" }) {
		const std::vector<View> bad = ViewJournal::replay(journalOf(head + ",\"s\":" + s + "}"), &r);
		EXPECT_TRUE(bad.empty()) << s;
	}
}

TEST_F(JournalTest, TornTailIsDroppedAndTruncatedAtEveryCutPoint)
{
	std::mt19937 rng(3);
	std::string err;
	size_t sizeAfterTwo = 0;
	{
		auto j = ViewJournal::open(path_, nullptr, nullptr, &err);
		ASSERT_TRUE(j) << err;
		ASSERT_EQ(j->appendView(makeView(1, rng), &err), 0);
		ASSERT_EQ(j->appendView(makeView(2, rng), &err), 0);
		sizeAfterTwo = readAll().size();
		ASSERT_EQ(j->appendView(makeView(3, rng), &err), 0);
	}
	const std::string full = readAll();
	ASSERT_GT(full.size(), sizeAfterTwo);
	// Cut the last record at a spread of points, from just its first byte up to one byte short.
	for (size_t cut = sizeAfterTwo + 1; cut < full.size(); cut += 37) {
		writeAll(full.substr(0, cut));
		std::vector<View> views;
		ViewJournal::LoadReport rep;
		auto j = ViewJournal::open(path_, &views, &rep, &err);
		ASSERT_TRUE(j) << err;
		EXPECT_TRUE(rep.tornTail) << cut;
		EXPECT_FALSE(rep.corrupt) << cut;
		EXPECT_FALSE(rep.warning.empty());
		EXPECT_EQ(views.size(), 2u) << cut;
		EXPECT_EQ(readAll().size(), sizeAfterTwo) << "not truncated at cut " << cut;
		// Appending after the truncation gives a clean journal again.
		ASSERT_EQ(j->appendView(makeView(9, rng), &err), 0);
		j.reset();
		views.clear();
		j = ViewJournal::open(path_, &views, &rep, &err);
		ASSERT_TRUE(j) << err;
		EXPECT_FALSE(rep.tornTail);
		ASSERT_EQ(views.size(), 3u);
		EXPECT_EQ(views[2].id, 9u);
	}
}

TEST_F(JournalTest, FlippedByteInLastRecordIsTornTail)
{
	std::mt19937 rng(4);
	std::string err;
	{
		auto j = ViewJournal::open(path_, nullptr, nullptr, &err);
		ASSERT_TRUE(j);
		ASSERT_EQ(j->appendView(makeView(1, rng), &err), 0);
		ASSERT_EQ(j->appendView(makeView(2, rng), &err), 0);
	}
	std::string data = readAll();
	data[data.size() - 10] ^= 0x20;
	ViewJournal::LoadReport rep;
	auto views = ViewJournal::replay(data, &rep);
	EXPECT_TRUE(rep.tornTail);
	EXPECT_EQ(views.size(), 1u);
	EXPECT_EQ(rep.records, 1u);
}

TEST_F(JournalTest, CorruptionBeforeTheLastRecordKeepsThePrefixAndIsReported)
{
	std::mt19937 rng(5);
	std::string err;
	size_t afterOne = 0;
	{
		auto j = ViewJournal::open(path_, nullptr, nullptr, &err);
		ASSERT_TRUE(j);
		ASSERT_EQ(j->appendView(makeView(1, rng), &err), 0);
		afterOne = readAll().size();
		ASSERT_EQ(j->appendView(makeView(2, rng), &err), 0);
		ASSERT_EQ(j->appendView(makeView(3, rng), &err), 0);
	}
	std::string data = readAll();
	data[afterOne + 20] ^= 0x01; // inside the second record's payload
	writeAll(data);
	std::vector<View> views;
	ViewJournal::LoadReport rep;
	auto j = ViewJournal::open(path_, &views, &rep, &err);
	ASSERT_TRUE(j) << err;
	EXPECT_TRUE(rep.corrupt);
	EXPECT_FALSE(rep.tornTail);
	ASSERT_EQ(views.size(), 1u);
	EXPECT_EQ(views[0].id, 1u);
	EXPECT_NE(rep.warning.find("corrupt"), std::string::npos);
	struct stat st {};
	EXPECT_EQ(stat((path_ + ".corrupt").c_str(), &st), 0) << "original not kept aside";
	EXPECT_EQ(size_t(st.st_size), data.size());
	EXPECT_EQ(readAll().size(), afterOne);
}

TEST_F(JournalTest, NotAJournalIsRejectedWithoutViews)
{
	ViewJournal::LoadReport rep;
	auto views = ViewJournal::replay("hello world, this is no journal", &rep);
	EXPECT_TRUE(views.empty());
	EXPECT_TRUE(rep.corrupt);
	views = ViewJournal::replay("CALIB", &rep);
	EXPECT_TRUE(views.empty());
	EXPECT_TRUE(rep.tornTail);
	views = ViewJournal::replay("", &rep);
	EXPECT_TRUE(views.empty());
	EXPECT_FALSE(rep.tornTail);
	EXPECT_FALSE(rep.corrupt);
}

TEST_F(JournalTest, RejectsNonFiniteCorners)
{
	std::mt19937 rng(6);
	std::string err;
	auto j = ViewJournal::open(path_, nullptr, nullptr, &err);
	ASSERT_TRUE(j);
	View v = makeView(1, rng);
	v.corners[3].x = std::numeric_limits<float>::quiet_NaN();
	EXPECT_EQ(j->appendView(v, &err), -EINVAL);
	EXPECT_FALSE(err.empty());
	v = makeView(2, rng);
	v.corners.clear();
	EXPECT_EQ(j->appendView(v, &err), -EINVAL);
}

TEST_F(JournalTest, SecondOpenOfTheSameJournalIsRefused)
{
	std::string err;
	auto a = ViewJournal::open(path_, nullptr, nullptr, &err);
	ASSERT_TRUE(a) << err;
	auto b = ViewJournal::open(path_, nullptr, nullptr, &err);
	EXPECT_FALSE(b);
	EXPECT_NE(err.find("in use"), std::string::npos) << err;
}

// Random mutations of a valid journal: replay must neither crash nor return a view
// that was not in the input, and must be deterministic.
TEST_F(JournalTest, ReplaySurvivesRandomMutations)
{
	std::mt19937 rng(7);
	std::string err;
	{
		auto j = ViewJournal::open(path_, nullptr, nullptr, &err);
		ASSERT_TRUE(j);
		for (uint64_t id = 1; id <= 4; ++id)
			ASSERT_EQ(j->appendView(makeView(id, rng), &err), 0);
		ASSERT_EQ(j->appendDiscard(2, &err), 0);
	}
	const std::string good = readAll();
	std::uniform_int_distribution<size_t> pos(0, good.size() - 1);
	std::uniform_int_distribution<int> byte(0, 255);
	for (int iter = 0; iter < 3000; ++iter) {
		std::string d = good;
		const int edits = 1 + iter % 4;
		for (int e = 0; e < edits; ++e) {
			switch ((iter + e) % 3) {
			case 0: d[pos(rng) % d.size()] = char(byte(rng)); break;
			case 1: d.resize(pos(rng) % (d.size() + 1)); break;
			default: d.insert(pos(rng) % (d.size() + 1), 1, char(byte(rng))); break;
			}
			if (d.empty())
				break;
		}
		ViewJournal::LoadReport rep1, rep2;
		const auto v1 = ViewJournal::replay(d, &rep1);
		const auto v2 = ViewJournal::replay(d, &rep2);
		ASSERT_EQ(v1.size(), v2.size());
		EXPECT_LE(rep1.goodBytes, d.size());
		for (const auto &v : v1) {
			EXPECT_GE(v.id, 1u);
			EXPECT_LE(v.id, 4u);
			EXPECT_EQ(v.corners.size(), 54u);
		}
	}
}
