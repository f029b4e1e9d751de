// Linked into every binary of a ThreadSanitizer build (CALIBD_SANITIZE=thread), and
// into nothing else.
//
// OpenCV (Debian's build) runs parallel_for_ on TBB's worker threads and hands the
// results back through TBB's own synchronization, which is not instrumented: TSan
// cannot see it, and reports every buffer allocated on a TBB worker and freed by the
// caller (and every std::vector access inlined from our headers in between) as a
// race. With OpenCV's pool off, each OpenCV call runs on the thread that makes it, so
// the threads TSan checks are calibd's own: capture, detection, solver, supervisor,
// event loop. Release builds keep the pool.
#include <opencv2/core/utility.hpp>

namespace {

[[maybe_unused]] const bool kOpenCvPoolOff = [] {
	cv::setNumThreads(0);
	return true;
}();

} // namespace
