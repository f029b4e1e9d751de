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

#include "corner_integrity.h"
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
// cuts, where SB takes 0.1-0.3 s.
void slowSearch(const SearchJob &job, SearchResult *r)
{
	r->likely = true;
	auto sb = [&] {
		if (!r->found && job.fallbackToSB && Clock::now() < job.fallbackLatestStart)
			r->found = cv::findChessboardCornersSB(job.image, job.pattern, r->corners,
							       cv::CALIB_CB_NORMALIZE_IMAGE);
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

namespace {

double medianSpacing(const std::vector<cv::Point2f> &c, int cols, int rows)
{
	std::vector<double> d;
	d.reserve(2 * c.size());
	for (int q = 0; q < rows; ++q) {
		for (int p = 0; p < cols; ++p) {
			const int k = q * cols + p;
			if (p + 1 < cols)
				d.push_back(cv::norm(c[k] - c[k + 1]));
			if (q + 1 < rows)
				d.push_back(cv::norm(c[k] - c[k + cols]));
		}
	}
	if (d.empty())
		return 0.0;
	std::nth_element(d.begin(), d.begin() + d.size() / 2, d.end());
	return d[d.size() / 2];
}

// Brings the corners into the canonical order described in detector.h.
void canonicalize(std::vector<cv::Point2f> *corners, int cols, int rows)
{
	auto &c = *corners;
	auto directions = [&](cv::Point2d *pdir, cv::Point2d *qdir) {
		*pdir = {};
		*qdir = {};
		for (int q = 0; q < rows; ++q)
			*pdir += cv::Point2d(c[q * cols + cols - 1] - c[q * cols]);
		for (int p = 0; p < cols; ++p)
			*qdir += cv::Point2d(c[(rows - 1) * cols + p] - c[p]);
	};

	cv::Point2d pdir, qdir;
	directions(&pdir, &qdir);
	if (pdir.x * qdir.y - pdir.y * qdir.x < 0.0) {
		// Mirrored order (board seen from behind): reverse each row.
		for (int q = 0; q < rows; ++q)
			std::reverse(c.begin() + q * cols, c.begin() + (q + 1) * cols);
		pdir = -pdir;
	}
	// Of the two orderings left (180° apart), keep the one whose row direction
	// has its angle (y down) in (-135°, 45°]: rows run rightwards or upwards.
	const double angle = std::atan2(pdir.y, pdir.x);
	if (angle > CV_PI / 4.0 || angle <= -3.0 * CV_PI / 4.0)
		std::reverse(c.begin(), c.end()); // 180°: keeps the handedness
}

// Mean grey level of a small patch (3x3 bilinear samples `step` apart); false
// when it reaches outside the image.
bool patchMean(const cv::Mat &grey, cv::Point2d at, double step, double *mean)
{
	if (at.x - step < 0.0 || at.y - step < 0.0 || at.x + step > grey.cols - 1.0 || at.y + step > grey.rows - 1.0)
		return false;
	double sum = 0.0;
	for (int j = -1; j <= 1; ++j)
		for (int i = -1; i <= 1; ++i) {
			const double x = at.x + i * step, y = at.y + j * step;
			const int x0 = static_cast<int>(x), y0 = static_cast<int>(y);
			const int x1 = std::min(x0 + 1, grey.cols - 1), y1 = std::min(y0 + 1, grey.rows - 1);
			const double fx = x - x0, fy = y - y0;
			sum += (1 - fx) * (1 - fy) * grey.at<uint8_t>(y0, x0) + fx * (1 - fy) * grey.at<uint8_t>(y0, x1) +
			       (1 - fx) * fy * grey.at<uint8_t>(y1, x0) + fx * fy * grey.at<uint8_t>(y1, x1);
		}
	*mean = sum / 9.0;
	return true;
}

// How much the point `at` looks like an inner chessboard corner (X junction),
// from the four squares around it (sampled at +- dp/4 +- dq/4: outer squares of
// printed boards are often cut narrow): 1 for an X
// junction (diagonal squares alike, neighbours opposite), 0.5 for the T junction
// at the edge of a board, -1 when it cannot be told (outside the image, no contrast).
double xJunctionScore(const cv::Mat &grey, cv::Point2d at, cv::Point2d dp, cv::Point2d dq)
{
	const double step = 0.06 * std::min(cv::norm(dp), cv::norm(dq));
	double a, b, c, d;
	if (!patchMean(grey, at + 0.25 * (-dp + dq), step, &a) || !patchMean(grey, at + 0.25 * (dp + dq), step, &b) ||
	    !patchMean(grey, at + 0.25 * (dp - dq), step, &c) || !patchMean(grey, at + 0.25 * (-dp - dq), step, &d))
		return -1.0;
	const double range = std::max({ a, b, c, d }) - std::min({ a, b, c, d });
	if (range < 10.0)
		return -1.0;
	return std::abs((a + c) - (b + d)) / (2.0 * range);
}

// True when the grid seems to go on beyond one of its sides: the pattern found
// is part of a larger board (findChessboardCorners returns an 8x6 part of a 9x6
// board when asked for 8x6).
bool gridContinues(const cv::Mat &grey, const std::vector<cv::Point2f> &c, int cols, int rows)
{
	auto at = [&](int p, int q) { return cv::Point2d(c[q * cols + p]); };
	// side: 0 p = -1, 1 p = cols, 2 q = -1, 3 q = rows.
	for (int side = 0; side < 4; ++side) {
		const bool alongP = side < 2; // stepping off the grid in p
		const int n = alongP ? rows : cols;
		std::vector<double> scores;
		for (int i = 0; i < n; ++i) {
			cv::Point2d edge, inner, other;
			if (alongP) {
				const int p = side == 0 ? 0 : cols - 1, pin = side == 0 ? 1 : cols - 2;
				edge = at(p, i);
				inner = at(pin, i);
				other = i + 1 < rows ? at(p, i + 1) - edge : edge - at(p, i - 1);
			} else {
				const int q = side == 2 ? 0 : rows - 1, qin = side == 2 ? 1 : rows - 2;
				edge = at(i, q);
				inner = at(i, qin);
				other = i + 1 < cols ? at(i + 1, q) - edge : edge - at(i - 1, q);
			}
			const cv::Point2d out = edge - inner;
			const double s = xJunctionScore(grey, edge + out, out, other);
			if (s >= 0.0)
				scores.push_back(s);
		}
		if (scores.size() * 2 < static_cast<size_t>(n))
			continue;
		std::nth_element(scores.begin(), scores.begin() + scores.size() / 2, scores.end());
		if (scores[scores.size() / 2] > 0.75)
			return true;
	}
	return false;
}

// Mean over the corners of (strongest 10% gradient magnitudes / contrast) in a
// window around each corner.
double cornerSharpness(const cv::Mat &grey, const std::vector<cv::Point2f> &corners,
		       const std::vector<int> &halfWindows)
{
	double sum = 0.0;
	int n = 0;
	std::vector<float> mags;
	for (size_t k = 0; k < corners.size(); ++k) {
		const int hw = std::max(halfWindows[k], 2);
		const int x0 = static_cast<int>(std::lround(corners[k].x)) - hw;
		const int y0 = static_cast<int>(std::lround(corners[k].y)) - hw;
		const cv::Rect roi = cv::Rect(x0 - 1, y0 - 1, 2 * hw + 3, 2 * hw + 3) &
				     cv::Rect(0, 0, grey.cols, grey.rows);
		if (roi.width < 5 || roi.height < 5)
			continue;
		const cv::Mat patch = grey(roi);
		double lo = 0.0, hi = 0.0;
		cv::minMaxLoc(patch, &lo, &hi);
		const double contrast = hi - lo;
		if (contrast < 8.0)
			continue;
		cv::Mat gx, gy;
		cv::Sobel(patch, gx, CV_32F, 1, 0, 3, 1.0 / 8.0);
		cv::Sobel(patch, gy, CV_32F, 0, 1, 3, 1.0 / 8.0);
		mags.clear();
		for (int y = 1; y < patch.rows - 1; ++y)
			for (int x = 1; x < patch.cols - 1; ++x) {
				const float a = gx.at<float>(y, x), b = gy.at<float>(y, x);
				mags.push_back(std::sqrt(a * a + b * b));
			}
		const size_t top = std::max<size_t>(1, mags.size() / 10);
		std::nth_element(mags.begin(), mags.begin() + (mags.size() - top), mags.end());
		double s = 0.0;
		for (size_t i = mags.size() - top; i < mags.size(); ++i)
			s += mags[i];
		sum += s / static_cast<double>(top) / contrast;
		++n;
	}
	return n ? sum / n : 0.0;
}

} // namespace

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

Detector::Detector(const PatternSpec &pattern, DetectorOptions options)
	: pattern_(pattern), options_(options), worker_(std::make_unique<SearchWorker>()),
	  fallbackWorker_(std::make_unique<SearchWorker>())
{
	if (pattern.isCharuco()) {
		CharucoOptions co;
		co.minCorners = kMinCharucoCorners;
		co.maxSearchWidth = options_.maxSearchWidth;
		co.saddleFit = options_.saddleFit;
		co.bentEdges = options_.bentEdges;
		charuco_ = std::make_shared<const CharucoDetector>(pattern, co);
	}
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
	std::vector<double> nearest;
	for (size_t i = 0; i < c.corners.size(); ++i) {
		double best = std::numeric_limits<double>::infinity();
		for (size_t j = 0; j < c.corners.size(); ++j)
			if (j != i)
				best = std::min(best, static_cast<double>(cv::norm(c.corners[i] - c.corners[j])));
		nearest.push_back(best);
	}
	std::nth_element(nearest.begin(), nearest.begin() + nearest.size() / 2, nearest.end());
	d->cornerSpacing = nearest[nearest.size() / 2];
	const int half = std::clamp(static_cast<int>(options_.halfWindowFraction * d->cornerSpacing),
				    options_.minHalfWindow, options_.maxHalfWindow);
	d->sharpness = cornerSharpness(grey, c.corners, std::vector<int>(c.corners.size(), half));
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

	std::vector<int> halfWindows;
	if (const auto f = refine(grey, &corners, &halfWindows); f != Detection::Failure::None)
		return f;
	if (gridContinues(grey, corners, cols, rows))
		return Detection::Failure::NoBoard; // part of a larger board: wrong pattern size

	d->cornerSpacing = medianSpacing(corners, cols, rows);
	d->sharpness = cornerSharpness(grey, corners, halfWindows);
	const double margin = options_.borderMarginSquares * d->cornerSpacing;
	for (const auto &c : corners)
		if (c.x < margin || c.y < margin || c.x > grey.cols - 1 - margin || c.y > grey.rows - 1 - margin)
			return Detection::Failure::Partial;
	d->corners = std::move(corners);
	return Detection::Failure::None;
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

CornerRefineOptions Detector::refineOptions() const
{
	CornerRefineOptions r;
	r.halfWindowFraction = options_.halfWindowFraction;
	r.minHalfWindow = options_.minHalfWindow;
	r.maxHalfWindow = options_.maxHalfWindow;
	r.saddleFit = options_.saddleFit;
	r.bentEdges = options_.bentEdges;
	return r;
}

// Sub-pixel refinement at full resolution, windows fitted to the local corner
// spacing and to the image; then the windows are fitted again to the refined
// corners and the refinement repeated where one changed (the search's estimate,
// from a blurred, downscaled copy, can be a pixel off, and a window one pixel
// larger converges to a point up to 0.1 px away); then the grid check.
Detection::Failure Detector::refine(const cv::Mat &grey, std::vector<cv::Point2f> *corners,
				    std::vector<int> *halfWindows) const
{
	const int cols = pattern_.cols, rows = pattern_.rows;
	const CornerRefineOptions ro = refineOptions();
	const std::vector<cv::Point2f> estimates = *corners;
	*halfWindows = fitHalfWindows(*corners, cols, rows, grey.size(), ro);
	auto cannotFit = [](const std::vector<int> &w) { return std::find(w.begin(), w.end(), 0) != w.end(); };
	if (cannotFit(*halfWindows))
		return Detection::Failure::Partial; // a corner too close to the border to refine
	refineCorners(grey, cols, rows, *halfWindows, ro, corners);

	const std::vector<int> refitted = fitHalfWindows(*corners, cols, rows, grey.size(), ro);
	if (cannotFit(refitted))
		return Detection::Failure::Partial;
	std::vector<bool> changed(corners->size());
	bool any = false;
	for (size_t k = 0; k < corners->size(); ++k)
		any |= changed[k] = refitted[k] != (*halfWindows)[k];
	if (any) {
		refineCorners(grey, cols, rows, refitted, ro, corners, changed);
		*halfWindows = refitted;
	}

	GridCheckOptions check;
	check.maxResidual = options_.maxGridResidual;
	check.maxShiftFraction = options_.maxShiftFraction;
	check.recheckWindowFraction = options_.recheckWindowFraction;
	const GridCheck g = enforceGrid(grey, cols, rows, estimates, ro, check, halfWindows, corners);
	return g.ok ? Detection::Failure::None : Detection::Failure::OffGrid;
}

} // namespace calibd
