#include "memory_policy.h"

#include <cstdlib> // defines __GLIBC__ where the C library is glibc

#if defined(__GLIBC__)
#include <malloc.h>
#endif

namespace calibd {

void keepFreedMemory()
{
#if defined(__GLIBC__)
	// Blocks up to 32 MiB come from the heap (a 1920x1080 frame is 2 MiB), and up
	// to 64 MiB of free heap stays mapped.
	mallopt(M_MMAP_THRESHOLD, 32 << 20);
	mallopt(M_TRIM_THRESHOLD, 64 << 20);
#endif
}

} // namespace calibd
