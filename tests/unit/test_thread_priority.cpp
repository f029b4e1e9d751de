// lowerThisThreadPriority: the calling thread's nice value goes up by the
// increment, the other threads' does not (the capture threads keep theirs),
// and a thread it starts inherits it (the detector's search threads).
#include <cerrno>
#include <sys/resource.h>
#include <sys/syscall.h>
#include <thread>
#include <unistd.h>

#include <gtest/gtest.h>

#include "thread_priority.h"

using namespace calibd;

namespace {

int niceOfThisThread()
{
	return ::getpriority(PRIO_PROCESS, static_cast<id_t>(::syscall(SYS_gettid)));
}

} // namespace

TEST(ThreadPriority, LowersTheCallingThreadAloneAndItsChildren)
{
	const int mine = niceOfThisThread();
	if (mine + kBackgroundNice > 19)
		GTEST_SKIP() << "this process already runs at nice " << mine;
	int lowered = 0, child = 0, rc = -1;
	std::thread t([&] {
		rc = lowerThisThreadPriority();
		lowered = niceOfThisThread();
		std::thread c([&] { child = niceOfThisThread(); });
		c.join();
	});
	t.join();
	EXPECT_EQ(rc, 0);
	EXPECT_EQ(lowered, mine + kBackgroundNice);
	EXPECT_EQ(child, mine + kBackgroundNice);
	EXPECT_EQ(niceOfThisThread(), mine); // the caller's thread only
}

TEST(ThreadPriority, StopsAtTheLowestPriority)
{
	int lowered = 0, rc = -1;
	std::thread t([&] {
		rc = lowerThisThreadPriority(100);
		lowered = niceOfThisThread();
	});
	t.join();
	EXPECT_EQ(rc, 0);
	EXPECT_EQ(lowered, 19);
}
