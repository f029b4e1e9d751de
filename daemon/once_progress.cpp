#include "once_progress.h"

#include <cstdio>

namespace calibd {

std::string progressText(const PipelineCounters &c, const std::optional<double> &rms)
{
	char buf[160];
	int n = snprintf(buf, sizeof(buf), "%llu frames looked at, %llu boards, %llu views kept",
			 static_cast<unsigned long long>(c.frames.processed),
			 static_cast<unsigned long long>(c.frames.detected),
			 static_cast<unsigned long long>(c.frames.kept));
	if (rms && n > 0 && size_t(n) < sizeof(buf))
		snprintf(buf + n, sizeof(buf) - size_t(n), ", RMS %.3f px", *rms);
	return buf;
}

ProgressLine::ProgressLine(const Pipeline &pipeline, FILE *out, bool enabled, std::chrono::milliseconds period)
	: pipeline_(pipeline), out_(out), period_(period)
{
	if (enabled)
		thread_ = std::thread([this] { run(); });
}

ProgressLine::~ProgressLine()
{
	stop();
}

void ProgressLine::stop()
{
	{
		std::lock_guard lock(mutex_);
		if (stop_)
			return;
		stop_ = true;
	}
	wake_.notify_all();
	if (thread_.joinable())
		thread_.join();
}

void ProgressLine::run()
{
	std::unique_lock lock(mutex_);
	while (!wake_.wait_for(lock, period_, [this] { return stop_; })) {
		lock.unlock(); // stop() does not wait for a terminal write
		show(false);
		lock.lock();
	}
	lock.unlock();
	show(false); // the figures at the end, then the line is cleared for the result
	show(true);
}

void ProgressLine::show(bool last)
{
	// \r back to the start of the line, \033[K clears what a longer line left.
	if (last) {
		fputs("\r\033[K", out_);
	} else {
		const std::string text = progressText(pipeline_.counters(), pipeline_.summary().rms);
		fprintf(out_, "\r%s\033[K", text.c_str());
	}
	fflush(out_);
}

} // namespace calibd
