// Compiled into every binary of a ThreadSanitizer build (CALIBD_SANITIZE=thread) that
// uses OpenCV, and into nothing else. It runs before main(), before any thread exists.
//
// OpenCV is not instrumented, and TSan cannot see the synchronization it does inside
// itself; two kinds of it would be reported as races in every test:
//  - parallel_for_ runs on TBB's worker threads and hands the results back through
//    TBB's own synchronization: every buffer allocated on a worker and freed by the
//    caller (and every std::vector access inlined from our headers in between) looks
//    like a race. With OpenCV's pool off, each OpenCV call runs on the thread that
//    makes it, so the threads TSan checks are calibd's own: capture, detection,
//    solver, supervisor, event loop.
//  - the image codec registry is built on first use behind a function-local static
//    whose guard OpenCV's code checks inline: the second replay thread to decode an
//    image reads the registry without a synchronization TSan can see. Building it
//    here, before any thread starts, orders it before every thread.
// Release builds keep the pool and the lazy registry.
//
// The suppressions (tests/tsan.supp) are the default of every such binary, so that
// a test binary run by hand or by the build (gtest test discovery) uses them too;
// TSAN_OPTIONS still overrides.
#include <opencv2/core/utility.hpp>
#include <opencv2/imgcodecs.hpp>

#include "calibd_tsan.h"

extern "C" const char *__tsan_default_options()
{
	return "suppressions=" CALIBD_TSAN_SUPPRESSIONS;
}

namespace {

[[maybe_unused]] const bool kOpenCvPrepared = [] {
	cv::setNumThreads(0);
	(void)cv::haveImageWriter(".png");
	return true;
}();

} // namespace
