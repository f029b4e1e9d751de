// keepFreedMemory(): a block freed and allocated again costs no fresh pages, as
// a solve after a solve should not. Under the sanitizers the allocator is theirs.
#include <cstdlib>
#include <cstring>
#include <sys/resource.h>
#include <vector>

#include <gtest/gtest.h>

#include "memory_policy.h"

namespace {

long minorFaults()
{
	rusage ru{};
	getrusage(RUSAGE_THREAD, &ru);
	return ru.ru_minflt;
}

// Minor faults of allocating, touching and freeing 4 MiB in 64 KiB blocks (as a
// solve's many buffers: each below the size glibc maps on its own, so from the
// heap; freed, the heap's top is 4 MiB free, which glibc trims by default).
long faultsOfBlocks()
{
	constexpr size_t kBlock = 64 << 10, kCount = 64;
	const long before = minorFaults();
	std::vector<char *> blocks;
	for (size_t i = 0; i < kCount; ++i) {
		char *p = static_cast<char *>(std::malloc(kBlock));
		std::memset(p, 1, kBlock);
		blocks.push_back(p);
	}
	for (auto it = blocks.rbegin(); it != blocks.rend(); ++it)
		std::free(*it);
	return minorFaults() - before;
}

bool sanitized()
{
#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__)
	return true;
#else
	return false;
#endif
}

} // namespace

TEST(MemoryPolicy, ABlockFreedIsReusedWithoutFreshPages)
{
	if (sanitized())
		GTEST_SKIP() << "a sanitizer's allocator: glibc's thresholds do not apply";
	faultsOfBlocks(); // the heap grows from the kernel
	const long byDefault = faultsOfBlocks();
	EXPECT_GT(byDefault, 256) << "the allocator's defaults give 4 MiB freed back and map it in again";
	calibd::keepFreedMemory();
	faultsOfBlocks();
	const long kept = faultsOfBlocks();
	EXPECT_LT(kept, 16) << "pages mapped in again for blocks freed just before (by default " << byDefault << ")";
}
