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
#include <limits.h>
#include <stdlib.h>
#include <sys/stat.h>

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
		return fail("no path given (expected replay:<directory | glob | video file>[?fps=N][&loop=1][&realtime=0][&clock=recording])");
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
		} else {
			*why = "unknown option '" + key + "' (known: fps, loop, realtime, clock)";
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
}

bool ReplaySource::stopping()
{
	std::lock_guard<std::mutex> lock(mutex_);
	return stop_;
}

bool ReplaySource::pace(Clock::time_point *next, int64_t *dueNs)
{
	const auto period = std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(1.0 / fps_));
	const auto now = Clock::now();
	if (*next == Clock::time_point{} || now > *next + period)
		*next = now; // first frame, or the consumer held us up: re-anchor instead of bursting
	std::unique_lock<std::mutex> lock(mutex_);
	wake_.wait_until(lock, *next, [&] { return stop_; });
	const bool stopped = stop_;
	// The frame's time is when it was due, as a camera stamps a frame when it
	// is exposed: a late wake-up (a loaded machine) is delivery jitter.
	*dueNs = monotonicNs() + std::chrono::duration_cast<std::chrono::nanoseconds>(*next - Clock::now()).count();
	*next += period;
	return !stopped;
}

bool ReplaySource::deliver(const cv::Mat &grey, const std::string &name, const FrameCallback &onFrame, int64_t dueNs)
{
	if (firstSize_.empty()) {
		firstSize_ = grey.size();
	} else if (grey.size() != firstSize_) {
		const uint64_t n = ++skippedSize_;
		if (n <= 20)
			logs::replay().warn("skipping '{}': {}x{} differs from the first frame's {}x{}", name, grey.cols,
				            grey.rows, firstSize_.width, firstSize_.height);
		return false;
	}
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
	return true;
}

bool ReplaySource::runFiles(const FrameCallback &onFrame, bool firstPass)
{
	bool any = false;
	Clock::time_point next{};
	while (position_ < files_.size()) {
		if (stopping())
			return any;
		const std::string &path = files_[position_];
		const std::string name = fs::path(path).filename().string();
		std::string why;
		const cv::Mat grey = readGreyImage(path, &why);
		++position_;
		if (grey.empty()) {
			++skippedFiles_;
			if (firstPass)
				logs::replay().warn("skipping '{}': {}", path, why);
			continue;
		}
		int64_t dueNs = 0;
		if (paced() && !pace(&next, &dueNs))
			return any;
		any |= deliver(grey, name, onFrame, dueNs);
	}
	return any;
}

bool ReplaySource::runVideo(const FrameCallback &onFrame, bool firstPass)
{
	bool any = false;
	Clock::time_point next{};
	const std::string base = fs::path(canonical_).filename().string();
	for (;;) {
		if (stopping())
			return any;
		cv::Mat img, grey;
		bool ok = false;
		try {
			ok = video_->read(img);
		} catch (const cv::Exception &) {
			ok = false;
		}
		if (!ok || img.empty())
			return any; // end of the stream (or a stream that cannot be read further)
		const std::string name = base + "#" + std::to_string(videoIndex_++);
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
				logs::replay().warn("skipping '{}': cannot convert the frame to grey", name);
			continue;
		}
		int64_t dueNs = 0;
		if (paced() && !pace(&next, &dueNs))
			return any;
		any |= deliver(grey, name, onFrame, dueNs);
	}
}

void ReplaySource::run(FrameCallback onFrame, EventCallback onEvent)
{
	bool firstPass = true;
	// A looping replay stopped right at the end of a pass resumes with the next pass.
	if (loop_ && !isVideoFile_ && position_ >= files_.size())
		position_ = 0;
	for (;;) {
		const bool any = isVideoFile_ ? runVideo(onFrame, firstPass) : runFiles(onFrame, firstPass);
		if (stopping())
			return;
		if (loop_ && any) {
			firstPass = false;
			position_ = 0;
			if (isVideoFile_) {
				video_->set(cv::CAP_PROP_POS_FRAMES, 0);
				videoIndex_ = 0;
			}
			continue;
		}
		break;
	}
	ended_ = true;
	{
		std::lock_guard<std::mutex> lock(mutex_);
		stop_ = true;
	}
	if (onEvent) {
		const std::string msg = "replay: end of " + canonical_ + " (" + std::to_string(delivered_.load()) +
					" frames delivered, " + std::to_string(skippedFiles_.load()) + " unreadable, " +
					std::to_string(skippedSize_.load()) + " of another size skipped)";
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
