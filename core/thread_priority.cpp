#include "thread_priority.h"

#include <algorithm>
#include <cerrno>
#include <sys/resource.h>
#include <sys/syscall.h>
#include <unistd.h>

namespace calibd {

int lowerThisThreadPriority(int increment)
{
	// PRIO_PROCESS with a thread id: on Linux the one thread, not the process.
	const auto tid = static_cast<id_t>(::syscall(SYS_gettid));
	errno = 0;
	const int now = ::getpriority(PRIO_PROCESS, tid);
	if (now == -1 && errno != 0)
		return -errno;
	if (::setpriority(PRIO_PROCESS, tid, std::min(19, now + increment)) < 0)
		return -errno;
	return 0;
}

} // namespace calibd
