#include "replay_source.h"

#include "component_log.h"
#include "image_file.h"
#include "uri_query.h"

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <ctime>
#include <glob.h>
#include <pthread.h>
#include <limits.h>
#include <stdlib.h>
#include <sys/stat.h>

#include <deque>
#include <filesystem>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

namespace calibd {

namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

std::string lower(std::string s)
{
	std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
	return s;
}

bool hasImageExtension(const std::string &path)
{
	static const char *const kExt[] = { ".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".pgm",
					    ".ppm", ".pnm", ".pbm", ".webp", ".jp2", ".exr", ".hdr" };
	const std::string ext = lower(fs::path(path).extension().string());
	return std::any_of(std::begin(kExt), std::end(kExt), [&](const char *e) { return ext == e; });
}

bool isDigit(char c)
{
	return c >= '0' && c <= '9';
}

// Natural order: runs of digits compare by value ("left2" < "left10"), the rest
// case-insensitively; ties are broken by the plain byte order.
bool naturalLess(const std::string &a, const std::string &b)
{
	size_t i = 0, j = 0;
	while (i < a.size() && j < b.size()) {
		if (isDigit(a[i]) && isDigit(b[j])) {
			size_t ie = i, je = j;
			while (ie < a.size() && isDigit(a[ie]))
				++ie;
			while (je < b.size() && isDigit(b[je]))
				++je;
			size_t iz = i, jz = j;
			while (iz + 1 < ie && a[iz] == '0')
				++iz;
			while (jz + 1 < je && b[jz] == '0')
				++jz;
			const size_t la = ie - iz, lb = je - jz;
			if (la != lb)
				return la < lb;
			const int c = a.compare(iz, la, b, jz, lb);
			if (c != 0)
				return c < 0;
			i = ie;
			j = je;
			continue;
		}
		const char ca = static_cast<char>(std::tolower(static_cast<unsigned char>(a[i])));
		const char cb = static_cast<char>(std::tolower(static_cast<unsigned char>(b[j])));
		if (ca != cb)
			return ca < cb;
		++i;
		++j;
	}
	if (a.size() - i != b.size() - j)
		return a.size() - i < b.size() - j;
	return a < b;
}

void sortNatural(std::vector<std::string> *paths)
{
	std::sort(paths->begin(), paths->end(), [](const std::string &a, const std::string &b) {
		return naturalLess(fs::path(a).filename().string(), fs::path(b).filename().string()) ||
		       (fs::path(a).filename() == fs::path(b).filename() && a < b);
	});
}

bool hasGlobChars(const std::string &s)
{
	return s.find_first_of("*?[") != std::string::npos;
}

std::string canonicalPath(const std::string &path)
{
	char buf[PATH_MAX];
	if (realpath(path.c_str(), buf))
		return buf;
	return path;
}

bool isRegularFile(const std::string &path)
{
	struct stat st{};
	return ::stat(path.c_str(), &st) == 0 && S_ISREG(st.st_mode);
}

// Splits "PATH?k=v&k=v" at the last '?' that starts a well-formed query; a '?'
// that does not (a glob's single-character wildcard) stays in the path.
void splitQuery(const std::string &rest, std::string *path, std::string *query)
{
	const auto qm = rest.rfind('?');
	if (qm != std::string::npos) {
		const std::string q = rest.substr(qm + 1);
		bool wellFormed = !q.empty();
		size_t start = 0;
		while (wellFormed && start <= q.size()) {
			const auto amp = q.find('&', start);
			const std::string item = q.substr(start, amp == std::string::npos ? std::string::npos : amp - start);
			const auto eq = item.find('=');
			wellFormed = eq != std::string::npos && eq > 0 &&
				     std::all_of(item.begin(), item.begin() + eq, [](unsigned char c) {
					     return std::isalnum(c) || c == '_' || c == '-';
				     });
			if (amp == std::string::npos)
				break;
			start = amp + 1;
		}
		if (wellFormed) {
			*path = rest.substr(0, qm);
			*query = q;
			return;
		}
	}
	*path = rest;
	query->clear();
}

// The video file at `path` through FFmpeg; nullptr when it cannot be opened.
std::unique_ptr<cv::VideoCapture> openVideo(const std::string &path)
{
	auto video = std::make_unique<cv::VideoCapture>();
	try {
		if (video->open(path, cv::CAP_FFMPEG))
			return video;
	} catch (const cv::Exception &) {
	}
	return nullptr;
}

} // namespace

std::unique_ptr<FrameSource> ReplaySource::create(const std::string &rest, std::string *error)
{
	auto fail = [&](const std::string &why) -> std::unique_ptr<FrameSource> {
		if (error)
			*error = "source 'replay:" + rest + "': " + why;
		return nullptr;
	};

	auto src = std::make_unique<ReplaySource>(Key{});
	src->uri_ = "replay:" + rest;

	std::string path, query, why;
	splitQuery(rest, &path, &query);
	if (path.empty())
		return fail("no path given (expected replay:<directory | glob | video file>[?fps=N][&loop=1][&realtime=0][&clock=recording][&cache=MB])");
	if (!src->parseOptions(query, &why))
		return fail(why);
	struct stat st{};
	if (::stat(path.c_str(), &st) == 0) {
		if (!src->openPath(path, st, &why))
			return fail(why);
	} else if (hasGlobChars(path)) {
		if (!src->openGlob(path, &why))
			return fail(why);
	} else {
		return fail(std::string("cannot access path: ") + std::strerror(errno));
	}
	if (!src->realtime_ && !(src->fps_ > 0.0))
		return fail("realtime=0 needs fps=N (the frame rate the timestamps are made at)");
	if (src->recordingClock_ && !(src->fps_ > 0.0))
		return fail("clock=recording needs fps=N (the frame rate the timestamps are made at)");
	sortNatural(&src->files_);
	return src;
}

bool ReplaySource::parseOptions(const std::string &query, std::string *why)
{
	std::vector<std::pair<std::string, std::string>> items;
	if (!parseUriQuery(query, &items, why))
		return false;
	for (const auto &[key, value] : items) {
		if (key == "fps") {
			char *end = nullptr;
			errno = 0;
			const double v = std::strtod(value.c_str(), &end);
			if (value.empty() || errno || *end || !std::isfinite(v) || v <= 0.0 || v > 1000.0) {
				*why = "fps '" + value + "' must be a number > 0 and <= 1000";
				return false;
			}
			fps_ = v;
		} else if (key == "loop" || key == "realtime") {
			bool *flag = key == "loop" ? &loop_ : &realtime_;
			if (value == "1" || value == "true" || value == "yes") {
				*flag = true;
			} else if (value == "0" || value == "false" || value == "no") {
				*flag = false;
			} else {
				*why = key + " '" + value + "' must be 0 or 1";
				return false;
			}
		} else if (key == "clock") {
			if (value != "recording" && value != "delivery") {
				*why = "clock '" + value + "' must be recording or delivery";
				return false;
			}
			recordingClock_ = value == "recording";
		} else if (key == "cache") {
			char *end = nullptr;
			errno = 0;
			const unsigned long long mb = std::strtoull(value.c_str(), &end, 10);
			if (value.empty() || value[0] == '-' || errno || *end || mb > (1ull << 20)) {
				*why = "cache '" + value + "' must be a whole number of MB, 0 to 1048576";
				return false;
			}
			cacheBudgetBytes_ = static_cast<uint64_t>(mb) << 20;
		} else {
			*why = "unknown option '" + key + "' (known: fps, loop, realtime, clock, cache)";
			return false;
		}
	}
	return true;
}

bool ReplaySource::openPath(const std::string &path, const struct stat &st, std::string *why)
{
	canonical_ = canonicalPath(path);
	if (S_ISDIR(st.st_mode)) {
		std::error_code ec;
		fs::directory_iterator it(path, ec);
		if (ec) {
			*why = "cannot list directory: " + ec.message();
			return false;
		}
		for (const auto &entry : it) {
			const std::string p = entry.path().string();
			if (hasImageExtension(p) && isRegularFile(p))
				files_.push_back(p);
		}
		*why = "directory has no image files (png, jpg, bmp, tif, pgm, ppm, webp, ...)";
		return !files_.empty();
	}
	if (S_ISREG(st.st_mode) && hasImageExtension(path)) {
		files_.push_back(path);
		return true;
	}
	if (!S_ISREG(st.st_mode)) {
		*why = "not a directory, an image or a video file";
		return false;
	}
	isVideoFile_ = true;
	video_ = openVideo(path);
	*why = "not an image and cannot be opened as a video file";
	return video_ != nullptr;
}

bool ReplaySource::openGlob(const std::string &pattern, std::string *why)
{
	glob_t g{};
	const int rc = ::glob(pattern.c_str(), GLOB_NOSORT, nullptr, &g);
	if (rc == 0)
		for (size_t i = 0; i < g.gl_pathc; ++i)
			if (isRegularFile(g.gl_pathv[i]))
				files_.push_back(g.gl_pathv[i]);
	globfree(&g);
	if (rc != 0 && rc != GLOB_NOMATCH) {
		*why = rc == GLOB_NOSPACE ? "glob ran out of memory" : "glob failed (read error)";
		return false;
	}
	if (files_.empty()) {
		*why = "the pattern matches no files";
		return false;
	}
	const fs::path p(pattern);
	const std::string dir = p.has_parent_path() ? p.parent_path().string() : ".";
	canonical_ = hasGlobChars(dir) ? pattern : canonicalPath(dir) + "/" + p.filename().string();
	return true;
}

ReplaySource::ReplaySource(Key)
{
}

ReplaySource::~ReplaySource()
{
	stop();
}

int ReplaySource::open()
{
	if (isVideoFile_ && (!video_ || !video_->isOpened())) {
		const std::string path = canonical_;
		video_ = openVideo(path);
		if (!video_) {
			lastError_ = "replay: cannot open video file '" + path + "'";
			return -ENOENT;
		}
		videoIndex_ = 0;
	}
	logs::replay().info("opened {}{}", describe(), paced() ? "" : ": as fast as the pipeline takes them");
	return 0;
}

int ReplaySource::start(FrameCallback onFrame, EventCallback onEvent)
{
	if (thread_.joinable()) {
		if (thread_.get_id() == std::this_thread::get_id()) {
			lastError_ = "replay: start() called from the frame callback";
			return -EDEADLK;
		}
		bool running;
		{
			std::lock_guard<std::mutex> lock(mutex_);
			running = !stop_;
		}
		if (running) {
			lastError_ = "replay: already started";
			return -EBUSY;
		}
		thread_.join();
	}
	if (isVideoFile_ && (!video_ || !video_->isOpened())) {
		lastError_ = "replay: not open";
		return -EBADF;
	}
	if (ended_) {
		// The sequence had ended: start over.
		ended_ = false;
		position_ = 0;
		if (isVideoFile_) {
			video_->set(cv::CAP_PROP_POS_FRAMES, 0);
			videoIndex_ = 0;
		}
	}
	{
		std::lock_guard<std::mutex> lock(mutex_);
		stop_ = false;
	}
	thread_ = std::thread([this, onFrame = std::move(onFrame), onEvent = std::move(onEvent)] {
		pthread_setname_np(pthread_self(), "calibd-replay"); // its CPU told apart in /proc
		run(onFrame, onEvent);
	});
	return 0;
}

void ReplaySource::stop()
{
	{
		std::lock_guard<std::mutex> lock(mutex_);
		stop_ = true;
	}
	wake_.notify_all();
	// Called from the frame callback: the thread ends after the callback returns.
	if (thread_.joinable() && thread_.get_id() != std::this_thread::get_id())
		thread_.join();
}

void ReplaySource::close()
{
	stop();
	if (thread_.joinable() && thread_.get_id() != std::this_thread::get_id())
		thread_.join();
	if (video_)
		video_->release();
	// The decoded frames go with the capture session (a reopened source decodes again).
	cache_.clear();
	cacheOn_ = false;
	cacheDecided_ = false;
}

bool ReplaySource::stopping()
{
	std::lock_guard<std::mutex> lock(mutex_);
	return stop_;
}

bool ReplaySource::waitUntil(Clock::time_point t)
{
	std::unique_lock<std::mutex> lock(mutex_);
	wake_.wait_until(lock, t, [&] { return stop_; });
	return !stop_;
}

bool ReplaySource::sizeMatches(const cv::Mat &grey, const std::string &name)
{
	if (firstSize_.empty())
		firstSize_ = grey.size();
	if (grey.size() == firstSize_)
		return true;
	const uint64_t n = ++skippedSize_;
	if (n <= 20)
		logs::replay().warn("skipping '{}': {}x{} differs from the first frame's {}x{}", name, grey.cols, grey.rows,
				    firstSize_.width, firstSize_.height);
	return false;
}

void ReplaySource::decideCache(cv::Size size)
{
	cacheDecided_ = true;
	if (!loop_ || isVideoFile_)
		return; // every frame is delivered once: nothing to keep
	const uint64_t bytes = static_cast<uint64_t>(size.area()) * files_.size();
	const double mib = static_cast<double>(bytes) / (1 << 20);
	if (bytes > cacheBudgetBytes_) {
		logs::replay().info("{}: decoding every frame on every pass ({:.1f} MiB decoded, over the cache budget of "
				    "{} MiB)", uri_, mib, cacheBudgetBytes_ >> 20);
		return;
	}
	cache_.assign(files_.size(), cv::Mat());
	cacheOn_ = true;
	logs::replay().info("{}: keeping the decoded frames in memory ({:.1f} MiB)", uri_, mib);
}

ReplaySource::Next ReplaySource::nextFile(Pending *out, bool decode, bool firstPass)
{
	if (position_ >= files_.size())
		return Next::End;
	out->index = position_++;
	const std::string &path = files_[out->index];
	out->name = fs::path(path).filename().string();
	if (!decode)
		return Next::Frame;
	if (cacheOn_ && !cache_[out->index].empty()) {
		out->grey = cache_[out->index]; // shared, never written to
		return Next::Frame;
	}
	std::string why;
	cv::Mat grey = readGreyImage(path, &why, size_t(512) << 20, &readBuffer_);
	++decoded_;
	if (grey.empty()) {
		++skippedFiles_;
		if (firstPass)
			logs::replay().warn("skipping '{}': {}", path, why);
		return Next::Skip;
	}
	if (!sizeMatches(grey, out->name))
		return Next::Skip;
	if (!cacheDecided_)
		decideCache(grey.size());
	if (cacheOn_)
		cache_[out->index] = grey;
	out->grey = std::move(grey);
	return Next::Frame;
}

ReplaySource::Next ReplaySource::nextVideoFrame(Pending *out, bool decode, bool firstPass)
{
	out->index = static_cast<size_t>(videoIndex_);
	out->name = fs::path(canonical_).filename().string() + "#" + std::to_string(videoIndex_);
	cv::Mat img, grey;
	bool ok = false;
	try {
		ok = decode ? video_->read(img) : video_->grab();
	} catch (const cv::Exception &) {
		ok = false;
	}
	if (!ok || (decode && img.empty()))
		return Next::End; // end of the stream (or a stream that cannot be read further)
	++videoIndex_;
	if (!decode)
		return Next::Frame;
	++decoded_;
	try {
		if (img.depth() != CV_8U)
			throw cv::Exception();
		if (img.channels() == 3)
			cv::cvtColor(img, grey, cv::COLOR_BGR2GRAY);
		else if (img.channels() == 4)
			cv::cvtColor(img, grey, cv::COLOR_BGRA2GRAY);
		else if (img.channels() == 1)
			grey = img;
	} catch (const cv::Exception &) {
		grey.release();
	}
	if (grey.empty()) {
		++skippedFiles_;
		if (firstPass)
			logs::replay().warn("skipping '{}': cannot convert the frame to grey", out->name);
		return Next::Skip;
	}
	if (!sizeMatches(grey, out->name))
		return Next::Skip;
	out->grey = std::move(grey);
	return Next::Frame;
}

ReplaySource::Next ReplaySource::nextFrame(Pending *out, bool decode, bool firstPass)
{
	return isVideoFile_ ? nextVideoFrame(out, decode, firstPass) : nextFile(out, decode, firstPass);
}

void ReplaySource::rewind()
{
	position_ = 0;
	if (isVideoFile_) {
		video_->set(cv::CAP_PROP_POS_FRAMES, 0);
		videoIndex_ = 0;
	}
}

void ReplaySource::deliver(const cv::Mat &grey, const std::string &name, const FrameCallback &onFrame, int64_t dueNs)
{
	Frame f;
	f.sequence = sequence_++;
	if (recordingClock_) {
		constexpr int64_t kEpochNs = 1000000000;
		f.timestampNs = kEpochNs + static_cast<int64_t>(std::llround(f.sequence * 1e9 / fps_));
	} else if (realtime_) {
		f.timestampNs = dueNs > 0 ? dueNs : monotonicNs();
	} else {
		// The recording's own clock: frame N is N periods after the first.
		if (firstTimestampNs_ == 0)
			firstTimestampNs_ = monotonicNs() - static_cast<int64_t>(std::llround(f.sequence * 1e9 / fps_));
		f.timestampNs = firstTimestampNs_ + static_cast<int64_t>(std::llround(f.sequence * 1e9 / fps_));
	}
	f.format = PixelFormat::Grey;
	f.grey = grey;
	f.name = name;
	++delivered_;
	if (onFrame)
		onFrame(f);
}

bool ReplaySource::runUnpaced(const FrameCallback &onFrame)
{
	bool firstPass = true, any = false;
	for (;;) {
		if (stopping())
			return false;
		Pending p;
		const Next n = nextFrame(&p, true, firstPass);
		if (n == Next::Skip)
			continue;
		if (n == Next::End) {
			if (!loop_ || !any)
				return true;
			firstPass = false;
			any = false;
			rewind();
			continue;
		}
		any = true;
		deliver(p.grey, p.name, onFrame, 0);
	}
}

void ReplaySource::resumeAt(const std::deque<Pending> &ahead)
{
	if (ahead.empty())
		return;
	position_ = ahead.front().index;
	if (isVideoFile_) {
		video_->set(cv::CAP_PROP_POS_FRAMES, static_cast<double>(ahead.front().index));
		videoIndex_ = static_cast<int64_t>(ahead.front().index);
	}
}

bool ReplaySource::runPaced(const FrameCallback &onFrame)
{
	const auto period = std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(1.0 / fps_));
	const Clock::time_point anchor = Clock::now();
	const uint64_t anchorSequence = sequence_;
	auto due = [&](uint64_t sequence) { return anchor + period * static_cast<int64_t>(sequence - anchorSequence); };
	const Clock::duration lostAfter = period * static_cast<int64_t>(kDecodeAhead);
	std::deque<Pending> ahead; // decoded, for the slots sequence_, sequence_ + 1, ...
	bool firstPass = true, anyThisPass = false, ended = false;
	for (;;) {
		// Decode ahead while the next frame is not due yet. With nothing decoded,
		// a frame whose slot passed more than a period ago is stepped over: the
		// one decoded instead must not be lost by the time it is ready (decoding
		// frame after frame only to drop each would never catch up).
		while (!ended && ahead.size() < kDecodeAhead && (ahead.empty() || Clock::now() < due(sequence_))) {
			if (stopping())
				break;
			const bool missed = ahead.empty() && Clock::now() > due(sequence_) + period;
			Pending p;
			const Next n = nextFrame(&p, !missed, firstPass);
			if (n == Next::End) {
				ended = !(loop_ && anyThisPass);
				if (!ended) {
					rewind();
					firstPass = false;
				}
				anyThisPass = false;
			} else if (n == Next::Frame && missed) {
				anyThisPass = true;
				++sequence_;
				++dropped_;
			} else if (n == Next::Frame) {
				anyThisPass = true;
				ahead.push_back(std::move(p));
			}
		}
		if (ahead.empty() && ended)
			return true;
		if (ahead.empty() ? stopping() : !waitUntil(due(sequence_))) {
			resumeAt(ahead);
			return false;
		}
		if (ahead.empty())
			continue;
		const Pending p = std::move(ahead.front());
		ahead.pop_front();
		if (Clock::now() > due(sequence_) + lostAfter) { // a camera's driver would have dropped it
			++sequence_;
			++dropped_;
			continue;
		}
		// Stamped when it was due, as a camera stamps a frame when it is exposed
		// (steady_clock is CLOCK_MONOTONIC, the frames' clock).
		const auto dueNs = std::chrono::duration_cast<std::chrono::nanoseconds>(due(sequence_).time_since_epoch());
		deliver(p.grey, p.name, onFrame, dueNs.count());
	}
}

void ReplaySource::run(FrameCallback onFrame, EventCallback onEvent)
{
	// A looping replay stopped right at the end of a pass resumes with the next pass.
	if (loop_ && !isVideoFile_ && position_ >= files_.size())
		position_ = 0;
	const bool ended = paced() ? runPaced(onFrame) : runUnpaced(onFrame);
	if (!ended)
		return;
	ended_ = true;
	{
		std::lock_guard<std::mutex> lock(mutex_);
		stop_ = true;
	}
	if (onEvent) {
		const std::string msg = "replay: end of " + canonical_ + " (" + std::to_string(delivered_.load()) +
					" frames delivered, " + std::to_string(skippedFiles_.load()) + " unreadable, " +
					std::to_string(skippedSize_.load()) + " of another size skipped, " +
					std::to_string(dropped_.load()) + " dropped late)";
		onEvent(Event::EndOfStream, msg);
	}
}

SourceIdentity ReplaySource::identity() const
{
	SourceIdentity id;
	id.driver = "replay";
	id.card = "replay " + fs::path(canonical_).filename().string();
	id.busInfo = canonical_;
	return id;
}

std::string ReplaySource::describe() const
{
	std::string s = uri_ + " (";
	s += isVideoFile_ ? "video file" : std::to_string(files_.size()) + " image files";
	if (fps_ > 0.0) {
		char buf[32];
		snprintf(buf, sizeof(buf), ", %g fps", fps_);
		s += buf;
		if (!realtime_)
			s += " timestamps, not paced";
	}
	if (loop_)
		s += ", looping";
	return s + ")";
}

std::map<std::string, std::string> ReplaySource::provenance() const
{
	namespace key = provenance_key;
	std::map<std::string, std::string> p;
	p[key::kDevice] = canonical_;
	char buf[32];
	snprintf(buf, sizeof(buf), "%g", fps_);
	p[key::kFps] = fps_ > 0.0 ? buf : "unpaced";
	p[key::kLoop] = loop_ ? "1" : "0";
	p[key::kRealtime] = realtime_ ? "1" : "0";
	if (!isVideoFile_)
		p[key::kFiles] = std::to_string(files_.size());
	p[key::kFramesDelivered] = std::to_string(delivered_.load());
	p[key::kSkippedUnreadable] = std::to_string(skippedFiles_.load());
	p[key::kSkippedSize] = std::to_string(skippedSize_.load());
	return p;
}

} // namespace calibd
