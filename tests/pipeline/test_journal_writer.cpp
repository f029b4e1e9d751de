// JournalWriter and ViewStore: records reach the journal in the order of the
// changes, queuing never waits for the disk, errors are reported.
#include <cerrno>
#include <chrono>
#include <condition_variable>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <memory>
#include <mutex>
#include <thread>
#include <unistd.h>

#include <gtest/gtest.h>

#include "journal_writer.h"
#include "view_journal.h"
#include "view_store.h"

using namespace calibd;
using namespace std::chrono_literals;
namespace fs = std::filesystem;

namespace {

class Journal : public ::testing::Test {
protected:
	void SetUp() override
	{
		char tmpl[] = "/tmp/calibd-journal-writer-XXXXXX";
		ASSERT_NE(mkdtemp(tmpl), nullptr);
		dir_ = tmpl;
	}
	void TearDown() override
	{
		std::error_code ec;
		fs::remove_all(dir_, ec);
	}
	std::string path() const { return (dir_ / "views.journal").string(); }

	std::unique_ptr<ViewJournal> open()
	{
		std::vector<View> v;
		ViewJournal::LoadReport r;
		std::string err;
		auto j = ViewJournal::open(path(), &v, &r, &err);
		EXPECT_NE(j, nullptr) << err;
		return j;
	}
	// What the file holds (read as bytes: the writer keeps the journal locked).
	std::vector<View> onDisk() const
	{
		std::ifstream in(path(), std::ios::binary);
		const std::string data((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
		ViewJournal::LoadReport report;
		return ViewJournal::replay(data, &report);
	}
	std::vector<uint64_t> idsOnDisk() const
	{
		const std::vector<View> views = onDisk();
		std::vector<uint64_t> ids;
		for (const View &v : views)
			ids.push_back(v.id);
		return ids;
	}

	fs::path dir_;
};

View view(uint64_t id)
{
	View v;
	v.id = id;
	v.frameName = "f" + std::to_string(id);
	v.imageSize = cv::Size(640, 480);
	v.corners = { cv::Point2f(1.f * id, 2.f), cv::Point2f(3.f, 4.f) };
	return v;
}

} // namespace

TEST_F(Journal, RecordsAreWrittenInTheOrderTheyWereQueued)
{
	JournalWriter w(open(), "cam");
	w.appendView(view(1));
	w.appendView(view(2));
	w.appendDiscard(1);
	w.appendReset();
	w.appendView(view(3));
	w.waitWritten(w.appendView(view(4)));
	EXPECT_EQ(w.error(), "");
	EXPECT_EQ(idsOnDisk(), (std::vector<uint64_t>{ 3, 4 }));
}

TEST_F(Journal, QueuingDoesNotWaitForASlowSync)
{
	// A sync that lasts until the test lets it go; a watchdog lets it go after
	// a while, so that a writer that makes queuing wait fails instead of hanging.
	struct Gate {
		std::mutex m;
		std::condition_variable cv;
		bool open = false;
		int syncs = 0;
	};
	auto gate = std::make_shared<Gate>();
	auto journal = open();
	journal->setSyncFunction([gate](int fd) {
		std::unique_lock lock(gate->m);
		gate->syncs++;
		gate->cv.notify_all();
		gate->cv.wait(lock, [&] { return gate->open; });
		return fdatasync(fd);
	});
	auto letGo = [gate] {
		std::lock_guard lock(gate->m);
		gate->open = true;
		gate->cv.notify_all();
	};
	std::thread watchdog([gate, letGo] {
		std::unique_lock lock(gate->m);
		gate->cv.wait_for(lock, 10s, [&] { return gate->open; });
		lock.unlock();
		letGo();
	});
	JournalWriter w(std::move(journal), "cam");
	w.appendView(view(1));
	{
		// The writer is in the first sync: what follows is queued behind it.
		std::unique_lock lock(gate->m);
		EXPECT_TRUE(gate->cv.wait_for(lock, 10s, [&] { return gate->syncs > 0; })) << "the sync hook was not used";
	}
	w.appendView(view(2));
	const uint64_t last = w.appendView(view(3));
	(void)w.error();
	bool queuedWhileSyncing = false;
	{
		std::lock_guard lock(gate->m);
		queuedWhileSyncing = !gate->open;
	}
	EXPECT_TRUE(queuedWhileSyncing) << "queuing or error() waited for the sync";
	letGo();
	watchdog.join();
	w.waitWritten(last);
	EXPECT_EQ(idsOnDisk(), (std::vector<uint64_t>{ 1, 2, 3 }));
}

TEST_F(Journal, AFailedSyncIsReportedAndClearedByTheNextGoodAppend)
{
	auto journal = open();
	auto fail = std::make_shared<std::atomic<bool>>(true);
	journal->setSyncFunction([fail](int fd) {
		if (*fail) {
			errno = EIO;
			return -1;
		}
		return fdatasync(fd);
	});
	JournalWriter w(std::move(journal), "cam");
	EXPECT_FALSE(w.waitWritten(w.appendView(view(1)))) << "a failed append counted as written";
	EXPECT_NE(w.error().find("cannot sync view journal"), std::string::npos) << w.error();
	*fail = false;
	EXPECT_TRUE(w.waitWritten(w.appendView(view(2))));
	EXPECT_EQ(w.error(), "");
}

TEST_F(Journal, TheWriterWritesWhatIsQueuedBeforeItStops)
{
	{
		auto journal = open();
		journal->setSyncFunction([](int fd) {
			std::this_thread::sleep_for(50ms);
			return fdatasync(fd);
		});
		JournalWriter w(std::move(journal), "cam");
		for (uint64_t id = 1; id <= 4; id++)
			w.appendView(view(id));
	}
	EXPECT_EQ(idsOnDisk(), (std::vector<uint64_t>{ 1, 2, 3, 4 }));
}

TEST_F(Journal, TheStoreJournalsItsChangesInOrder)
{
	ViewStore store;
	store.restore(dir_.string(), std::make_shared<JournalWriter>(open(), "cam"), {}, 0, "");
	View a = view(0), b = view(0), c = view(0);
	store.add(&a);
	store.add(&b);
	ViewStore::Ticket t;
	ASSERT_TRUE(store.replaceCorners(b.id, { cv::Point2f(9.f, 9.f) }, 3, &t));
	EXPECT_TRUE(store.discard(a.id, &t));
	EXPECT_FALSE(store.discard(a.id, &t));
	store.add(&c).wait();
	EXPECT_EQ(store.journalError(), "");
	const std::vector<View> views = onDisk();
	ASSERT_EQ(views.size(), 2u);
	EXPECT_EQ(views[0].id, b.id);
	EXPECT_EQ(views[0].frames, 3);
	EXPECT_EQ(views[0].corners, (std::vector<cv::Point2f>{ cv::Point2f(9.f, 9.f) }));
	EXPECT_EQ(views[1].id, c.id);
}

TEST(ViewStore, IdsIncreaseAndAreNeverReusedAfterARestore)
{
	ViewStore store;
	store.restore("", nullptr, { view(2) }, 5, "no journal: disk full");
	EXPECT_EQ(store.size(), 1u);
	EXPECT_EQ(store.journalError(), "no journal: disk full");
	View v;
	store.add(&v).wait(); // no journal: returns at once
	EXPECT_EQ(v.id, 6u);
	store.reset().wait();
	View w;
	store.add(&w);
	EXPECT_EQ(w.id, 7u);
	EXPECT_EQ(store.size(), 1u);
}

TEST(ViewStore, ASnapshotDoesNotChangeWhenTheStoreDoes)
{
	ViewStore store;
	View a;
	store.add(&a);
	const ViewStore::Views before = store.snapshot();
	View b;
	store.add(&b);
	ViewStore::Ticket t;
	store.discard(a.id, &t);
	ASSERT_EQ(before->size(), 1u);
	EXPECT_EQ((*before)[0].id, a.id);
	ASSERT_EQ(store.snapshot()->size(), 1u);
	EXPECT_EQ((*store.snapshot())[0].id, b.id);
	EXPECT_FALSE(store.replaceCorners(a.id, {}, 2, &t)) << "a discarded view cannot be averaged into";
}

// A discard or a reset is on disk once its ticket has been waited for, however
// slow the disk: the operator is told "discarded" only then.
TEST_F(Journal, ADiscardAndAResetAreOnDiskOnceWaitedFor)
{
	auto journal = open();
	journal->setSyncFunction([](int fd) {
		std::this_thread::sleep_for(30ms);
		return fdatasync(fd);
	});
	ViewStore store;
	store.restore(dir_.string(), std::make_shared<JournalWriter>(std::move(journal), "cam"), {}, 0, "");
	View a = view(0), b = view(0);
	store.add(&a);
	store.add(&b);
	ViewStore::Ticket t;
	ASSERT_TRUE(store.discard(a.id, &t));
	t.wait();
	EXPECT_EQ(idsOnDisk(), (std::vector<uint64_t>{ b.id }));
	store.reset().wait();
	EXPECT_TRUE(onDisk().empty());
}

// A view reset (or discarded) while its record was being written is not
// announced; a kept one is, and under the store's lock.
TEST(ViewStore, OnlyAKeptViewIsAnnounced)
{
	ViewStore store;
	View a, b;
	store.add(&a);
	store.add(&b);
	ViewStore::Ticket t;
	store.discard(a.id, &t);
	int told = 0;
	EXPECT_FALSE(store.whileKept(a.id, [&] { told++; }));
	EXPECT_TRUE(store.whileKept(b.id, [&] { told++; }));
	EXPECT_EQ(told, 1);
	store.reset();
	EXPECT_FALSE(store.whileKept(b.id, [&] { told++; }));
	EXPECT_EQ(told, 1);
}
