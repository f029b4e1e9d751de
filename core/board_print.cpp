#include "board_print.h"

#include <cmath>
#include <cstdio>
#include <vector>

#include <opencv2/aruco/dictionary.hpp>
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

void addMarker(const PatternSpec &pattern, const cv::aruco::Dictionary &dict, int id, double x0, double y0,
	       std::vector<Cell> *cells)
{
	const int n = dict.markerSize + 2;  // one-cell black border
	const double c = pattern.markerSize / n;
	const cv::Mat bits = cv::aruco::Dictionary::getBitsFromByteList(dict.bytesList.rowRange(id, id + 1), dict.markerSize);
	for (int r = 0; r < n; ++r) {
		auto dark = [&](int k) {
			return r == 0 || k == 0 || r == n - 1 || k == n - 1 || bits.at<uint8_t>(r - 1, k - 1) == 0;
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

// Every dark part of the board, squares first.
std::vector<Cell> darkCells(const PatternSpec &pattern)
{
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
				addMarker(pattern, *dict, id++, x * a + inset, y * a + inset, &cells);
	return cells;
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
	const double bw = pattern.squaresX() * pattern.squareSize * 1000.0;
	const double bh = pattern.squaresY() * pattern.squareSize * 1000.0;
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
	snprintf(buf, sizeof(buf), "%s  (square %.2f mm; print at 100%%, no scaling)", pattern.toString().c_str(),
		 pattern.squareSize * 1000.0);
	return buf;
}

// Paints the board into `img` with its top-left outer corner at `topLeft`, `ppm` pixels per metre.
void paintBoard(const PatternSpec &pattern, double ppm, cv::Point topLeft, cv::Mat *img)
{
	const uint8_t dark = pattern.inverted ? 255 : 0, light = pattern.inverted ? 0 : 255;
	const cv::Size squares(static_cast<int>(std::lround(pattern.squaresX() * pattern.squareSize * ppm)),
			       static_cast<int>(std::lround(pattern.squaresY() * pattern.squareSize * ppm)));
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
	const double bw = pattern.squaresX() * pattern.squareSize * 1000.0 * ppmm;
	const double bh = pattern.squaresY() * pattern.squareSize * 1000.0 * ppmm;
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
	out.image = cv::Mat(pattern.squaresY() * pixelsPerSquare + 2 * margin, pattern.squaresX() * pixelsPerSquare + 2 * margin,
			    CV_8UC1, cv::Scalar(255));
	out.metresPerPixel = pattern.squareSize / pixelsPerSquare;
	out.origin = { -pattern.squareSize - margin * out.metresPerPixel, -pattern.squareSize - margin * out.metresPerPixel };
	paintBoard(pattern, pixelsPerSquare / pattern.squareSize, { margin, margin }, &out.image);
	return out;
}

std::string boardSvg(const PatternSpec &pattern, const std::string &paper, std::string *error)
{
	cv::Size2d page;
	if (!pageFor(pattern, paper, &page, error))
		return {};
	const double bw = pattern.squaresX() * pattern.squareSize * 1000.0;
	const double bh = pattern.squaresY() * pattern.squareSize * 1000.0;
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
