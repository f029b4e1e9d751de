#include "detector.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <functional>
#include <limits>
#include <condition_variable>
#include <mutex>
#include <thread>

#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

#include "board_corners.h"
#include "option_error.h"

namespace calibd {

namespace {

// A ChArUco or AprilGrid view needs this many corners for the solver (its pose and more).
constexpr int kMinCharucoCorners = 6;

using Clock = std::chrono::steady_clock;

double msSince(Clock::time_point t0)
{
	return std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
}

// Standard deviation of the image noise, grey levels (Immerkaer, "Fast noise
// variance estimation", 1996: the mean absolute response to a Laplacian
// difference that cancels planes and lines), from every 4th row: 0.1 ms for a
// 640x360 search image. Edges raise it a little: the opencv-left views, searched
// at 640x360, read 0.7-1.1; the rendered session with sigma 2 noise reads 2.0-2.2.
double noiseSigma(const cv::Mat &grey)
{
	long long sum = 0, n = 0;
	for (int y = 1; y + 1 < grey.rows; y += 4) {
		const uint8_t *a = grey.ptr<uint8_t>(y - 1), *b = grey.ptr<uint8_t>(y), *c = grey.ptr<uint8_t>(y + 1);
		for (int x = 1; x + 1 < grey.cols; ++x) {
			const int v = (a[x - 1] - 2 * a[x] + a[x + 1]) - 2 * (b[x - 1] - 2 * b[x] + b[x + 1]) +
				      (c[x - 1] - 2 * c[x] + c[x + 1]);
			sum += v < 0 ? -v : v;
		}
		n += grey.cols - 2;
	}
	return n > 0 ? static_cast<double>(sum) * std::sqrt(CV_PI / 2.0) / (6.0 * static_cast<double>(n)) : 0.0;
}

// Noise from which the fast search runs on a blurred copy (see Stage::Fast).
constexpr double kBlurFromNoiseSigma = 1.5;

// What a search stage found, in search-image pixels.
struct SearchResult {
	bool found = false;
	bool likely = false; // the quick check saw chessboard-like structure (or was not asked)
	std::vector<cv::Point2f> corners;
	CharucoMarkers markers; // Stage::Markers: full-resolution pixels (ChArUco markers or AprilGrid tags)
};

struct SearchJob {
	enum class Stage {
		Fast,           // the quick check, then findChessboardCorners, global threshold (blurred copy if noisy)
		Fallback,       // adaptive thresholds, then SB
		FullResolution, // findChessboardCorners with its default flags, then SB (exhaustive searches)
		SBOnly,         // Method::SectorBased
		Markers,        // a ChArUco board's markers or an AprilGrid's tags (findMarkers)
	};
	Stage stage = Stage::Fast;
	cv::Mat image; // shared by the stages, never written (the caller's frame may be gone when an abandoned search ends)
	cv::Size pattern;
	bool quickCheck = true; // the quick check may end the fast stage
	bool adaptive = true;
	bool fallbackToSB = true;
	bool sbFirst = false; // SB before adaptive thresholds (exhaustive searches)
	Clock::time_point fallbackLatestStart; // start SB only before this
	// Stage::Markers: the board's marker search (it holds its detector, which
	// an abandoned search may outlive).
	std::function<CharucoMarkers(const cv::Mat &)> findMarkers;
};

// The fast stage: the quick check first, checkChessboard on the image stretched
// to the full grey range (a board of low contrast passes), ends a frame without
// a board in a few ms. (On an equalized image half the cluttered board-less
// frames of bench_detect passed, and it took 4-17 ms there.)
//
// Sensor noise on a background near the threshold between the board's squares
// breaks into thousands of contours, which is most of what findChessboardCorners
// spends: a light blur first makes it 2.5x faster on a noisy (sigma 2) 640x480
// view and misses 1 in 40 of them, left to the fallback (adaptive thresholds on
// the unblurred copy found all 160). On a clean image it only costs (it missed
// 3 of the 13 opencv-left views at 640x360), so it is kept for noisy ones.
void fastSearch(const SearchJob &job, SearchResult *r)
{
	cv::Mat stretched;
	cv::normalize(job.image, stretched, 0, 255, cv::NORM_MINMAX);
	r->likely = cv::checkChessboard(stretched, job.pattern) || !job.quickCheck;
	if (!r->likely)
		return;
	cv::Mat search; // a new buffer: job.image is shared with the fallback
	if (noiseSigma(job.image) >= kBlurFromNoiseSigma)
		cv::GaussianBlur(job.image, search, cv::Size(0, 0), 0.8);
	else
		search = job.image;
	r->found = cv::findChessboardCorners(search, job.pattern, r->corners, cv::CALIB_CB_NORMALIZE_IMAGE);
}

// Adaptive thresholds, then SB while there is time for it. With sbFirst (an
// exhaustive search, which has the time for both) SB goes first: adaptive
// thresholds can take many seconds on a board whose outer squares the border
// cuts, where SB takes 0.1-0.3 s. OpenCV's random generator is seeded alike for
// every SB search: the same image gives the same corners on any thread. (SB's
// CALIB_CB_EXHAUSTIVE would find more boards of a wide lens at the image edge,
// but also a 7x5 part of a 9x6 board that the grid check lets through.)
void slowSearch(const SearchJob &job, SearchResult *r)
{
	r->likely = true;
	auto sb = [&] {
		if (r->found || !job.fallbackToSB || Clock::now() >= job.fallbackLatestStart)
			return;
		cv::theRNG().state = 0x9e3779b97f4a7c15ULL;
		r->found = cv::findChessboardCornersSB(job.image, job.pattern, r->corners, cv::CALIB_CB_NORMALIZE_IMAGE);
	};
	if (job.sbFirst)
		sb();
	if (!r->found && job.adaptive)
		r->found = cv::findChessboardCorners(job.image, job.pattern, r->corners,
						     cv::CALIB_CB_ADAPTIVE_THRESH | cv::CALIB_CB_NORMALIZE_IMAGE);
	if (!job.sbFirst)
		sb();
}

SearchResult runSearch(const SearchJob &job)
{
	SearchResult r;
	try {
		switch (job.stage) {
		case SearchJob::Stage::SBOnly:
			r.likely = true;
			r.found = cv::findChessboardCornersSB(job.image, job.pattern, r.corners,
							      cv::CALIB_CB_NORMALIZE_IMAGE);
			break;
		case SearchJob::Stage::Fast:
			fastSearch(job, &r);
			break;
		case SearchJob::Stage::Fallback:
		case SearchJob::Stage::FullResolution:
			// OpenCV's default flags: what users of plain OpenCV run.
			slowSearch(job, &r);
			break;
		case SearchJob::Stage::Markers:
			r.likely = true;
			r.markers = job.findMarkers(job.image);
			r.found = !r.markers.ids.empty();
			return r;
		}
	} catch (const cv::Exception &) {
		r.found = false;
	}
	if (!r.found || r.corners.size() != static_cast<size_t>(job.pattern.area())) {
		r.found = false;
		r.corners.clear();
	}
	return r;
}

} // namespace

// One worker thread that runs searches under a deadline. A search that overruns
// its deadline keeps running, but its result is dropped and the worker refuses
// new work until it is done: at most one search per worker is outstanding.
class Detector::SearchWorker {
public:
	enum class Outcome { Done, Timeout };

	SearchWorker() = default;
	SearchWorker(const SearchWorker &) = delete;
	SearchWorker &operator=(const SearchWorker &) = delete;

	~SearchWorker()
	{
		{
			std::lock_guard<std::mutex> lock(mutex_);
			quit_ = true;
		}
		cv_.notify_all();
		if (thread_.joinable())
			thread_.join();
	}

	Outcome run(SearchJob job, Clock::time_point deadline, SearchResult *out)
	{
		std::unique_lock<std::mutex> lock(mutex_);
		if (busy_)
			return Outcome::Timeout; // an abandoned (or concurrent) search is still running
		if (!thread_.joinable())
			thread_ = std::thread([this] { loop(); });

		job_ = std::move(job);
		busy_ = true;
		pending_ = true;
		const uint64_t id = ++submitted_;
		cv_.notify_all();

		if (!cv_.wait_until(lock, deadline, [&] { return completed_ == id; }))
			return Outcome::Timeout;
		*out = std::move(result_);
		return Outcome::Done;
	}

	bool busy()
	{
		std::lock_guard<std::mutex> lock(mutex_);
		return busy_;
	}

private:
	void loop()
	{
		std::unique_lock<std::mutex> lock(mutex_);
		for (;;) {
			cv_.wait(lock, [&] { return quit_ || pending_; });
			if (quit_)
				return;
			pending_ = false;
			const uint64_t id = submitted_;
			SearchJob job = std::move(job_);
			lock.unlock();

			SearchResult r = runSearch(job);
			job.image.release();

			lock.lock();
			result_ = std::move(r);
			completed_ = id;
			busy_ = false;
			cv_.notify_all();
		}
	}

	std::mutex mutex_;
	std::condition_variable cv_;
	std::thread thread_;
	bool quit_ = false;
	bool busy_ = false;
	bool pending_ = false;
	uint64_t submitted_ = 0;
	uint64_t completed_ = 0;
	SearchJob job_;
	SearchResult result_;
};


bool DetectorOptions::isValid(std::string *error) const
{
	if (maxSearchWidth != 0 && (maxSearchWidth < 160 || maxSearchWidth > 8192))
		return optionError(error, "detector.max_search_width", "must be 0 (no downscaling) or between 160 and 8192");
	if (!std::isfinite(timeBudgetMs) || timeBudgetMs <= 0.0 || timeBudgetMs > 60000.0)
		return optionError(error, "detector.time_budget_ms", "must be > 0 and <= 60000");
	if (!std::isfinite(borderMarginSquares) || borderMarginSquares < 0.0 || borderMarginSquares > 5.0)
		return optionError(error, "detector.border_margin_squares", "must be between 0 and 5");
	if (!std::isfinite(halfWindowFraction) || halfWindowFraction <= 0.0 || halfWindowFraction > 1.0)
		return optionError(error, "detector.half_window_fraction", "must be > 0 and <= 1");
	if (!std::isfinite(fallbackMinBudgetMs) || fallbackMinBudgetMs < 0.0)
		return optionError(error, "detector.fallback_min_budget_ms", "must be >= 0");
	if (minHalfWindow < 1 || maxHalfWindow < minHalfWindow || maxHalfWindow > 50)
		return optionError(error, "detector.min_half_window", "must be at least 1 and at most detector.max_half_window, itself at most 50");
	if (!std::isfinite(maxGridResidual) || maxGridResidual <= 0.0 || maxGridResidual > 0.5)
		return optionError(error, "detector.max_grid_residual", "must be > 0 and <= 0.5");
	if (!std::isfinite(maxShiftFraction) || maxShiftFraction <= 0.0 || maxShiftFraction > 1.0)
		return optionError(error, "detector.max_shift_fraction", "must be > 0 and <= 1");
	if (!std::isfinite(recheckWindowFraction) || recheckWindowFraction <= 0.0 || recheckWindowFraction > 0.5)
		return optionError(error, "detector.recheck_window_fraction", "must be > 0 and <= 0.5");
	return true;
}

DetectorOptions liveStreamOptions(DetectorOptions options)
{
	options.refitSaddles = false;
	return options;
}

CharucoOptions charucoOptions(const DetectorOptions &options)
{
	CharucoOptions co;
	co.minCorners = kMinCharucoCorners;
	// Stills are searched at full resolution: OpenCV's own pipeline does, and
	// markers a few pixels across, lost on the downscaled copy, carry corners.
	co.maxSearchWidth = options.exhaustive ? 0 : options.maxSearchWidth;
	co.saddleFit = options.saddleFit;
	co.bentEdges = options.bentEdges;
	return co;
}

Detector::Detector(const PatternSpec &pattern, DetectorOptions options)
	: pattern_(pattern), options_(options), worker_(std::make_unique<SearchWorker>()),
	  fallbackWorker_(std::make_unique<SearchWorker>())
{
	if (pattern.isCharuco())
		charuco_ = std::make_shared<const CharucoDetector>(pattern, charucoOptions(options_));
	if (pattern.isAprilgrid()) {
		AprilgridOptions ao;
		ao.minCorners = kMinCharucoCorners;
		ao.maxSearchWidth = 2 * options_.maxSearchWidth; // 10 bits a tag: see AprilgridOptions
		ao.saddleFit = options_.saddleFit;
		aprilgrid_ = std::make_shared<const AprilgridDetector>(pattern, ao);
	}
}

Detector::Detector(Detector &&) noexcept = default;
Detector &Detector::operator=(Detector &&) noexcept = default;
Detector::~Detector() = default;

bool Detector::searching() const
{
	return worker_ && worker_->busy();
}

bool Detector::fallbackSearching() const
{
	return fallbackWorker_ && fallbackWorker_->busy();
}

Detection Detector::detect(const Frame &frame) const
{
	Detection d = detect(frame.grey);
	d.sequence = frame.sequence;
	d.timestampNs = frame.timestampNs;
	d.frameName = frame.name;
	return d;
}

struct Detector::Search {
	Clock::time_point start;
	Clock::time_point deadline; // the search ends by then, leaving the refinement its share
	bool exhaustive = false;    // stills: the quick check ends nothing; full resolution next
};

namespace {

Clock::duration msDuration(double v)
{
	return std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double, std::milli>(v));
}

bool toGrey(const cv::Mat &input, cv::Mat *grey)
{
	if (input.empty() || input.dims != 2 || input.depth() != CV_8U || input.cols < 16 || input.rows < 16)
		return false;
	if (input.channels() == 1)
		*grey = input;
	else if (input.channels() == 3)
		cv::cvtColor(input, *grey, cv::COLOR_BGR2GRAY);
	else if (input.channels() == 4)
		cv::cvtColor(input, *grey, cv::COLOR_BGRA2GRAY);
	else
		return false;
	return true;
}

// Search-image corners back to full-resolution pixels (pixel centres at integer coordinates).
bool toFullResolution(double scale, std::vector<cv::Point2f> *corners)
{
	for (auto &c : *corners) {
		if (scale != 1.0)
			c = cv::Point2f(static_cast<float>((c.x + 0.5) / scale - 0.5),
					static_cast<float>((c.y + 0.5) / scale - 0.5));
		if (!std::isfinite(c.x) || !std::isfinite(c.y))
			return false;
	}
	return true;
}

} // namespace

Detection Detector::detect(const cv::Mat &input) const
{
	Search search;
	search.start = Clock::now();
	// The search ends early enough to leave the refinement (and a late wake-up) its share.
	search.deadline = search.start + msDuration(options_.timeBudgetMs - std::min(5.0, 0.2 * options_.timeBudgetMs));
	search.exhaustive = options_.exhaustive;
	Detection d;
	d.imageSize = input.size();
	Detection::Failure f = Detection::Failure::NoBoard;
	try {
		f = detectInto(input, search, &d);
	} catch (const cv::Exception &) {
		f = Detection::Failure::NoBoard;
	} catch (const std::bad_alloc &) {
		f = Detection::Failure::NoBoard;
	}
	d.failure = f;
	d.found = f == Detection::Failure::None;
	if (!d.found) {
		d.corners.clear();
		d.ids.clear();
	}
	d.timeMs = msSince(search.start);
	return d;
}

// A ChArUco or AprilGrid view: its corners and ids (ascending), their spacing
// and sharpness. The marker search runs on the fast stage's worker under the
// frame's deadline, as a chessboard's search does; the corners are
// interpolated and refined at full resolution after it.
Detection::Failure Detector::detectMarkerBoard(const cv::Mat &grey, const Search &search, Detection *d) const
{
	SearchJob job;
	job.stage = SearchJob::Stage::Markers;
	job.image = grey.clone(); // an abandoned search may outlive the frame
	if (charuco_)
		job.findMarkers = [board = charuco_](const cv::Mat &m) { return board->findMarkers(m); };
	else
		job.findMarkers = [grid = aprilgrid_](const cv::Mat &m) { return grid->findMarkers(m); };
	SearchResult found;
	if (worker_->run(std::move(job), search.deadline, &found) == SearchWorker::Outcome::Timeout)
		return Detection::Failure::Timeout;
	if (!found.found)
		return Detection::Failure::NoBoard;
	struct {
		std::vector<int> ids;
		std::vector<cv::Point2f> corners;
	} c;
	if (charuco_) {
		CharucoDetection r = charuco_->cornersFrom(grey, found.markers);
		if (!r.ok())
			return Detection::Failure::NoBoard;
		c = { std::move(r.ids), std::move(r.corners) };
	} else {
		AprilgridDetection r = aprilgrid_->cornersFrom(grey, found.markers);
		if (!r.ok())
			return Detection::Failure::NoBoard;
		c = { std::move(r.ids), std::move(r.corners) };
	}
	markerBoardFigures(grey, options_, c.corners, d);
	d->corners = std::move(c.corners);
	d->ids = std::move(c.ids);
	return Detection::Failure::None;
}

Detection::Failure Detector::detectInto(const cv::Mat &input, const Search &search, Detection *d) const
{
	const int cols = pattern_.cols, rows = pattern_.rows;
	cv::Mat grey;
	if (charuco_ || aprilgrid_)
		return worker_ && toGrey(input, &grey) ? detectMarkerBoard(grey, search, d) : Detection::Failure::NoBoard;
	if (cols < 3 || rows < 3 || !worker_ || !fallbackWorker_ || !options_.isValid(nullptr) || !toGrey(input, &grey))
		return Detection::Failure::NoBoard;

	std::vector<cv::Point2f> corners;
	if (const auto f = this->search(grey, search, &corners); f != Detection::Failure::None)
		return f;
	canonicalize(&corners, cols, rows);
	return refineBoard(grey, cols, rows, options_, std::move(corners), d);
}

// The fast stage on the (downscaled) search copy, then on their own worker the
// slower ones for a likely board (every board, searching exhaustively), then
// for an exhaustive search full resolution. Corners in full-resolution pixels.
Detection::Failure Detector::search(const cv::Mat &grey, const Search &search,
				    std::vector<cv::Point2f> *corners) const
{
	// Search on a private (downscaled) copy: an abandoned search may outlive the frame.
	SearchJob job;
	double scale = 1.0;
	if (options_.maxSearchWidth > 0 && grey.cols > options_.maxSearchWidth) {
		scale = static_cast<double>(options_.maxSearchWidth) / grey.cols;
		const cv::Size small(options_.maxSearchWidth, std::max(1, static_cast<int>(std::lround(grey.rows * scale))));
		cv::resize(grey, job.image, small, 0, 0, cv::INTER_AREA);
		scale = static_cast<double>(small.width) / grey.cols;
	} else {
		job.image = grey.clone();
	}
	job.pattern = cv::Size(pattern_.cols, pattern_.rows);
	job.stage = options_.method == DetectorOptions::Method::SectorBased ? SearchJob::Stage::SBOnly
									    : SearchJob::Stage::Fast;
	job.quickCheck = !search.exhaustive;
	job.sbFirst = search.exhaustive;
	job.adaptive = options_.adaptiveThreshold;
	job.fallbackToSB = options_.fallbackToSB;
	job.fallbackLatestStart = search.deadline - msDuration(options_.fallbackMinBudgetMs);

	SearchResult found;
	if (worker_->run(job, search.deadline, &found) == SearchWorker::Outcome::Timeout)
		return Detection::Failure::Timeout;
	if (!found.found && found.likely && job.stage == SearchJob::Stage::Fast && (job.adaptive || job.fallbackToSB)) {
		// The slower searches run on their own worker: one of them that
		// overruns (adaptive thresholds can take seconds on a board partly
		// out of view) holds up only the fallback of later frames, never
		// their fast search. Past the deadline it would run for nobody.
		job.stage = SearchJob::Stage::Fallback;
		if (Clock::now() >= search.deadline ||
		    fallbackWorker_->run(job, search.deadline, &found) == SearchWorker::Outcome::Timeout)
			return Detection::Failure::Timeout;
	}
	if (!found.found && search.exhaustive && scale != 1.0 && options_.method == DetectorOptions::Method::Classic) {
		scale = 1.0;
		job.image = grey.clone();
		job.stage = SearchJob::Stage::FullResolution;
		job.adaptive = true;
		if (Clock::now() >= search.deadline ||
		    fallbackWorker_->run(std::move(job), search.deadline, &found) == SearchWorker::Outcome::Timeout)
			return Detection::Failure::Timeout;
	}
	if (!found.found)
		return Detection::Failure::NoBoard;
	*corners = std::move(found.corners);
	return toFullResolution(scale, corners) ? Detection::Failure::None : Detection::Failure::NoBoard;
}

} // namespace calibd
