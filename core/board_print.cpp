#include "board_print.h"

#include <cmath>
#include <cstdio>
#include <vector>

#include <opencv2/aruco/dictionary.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "atomic_file.h"

namespace calibd {

namespace {

constexpr double kPageMarginMm = 10.0;
constexpr double kCaptionMm = 8.0;  // room below the board for the caption

// A dark part of the board (before any colour inversion), metres, relative
// to the top-left outer corner of the squares.
struct Cell {
	double x, y, w, h;
	bool square;  // a chessboard square (else a marker cell)
};

// A marker of side `side` with its top-left at (x0, y0), `border` cells of
// black border, turned by 180° from OpenCV's drawing when `turned` (Kalibr's tags).
void addMarker(const cv::aruco::Dictionary &dict, int id, double x0, double y0, double side, int border,
	       bool turned, std::vector<Cell> *cells)
{
	const int n = dict.markerSize + 2 * border;
	const double c = side / n;
	cv::Mat bits = cv::aruco::Dictionary::getBitsFromByteList(dict.bytesList.rowRange(id, id + 1), dict.markerSize);
	if (turned)
		cv::rotate(bits, bits, cv::ROTATE_180);
	for (int r = 0; r < n; ++r) {
		auto dark = [&](int k) {
			return r < border || k < border || r >= n - border || k >= n - border ||
			       bits.at<uint8_t>(r - border, k - border) == 0;
		};
		for (int k = 0; k < n;) {
			if (!dark(k)) {
				++k;
				continue;
			}
			int e = k;
			while (e < n && dark(e))
				++e;
			cells->push_back({ x0 + k * c, y0 + r * c, (e - k) * c, c, false });
			k = e;
		}
	}
}

// An AprilGrid's dark parts, relative to its top-left outer corner (the
// top-left black square's), y down the print: the squares at the tag corners,
// then the tags, tag 0 at the bottom-left.
std::vector<Cell> aprilgridCells(const PatternSpec &pattern)
{
	std::vector<Cell> cells;
	const double t = pattern.tagSize, st = pattern.tagSpacing * t, pitch = t + st;
	for (int y = 0; y <= pattern.tagRows; ++y)
		for (int x = 0; x <= pattern.tagCols; ++x)
			cells.push_back({ x * pitch, y * pitch, st, st, true });
	const auto dict = cv::aruco::getPredefinedDictionary(pattern.dictionaryId);
	for (int id = 0; id < pattern.markerCount(); ++id) {
		const int row = pattern.tagRows - 1 - id / pattern.tagCols, col = id % pattern.tagCols;
		addMarker(*dict, id, st + col * pitch, st + row * pitch, t, PatternSpec::kAprilgridBorderBits, true, &cells);
	}
	return cells;
}

// Every dark part of the board, squares first.
std::vector<Cell> darkCells(const PatternSpec &pattern)
{
	if (pattern.isAprilgrid())
		return aprilgridCells(pattern);
	std::vector<Cell> cells;
	const double a = pattern.squareSize;
	for (int y = 0; y < pattern.squaresY(); ++y)
		for (int x = 0; x < pattern.squaresX(); ++x) {
			const bool dark = pattern.isCharuco() ? !pattern.squareHasMarker(x, y) : (x + y) % 2 == 0;
			if (dark)
				cells.push_back({ x * a, y * a, a, a, true });
		}
	if (!pattern.isCharuco())
		return cells;
	const auto dict = cv::aruco::getPredefinedDictionary(pattern.dictionaryId);
	const double inset = 0.5 * (pattern.squareSize - pattern.markerSize);
	int id = 0;
	for (int y = 0; y < pattern.squaresY(); ++y)
		for (int x = 0; x < pattern.squaresX(); ++x)
			if (pattern.squareHasMarker(x, y))
				addMarker(*dict, id++, x * a + inset, y * a + inset, pattern.markerSize, 1, false, &cells);
	return cells;
}

// The board's printed size (metres): its squares, or an AprilGrid's tags and squares.
cv::Size2d boardExtent(const PatternSpec &pattern)
{
	if (pattern.isAprilgrid()) {
		const double t = pattern.tagSize, st = pattern.tagSpacing * t;
		return { pattern.tagCols * (t + st) + st, pattern.tagRows * (t + st) + st };
	}
	return { pattern.squaresX() * pattern.squareSize, pattern.squaresY() * pattern.squareSize };
}

// What drawBoard's pixelsPerSquare counts: a square, or an AprilGrid's tag bit (metres).
double drawingUnit(const PatternSpec &pattern)
{
	if (!pattern.isAprilgrid())
		return pattern.squareSize;
	const int bits = cv::aruco::getPredefinedDictionary(pattern.dictionaryId)->markerSize;
	return pattern.tagSize / (bits + 2 * PatternSpec::kAprilgridBorderBits);
}

// Paper size in mm, portrait.
bool paperSize(const std::string &paper, double *w, double *h)
{
	if (paper == "a4")
		*w = 210.0, *h = 297.0;
	else if (paper == "a3")
		*w = 297.0, *h = 420.0;
	else if (paper == "letter")
		*w = 215.9, *h = 279.4;
	else
		return false;
	return true;
}

// The page (mm) the board fits on, portrait if it can, else landscape.
bool pageFor(const PatternSpec &pattern, const std::string &paper, cv::Size2d *page, std::string *error)
{
	double w = 0, h = 0;
	if (!paperSize(paper, &w, &h)) {
		*error = "unknown paper '" + paper + "' (a4, a3 or letter)";
		return false;
	}
	const double bw = boardExtent(pattern).width * 1000.0;
	const double bh = boardExtent(pattern).height * 1000.0;
	auto fits = [&](double pw, double ph) {
		return bw + 2 * kPageMarginMm <= pw && bh + 2 * kPageMarginMm + kCaptionMm <= ph;
	};
	if (fits(w, h))
		*page = { w, h };
	else if (fits(h, w))
		*page = { h, w };
	else {
		char buf[160];
		snprintf(buf, sizeof(buf), "the board (%.1f x %.1f mm) does not fit on %s paper with %.0f mm margins", bw,
			 bh, paper.c_str(), kPageMarginMm);
		*error = buf;
		return false;
	}
	return true;
}

std::string caption(const PatternSpec &pattern)
{
	char buf[240];
	if (pattern.isAprilgrid())
		snprintf(buf, sizeof(buf), "%s  (tag %.2f mm, spacing %.2f mm; print at 100%%, no scaling)",
			 pattern.toString().c_str(), pattern.tagSize * 1000.0, pattern.tagSpacing * pattern.tagSize * 1000.0);
	else
		snprintf(buf, sizeof(buf), "%s  (square %.2f mm; print at 100%%, no scaling)", pattern.toString().c_str(),
			 pattern.squareSize * 1000.0);
	return buf;
}

// Paints the board into `img` with its top-left outer corner at `topLeft`, `ppm` pixels per metre.
void paintBoard(const PatternSpec &pattern, double ppm, cv::Point topLeft, cv::Mat *img)
{
	const uint8_t dark = pattern.inverted ? 255 : 0, light = pattern.inverted ? 0 : 255;
	const cv::Size squares(static_cast<int>(std::lround(boardExtent(pattern).width * ppm)),
			       static_cast<int>(std::lround(boardExtent(pattern).height * ppm)));
	(*img)(cv::Rect(topLeft, squares)).setTo(light);
	for (const Cell &c : darkCells(pattern)) {
		const cv::Point p0(topLeft.x + static_cast<int>(std::lround(c.x * ppm)),
				   topLeft.y + static_cast<int>(std::lround(c.y * ppm)));
		const cv::Point p1(topLeft.x + static_cast<int>(std::lround((c.x + c.w) * ppm)),
				   topLeft.y + static_cast<int>(std::lround((c.y + c.h) * ppm)));
		(*img)(cv::Rect(p0, p1)).setTo(dark);
	}
}

cv::Mat pagePng(const PatternSpec &pattern, const cv::Size2d &pageMm, int dpi)
{
	const double ppmm = dpi / 25.4;
	cv::Mat page(static_cast<int>(std::lround(pageMm.height * ppmm)), static_cast<int>(std::lround(pageMm.width * ppmm)),
		     CV_8UC1, cv::Scalar(255));
	const double bw = boardExtent(pattern).width * 1000.0 * ppmm;
	const double bh = boardExtent(pattern).height * 1000.0 * ppmm;
	const cv::Point topLeft(static_cast<int>(std::lround(0.5 * (page.cols - bw))),
				static_cast<int>(std::lround(0.5 * (page.rows - bh - kCaptionMm * ppmm))));
	paintBoard(pattern, ppmm * 1000.0, topLeft, &page);
	// About 3 mm high, smaller when the caption would run off the page.
	const std::string text = caption(pattern);
	const int thickness = std::max(1, dpi / 150);
	int baseline = 0;
	const cv::Size unit = cv::getTextSize(text, cv::FONT_HERSHEY_SIMPLEX, 1.0, thickness, &baseline);
	const double fontScale = std::min(3.0 * ppmm / unit.height, (page.cols - topLeft.x - kPageMarginMm * ppmm) / unit.width);
	cv::putText(page, text, { topLeft.x, static_cast<int>(topLeft.y + bh + 0.7 * kCaptionMm * ppmm) },
		    cv::FONT_HERSHEY_SIMPLEX, fontScale, cv::Scalar(0), thickness, cv::LINE_AA);
	return page;
}

bool endsWith(const std::string &s, const std::string &suffix)
{
	return s.size() >= suffix.size() && s.compare(s.size() - suffix.size(), suffix.size(), suffix) == 0;
}

} // namespace

BoardImage drawBoard(const PatternSpec &pattern, int pixelsPerSquare, double marginSquares)
{
	BoardImage out;
	const int margin = static_cast<int>(std::lround(std::max(0.0, marginSquares) * pixelsPerSquare));
	out.metresPerPixel = drawingUnit(pattern) / pixelsPerSquare;
	const cv::Size2d extent = boardExtent(pattern);
	out.image = cv::Mat(static_cast<int>(std::lround(extent.height / out.metresPerPixel)) + 2 * margin,
			    static_cast<int>(std::lround(extent.width / out.metresPerPixel)) + 2 * margin, CV_8UC1,
			    cv::Scalar(255));
	const double m = margin * out.metresPerPixel;
	// The outer squares start a square (an AprilGrid's: a spacing) before the first corner.
	const double outer = pattern.isAprilgrid() ? pattern.tagSpacing * pattern.tagSize : pattern.squareSize;
	out.origin = { -outer - m, -outer - m };
	paintBoard(pattern, 1.0 / out.metresPerPixel, { margin, margin }, &out.image);
	return out;
}

std::string boardSvg(const PatternSpec &pattern, const std::string &paper, std::string *error)
{
	cv::Size2d page;
	if (!pageFor(pattern, paper, &page, error))
		return {};
	const double bw = boardExtent(pattern).width * 1000.0;
	const double bh = boardExtent(pattern).height * 1000.0;
	const double ox = 0.5 * (page.width - bw), oy = 0.5 * (page.height - bh - kCaptionMm);
	const char *dark = pattern.inverted ? "#fff" : "#000";
	const char *light = pattern.inverted ? "#000" : "#fff";

	std::string svg;
	char buf[320];
	snprintf(buf, sizeof(buf),
		 "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n"
		 "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"%.3fmm\" height=\"%.3fmm\" viewBox=\"0 0 %.3f %.3f\">\n"
		 "<rect x=\"0\" y=\"0\" width=\"%.3f\" height=\"%.3f\" fill=\"#fff\"/>\n",
		 page.width, page.height, page.width, page.height, page.width, page.height);
	svg += buf;
	snprintf(buf, sizeof(buf), "<g transform=\"translate(%.4f %.4f)\" shape-rendering=\"crispEdges\">\n"
				   "<rect class=\"board\" x=\"0\" y=\"0\" width=\"%.4f\" height=\"%.4f\" fill=\"%s\"/>\n",
		 ox, oy, bw, bh, light);
	svg += buf;
	for (const Cell &c : darkCells(pattern)) {
		snprintf(buf, sizeof(buf), "<rect class=\"%s\" x=\"%.4f\" y=\"%.4f\" width=\"%.4f\" height=\"%.4f\" fill=\"%s\"/>\n",
			 c.square ? "square" : "cell", c.x * 1000.0, c.y * 1000.0, c.w * 1000.0, c.h * 1000.0, dark);
		svg += buf;
	}
	svg += "</g>\n";
	snprintf(buf, sizeof(buf),
		 "<text x=\"%.3f\" y=\"%.3f\" font-family=\"sans-serif\" font-size=\"3.5\" fill=\"#000\">", ox,
		 oy + bh + 0.7 * kCaptionMm);
	svg += buf;
	svg += caption(pattern) + "</text>\n</svg>\n";
	return svg;
}

int printBoard(const PrintOptions &options, std::string *error)
{
	std::string why;
	const auto pattern = PatternSpec::parse(options.pattern, &why);
	auto fail = [&](const std::string &msg) {
		if (error)
			*error = msg;
		return -1;
	};
	if (!pattern)
		return fail(why);

	std::string data;
	if (endsWith(options.output, ".svg")) {
		data = boardSvg(*pattern, options.paper, &why);
		if (data.empty())
			return fail(why);
	} else if (endsWith(options.output, ".png")) {
		if (options.dpi < 72 || options.dpi > 1200)
			return fail("dpi must be between 72 and 1200");
		cv::Size2d page;
		if (!pageFor(*pattern, options.paper, &page, &why))
			return fail(why);
		std::vector<uint8_t> png;
		if (!cv::imencode(".png", pagePng(*pattern, page, options.dpi), png))
			return fail("could not encode the PNG");
		data.assign(png.begin(), png.end());
	} else {
		return fail("output '" + options.output + "' must end in .svg or .png");
	}
	if (writeFileAtomic(options.output, data, &why) != 0) {
		fail(why);
		return kPrintBoardWriteFailed;
	}
	return 0;
}

} // namespace calibd
