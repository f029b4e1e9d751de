// The live picture and the shared drawing helpers (the report is in
// pictures_report.cpp).
#include "pictures.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <map>

#include <opencv2/imgproc.hpp>

#include "coverage.h"
#include "picture_draw.h"
#include "uncertainty.h"

namespace calibd {

namespace draw {

Pen penFor(int width)
{
	Pen p;
	p.scale = std::clamp(width / 1500.0, 0.38, 0.8);
	p.thickness = p.scale > 0.65 ? 2 : 1;
	p.lineHeight = int(std::lround(p.scale * 32.0)) + 4;
	return p;
}

std::string ascii(const std::string &line)
{
	static const std::pair<const char *, const char *> kWords[] = {
		{ "\u00b0", " deg" }, { "\u00b1", "+-" }, { "\u03c3", "sigma" }, { "\u2192", "->" }, { "\u2264", "<=" },
		{ "\u2265", ">=" }, { "\u00d7", "x" }, { "\u2014", "-" }, { "\u2013", "-" },
	};
	std::string out = line;
	for (const auto &[from, to] : kWords)
		for (size_t at = out.find(from); at != std::string::npos; at = out.find(from, at + std::strlen(to)))
			out.replace(at, std::strlen(from), to);
	// Anything else outside ASCII the font cannot draw.
	for (char &c : out)
		if (static_cast<unsigned char>(c) >= 0x80)
			c = '?';
	return out;
}

void text(cv::Mat &img, const std::string &utf8, cv::Point origin, const Pen &pen, const cv::Scalar &colour,
	  std::vector<PictureText> *texts, bool outlined)
{
	const std::string line = ascii(utf8);
	int base = 0;
	const cv::Size size = cv::getTextSize(line, kFont, pen.scale, pen.thickness, &base);
	if (outlined)
		cv::putText(img, line, origin, kFont, pen.scale, cv::Scalar(0, 0, 0), pen.thickness + 2, cv::LINE_AA);
	cv::putText(img, line, origin, kFont, pen.scale, colour, pen.thickness, cv::LINE_AA);
	if (texts)
		texts->push_back({ line, cv::Rect(origin.x, origin.y - size.height, size.width, size.height + base) });
}

std::vector<std::string> wrap(const std::string &sentence, int width, const Pen &pen)
{
	std::vector<std::string> lines;
	std::string line, word;
	auto fits = [&](const std::string &s) {
		int base = 0;
		return cv::getTextSize(s, kFont, pen.scale, pen.thickness, &base).width <= width;
	};
	auto flushWord = [&] {
		if (word.empty())
			return;
		const std::string longer = line.empty() ? word : line + " " + word;
		if (fits(longer) || line.empty()) {
			line = longer;
		} else {
			lines.push_back(line);
			line = word;
		}
		word.clear();
	};
	for (char c : sentence) {
		if (c == ' ')
			flushWord();
		else
			word += c;
	}
	flushWord();
	if (!line.empty())
		lines.push_back(line);
	return lines;
}

cv::Rect gridCell(cv::Rect area, int cols, int rows, int c, int r)
{
	const int x0 = area.x + c * area.width / cols, x1 = area.x + (c + 1) * area.width / cols;
	const int y0 = area.y + r * area.height / rows, y1 = area.y + (r + 1) * area.height / rows;
	return { x0, y0, x1 - x0, y1 - y0 };
}

void darken(cv::Mat &img, cv::Rect band, double keep)
{
	band &= cv::Rect(0, 0, img.cols, img.rows);
	if (band.area() > 0) {
		cv::Mat roi = img(band);
		roi.convertTo(roi, -1, keep, 0.0);
	}
}

void blend(cv::Mat &img, cv::Rect cell, const cv::Scalar &colour, double alpha)
{
	cell &= cv::Rect(0, 0, img.cols, img.rows);
	if (cell.area() <= 0)
		return;
	cv::Mat roi = img(cell);
	const cv::Mat solid(roi.size(), roi.type(), colour);
	cv::addWeighted(solid, alpha, roi, 1.0 - alpha, 0.0, roi);
}

} // namespace draw

namespace {

using draw::Pen;

const cv::Scalar kGreen(60, 200, 60);
const cv::Scalar kYellow(0, 220, 255);
const cv::Scalar kRed(60, 60, 255);
const cv::Scalar kMagenta(255, 80, 255);
const cv::Scalar kWhite(255, 255, 255);

struct ReasonWords {
	const char *name;
	bool accepted;
	const char *words;
};

// The gate's vocabulary (gateReasonNames()), in its order.
constexpr ReasonWords kReasons[] = {
	{ "all", true, "every view is kept" },
	{ "coverage", true, "new coverage" },
	{ "gain", true, "lowers the uncertainty" },
	{ "forced", true, "captured on request" },
	{ "no_board", false, "no board in view" },
	{ "timeout", false, "the search ran out of time" },
	{ "partial", false, "the board is not wholly in the image" },
	{ "moving", false, "the board moved, hold it still" },
	{ "blurry", false, "not sharp, hold still or add light" },
	{ "duplicate", false, "nearly a kept view, move the board" },
	{ "low_gain", false, "adds too little, try the outline" },
	{ "off_grid", false, "a corner is off the grid" },
	{ "done", false, "the calibration is done" },
	{ "averaged", true, "held still, averaged into the last view" },
};

const ReasonWords *reasonWords(const std::string &reason)
{
	for (const ReasonWords &r : kReasons)
		if (reason == r.name)
			return &r;
	return nullptr;
}

cv::Point2f scaled(const cv::Point2f &p, double s)
{
	// Pixel centres: (0,0) is the centre of the top-left pixel at every scale.
	return { float((p.x + 0.5) * s - 0.5), float((p.y + 0.5) * s - 0.5) };
}

// The accepted corners' coverage: the cells boards were seen in, tinted by how
// many corners they hold, and every accepted corner as a dot.
void drawCoverage(const LiveScene &scene, cv::Size frame, LivePicture *pic)
{
	Coverage cov(scene.pattern, frame);
	for (const View &v : scene.kept)
		if (v.imageSize == frame)
			cov.add(v.corners, nullptr, v.ids);
	const int cols = cov.options().gridCols, rows = cov.options().gridRows;
	const cv::Rect whole(0, 0, pic->image.cols, pic->image.rows);
	for (int r = 0; r < rows; ++r)
		for (int c = 0; c < cols; ++c) {
			const int n = cov.cells()[size_t(r * cols + c)];
			if (n <= 0)
				continue;
			const cv::Rect cell = draw::gridCell(whole, cols, rows, c, r);
			draw::blend(pic->image, cell, kGreen, 0.06 + 0.14 * std::min(1.0, n / 3.0));
			pic->coverageCells++;
		}
	for (const View &v : scene.kept)
		if (v.imageSize == frame)
			for (const cv::Point2f &p : v.corners)
				cv::circle(pic->image, scaled(p, pic->scale), 1, cv::Scalar(40, 160, 40), cv::FILLED);
}

void drawGuidance(const LiveScene &scene, const Pen &pen, LivePicture *pic)
{
	const Guidance *g = scene.guidance;
	if (scene.done || !g || !g->valid)
		return;
	const double s = pic->scale;
	if (g->outline.size() == 4) {
		std::vector<cv::Point> poly;
		for (const cv::Point2d &p : g->outline) {
			const cv::Point2f q = scaled(cv::Point2f(float(p.x), float(p.y)), s);
			pic->outline.emplace_back(q.x, q.y);
			poly.emplace_back(int(std::lround(q.x)), int(std::lround(q.y)));
		}
		cv::polylines(pic->image, std::vector<std::vector<cv::Point>>{ poly }, true, kMagenta,
			      std::max(2, pen.thickness + 1), cv::LINE_AA);
	}
	const cv::Point2f t = scaled(cv::Point2f(float(g->target.x), float(g->target.y)), s);
	cv::drawMarker(pic->image, cv::Point(int(std::lround(t.x)), int(std::lround(t.y))), kMagenta, cv::MARKER_CROSS,
		       std::max(10, pen.lineHeight), std::max(1, pen.thickness), cv::LINE_AA);
}

LivePicture::Board boardState(const PatternSpec &pattern, const Detection &det)
{
	if (det.found)
		return det.ids.empty() || int(det.ids.size()) == pattern.cornerCount() ? LivePicture::Board::Found
											 : LivePicture::Board::Partial;
	return det.failure == Detection::Failure::Partial ? LivePicture::Board::Partial : LivePicture::Board::NotFound;
}

void drawDetection(const LiveScene &scene, const Pen &pen, LivePicture *pic)
{
	const Detection &det = scene.detection;
	if (!det.found || det.corners.empty())
		return;
	const bool whole = pic->board == LivePicture::Board::Found;
	const cv::Scalar colour = whole ? kGreen : kYellow;
	const double s = pic->scale;
	const int radius = std::max(2, int(std::lround(pen.scale * 6.0)));
	const int cols = scene.pattern.cols, n = scene.pattern.cornerCount();
	if (whole && det.ids.empty() && int(det.corners.size()) == n && cols > 0) {
		const cv::Point2f c[4] = { det.corners[0], det.corners[size_t(cols - 1)], det.corners[size_t(n - 1)],
					   det.corners[size_t(n - cols)] };
		for (int i = 0; i < 4; ++i)
			cv::line(pic->image, scaled(c[i], s), scaled(c[(i + 1) % 4], s), colour, pen.thickness + 1,
				 cv::LINE_AA);
	}
	for (const cv::Point2f &p : det.corners)
		cv::circle(pic->image, scaled(p, s), radius, colour, pen.thickness, cv::LINE_AA);
	cv::circle(pic->image, scaled(det.corners[0], s), radius * 2, colour, pen.thickness, cv::LINE_AA); // the origin
}

std::string boardText(const LiveScene &scene, LivePicture::Board board)
{
	const Detection &det = scene.detection;
	const int n = scene.pattern.cornerCount();
	if (board == LivePicture::Board::Found)
		return "board found: " + std::to_string(det.corners.size()) + " corners";
	if (board == LivePicture::Board::Partial && det.found)
		return "board found in part: " + std::to_string(det.corners.size()) + " of " + std::to_string(n) +
		       " corners";
	if (board == LivePicture::Board::Partial)
		return "board partly outside the image";
	return det.failure == Detection::Failure::Timeout ? "no board found in time"
	       : det.failure == Detection::Failure::OffGrid ? "board refused: a corner is off the grid"
							  : "no board found";
}

// Text bands: what was found and decided at the top, the guidance at the bottom.
void drawBands(const LiveScene &scene, const Pen &pen, LivePicture *pic)
{
	const cv::Scalar boardColour = pic->board == LivePicture::Board::Found     ? kGreen
				       : pic->board == LivePicture::Board::Partial ? kYellow
										   : kRed;
	std::vector<std::pair<std::string, cv::Scalar>> top = { { boardText(scene, pic->board), boardColour } };
	if (!scene.decision.empty()) {
		const ReasonWords *w = reasonWords(scene.decision);
		top.emplace_back(decisionText(scene.decision), w && w->accepted ? kGreen : cv::Scalar(80, 170, 255));
	}
	top.emplace_back(std::to_string(scene.kept.size()) + " views kept", kWhite);
	const int margin = std::max(4, pen.lineHeight / 3);
	cv::Mat &img = pic->image;
	draw::darken(img, cv::Rect(0, 0, img.cols, margin + int(top.size()) * pen.lineHeight), 0.45);
	int y = margin + pen.lineHeight - pen.lineHeight / 4;
	for (const auto &[line, colour] : top) {
		draw::text(img, line, { margin, y }, pen, colour, &pic->texts);
		y += pen.lineHeight;
	}
	std::vector<std::string> bottom;
	if (scene.done)
		bottom = { "done: the calibration is complete" };
	else if (scene.guidance && scene.guidance->valid)
		bottom = draw::wrap("next: " + scene.guidance->text, img.cols - 2 * margin, pen);
	if (bottom.empty())
		return;
	const int h = margin + int(bottom.size()) * pen.lineHeight;
	draw::darken(img, cv::Rect(0, img.rows - h, img.cols, h), 0.45);
	y = img.rows - h + pen.lineHeight - pen.lineHeight / 4;
	for (const std::string &line : bottom) {
		draw::text(img, line, { margin, y }, pen, scene.done ? kGreen : kMagenta, &pic->texts);
		y += pen.lineHeight;
	}
}

} // namespace

std::string decisionText(const std::string &reason)
{
	const ReasonWords *w = reasonWords(reason);
	if (!w)
		return "decision: " + reason;
	if (reason == "done" || reason == "averaged")
		return std::string(reason == "done" ? "done" : "held") + " (" + reason + "): " + w->words;
	return std::string(w->accepted ? "accepted" : "refused") + " (" + reason + "): " + w->words;
}

LivePicture drawLivePicture(const cv::Mat &grey, const LiveScene &scene, int maxWidth)
{
	LivePicture pic;
	if (grey.empty())
		return pic;
	cv::Mat small = grey;
	if (maxWidth > 0 && grey.cols > maxWidth) {
		pic.scale = double(maxWidth) / grey.cols;
		cv::resize(grey, small, cv::Size(maxWidth, std::max(1, int(grey.rows * pic.scale + 0.5))), 0, 0,
			   cv::INTER_AREA);
		pic.scale = double(small.cols) / grey.cols;
	}
	if (small.channels() == 1)
		cv::cvtColor(small, pic.image, cv::COLOR_GRAY2BGR);
	else
		small.copyTo(pic.image);
	const Pen pen = draw::penFor(std::max(pic.image.cols, 640));
	pic.board = boardState(scene.pattern, scene.detection);
	drawCoverage(scene, grey.size(), &pic);
	// The bands under the drawings: an outline or a board at the image's
	// edge stays whole.
	drawBands(scene, pen, &pic);
	drawGuidance(scene, pen, &pic);
	drawDetection(scene, pen, &pic);
	return pic;
}

std::vector<CornerResidual> cornerResiduals(const PatternSpec &pattern, const Calibration &calib,
					    const std::vector<View> &kept)
{
	std::map<std::string, size_t> used;
	for (size_t i = 0; i < calib.viewNames.size() && i < calib.poses.size(); ++i)
		used[calib.viewNames[i]] = i;
	std::vector<CornerResidual> out;
	std::vector<cv::Point2d> px;
	static const std::vector<int> kNone;
	for (const View &v : kept) {
		const auto it = used.find(v.frameName);
		if (it == used.end() || v.imageSize != calib.model.imageSize)
			continue;
		const std::vector<cv::Point3d> board = pattern.boardPoints(v.ids);
		if (board.size() != v.corners.size() || !projectBoard(calib.model, calib.poses[it->second], board, &px))
			continue;
		const std::vector<int> &dropped =
			it->second < calib.perViewDroppedCorners.size() ? calib.perViewDroppedCorners[it->second] : kNone;
		for (size_t k = 0; k < v.corners.size(); ++k) {
			const int id = v.ids.empty() ? int(k) : v.ids[k];
			const cv::Point2f r(float(v.corners[k].x - px[k].x), float(v.corners[k].y - px[k].y));
			if (std::isfinite(r.x) && std::isfinite(r.y))
				out.push_back({ v.corners[k], r, std::binary_search(dropped.begin(), dropped.end(), id) });
		}
	}
	return out;
}

} // namespace calibd
