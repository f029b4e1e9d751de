/* LD_PRELOAD shim for the system tests: fdatasync() first sleeps
 * CALIBD_SLOW_FDATASYNC_MS milliseconds (a slow disk) and, when
 * CALIBD_SLOW_FDATASYNC_LOG names a file, appends a line to it (so the test
 * knows the shim was in the path). Only the view journal calls fdatasync. */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <errno.h>
#include <fcntl.h>
#include <stdlib.h>
#include <time.h>
#include <unistd.h>

static int (*realFdatasync)(int);

__attribute__((constructor)) static void resolve(void)
{
	realFdatasync = (int (*)(int))dlsym(RTLD_NEXT, "fdatasync");
}

int fdatasync(int fd)
{
	const char *ms = getenv("CALIBD_SLOW_FDATASYNC_MS");
	if (ms) {
		const long v = atol(ms);
		struct timespec ts = { v / 1000, (v % 1000) * 1000000L };
		while (nanosleep(&ts, &ts) < 0 && errno == EINTR) {
		}
	}
	const char *log = getenv("CALIBD_SLOW_FDATASYNC_LOG");
	if (log) {
		const int lfd = open(log, O_WRONLY | O_APPEND | O_CREAT | O_CLOEXEC, 0644);
		if (lfd >= 0) {
			if (write(lfd, "sync\n", 5) < 0) {
				/* nothing to do: the test counts the lines it finds */
			}
			close(lfd);
		}
	}
	return realFdatasync ? realFdatasync(fd) : 0;
}
