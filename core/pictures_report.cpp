// The report picture (pictures.h): heat maps, residuals, figures and progress.
#include <algorithm>
#include <cmath>
#include <cstdio>

#include <opencv2/imgproc.hpp>

#include "coverage.h"
#include "picture_draw.h"
#include "pictures.h"
#include "uncertainty.h"

namespace calibd {

namespace {

using draw::Pen;

const cv::Scalar kBackground(245, 245, 245);
const cv::Scalar kInk(30, 30, 30);
const cv::Scalar kNoData(200, 200, 200);
constexpr int kMargin = 24;
constexpr int kPanelWidth = 560;
constexpr int kScaleWidth = 90; // the colour scale beside a map
constexpr int kTitle = 30;

std::string fmt(const char *f, double v)
{
	char buf[64];
	std::snprintf(buf, sizeof(buf), f, v);
	return buf;
}

// The 256 colours of an OpenCV colour map (the two the report uses, made once).
const cv::Mat &colourTable(int colormap)
{
	static const auto make = [](int map) {
		cv::Mat levels(1, 256, CV_8UC1), bgr;
		for (int i = 0; i < 256; ++i)
			levels.at<uint8_t>(0, i) = uint8_t(i);
		cv::applyColorMap(levels, bgr, map);
		return bgr;
	};
	static const cv::Mat viridis = make(cv::COLORMAP_VIRIDIS), turbo = make(cv::COLORMAP_TURBO);
	return colormap == cv::COLORMAP_VIRIDIS ? viridis : turbo;
}

// The colour of fraction f in [0, 1] of a colour map.
cv::Scalar mapColour(int colormap, double f)
{
	const int i = int(std::lround(std::clamp(std::isfinite(f) ? f : 0.0, 0.0, 1.0) * 255.0));
	const cv::Vec3b c = colourTable(colormap).at<cv::Vec3b>(0, i);
	return { double(c[0]), double(c[1]), double(c[2]) };
}

// Ink that reads on a cell of that colour.
cv::Scalar inkOn(const cv::Scalar &c)
{
	return 0.114 * c[0] + 0.587 * c[1] + 0.299 * c[2] > 140 ? kInk : cv::Scalar(255, 255, 255);
}

// A cols x rows grid of values (row-major; NaN: no value) over `rect`, coloured
// by value / vmax, each cell with its value printed.
void heatGrid(cv::Mat &img, cv::Rect rect, const std::vector<double> &values, int cols, int rows, double vmax,
	      int colormap, const char *format, std::vector<PictureText> *texts)
{
	Pen small = draw::penFor(700);
	small.scale = std::clamp(rect.width / double(cols) / 100.0, 0.28, 0.5);
	for (int r = 0; r < rows; ++r)
		for (int c = 0; c < cols; ++c) {
			const cv::Rect cell = draw::gridCell(rect, cols, rows, c, r);
			const double v = values[size_t(r * cols + c)];
			const cv::Scalar colour = std::isfinite(v) ? mapColour(colormap, vmax > 0 ? v / vmax : 0.0) : kNoData;
			cv::rectangle(img, cell, colour, cv::FILLED);
			cv::rectangle(img, cell, cv::Scalar(255, 255, 255), 1);
			const std::string label = std::isfinite(v) ? fmt(format, v) : "-";
			int base = 0;
			const cv::Size size = cv::getTextSize(label, draw::kFont, small.scale, 1, &base);
			if (size.width + 2 <= cell.width)
				draw::text(img, label,
					   { cell.x + (cell.width - size.width) / 2, cell.y + (cell.height + size.height) / 2 },
					   small, inkOn(colour), texts, false);
		}
	cv::rectangle(img, rect, kInk, 1);
}

// A vertical colour scale from 0 (bottom) to vmax (top) beside a map, labelled.
void colourScale(cv::Mat &img, cv::Rect rect, double vmax, int colormap, const char *format, const std::string &unit,
		 std::vector<PictureText> *texts)
{
	const Pen pen = draw::penFor(900);
	const cv::Rect bar(rect.x, rect.y, 18, rect.height);
	for (int y = 0; y < bar.height; ++y)
		cv::line(img, { bar.x, bar.y + y }, { bar.x + bar.width - 1, bar.y + y },
			 mapColour(colormap, 1.0 - double(y) / std::max(1, bar.height - 1)));
	cv::rectangle(img, bar, kInk, 1);
	for (int i = 0; i <= 4; ++i) {
		const int y = bar.y + (bar.height - 1) * (4 - i) / 4;
		cv::line(img, { bar.x + bar.width, y }, { bar.x + bar.width + 4, y }, kInk);
		draw::text(img, fmt(format, vmax * i / 4.0), { bar.x + bar.width + 7, y + 5 }, pen, kInk, texts, false);
	}
	draw::text(img, unit, { rect.x, rect.y + rect.height + 18 }, pen, kInk, texts, false);
}

struct Layout {
	cv::Size canvas;
	cv::Rect coverage, uncertainty, residuals, summary;
};

Layout layoutFor(cv::Size image)
{
	Layout l;
	const int h = std::clamp(int(std::lround(kPanelWidth * double(image.height) / std::max(1, image.width))), 120,
				 kPanelWidth);
	const int column = kPanelWidth + kScaleWidth + kMargin;
	const int top = 54 + kTitle, second = top + h + 30 + kTitle;
	l.coverage = { kMargin, top, kPanelWidth, h };
	l.uncertainty = { kMargin + column, top, kPanelWidth, h };
	l.residuals = { kMargin, second, kPanelWidth, h };
	l.summary = { kMargin + column, second, kPanelWidth + kScaleWidth, std::max(h, 460) };
	l.canvas = { kMargin + 2 * column, second + l.summary.height + kMargin };
	return l;
}

// The report's text: titles, bars and figures.
Pen bodyPen()
{
	Pen pen;
	pen.scale = 0.52;
	pen.thickness = 1;
	pen.lineHeight = 22;
	return pen;
}

void panelTitle(cv::Mat &img, cv::Rect panel, const std::string &title, std::vector<PictureText> *texts)
{
	const Pen pen = bodyPen();
	draw::text(img, title, { panel.x, panel.y - 10 }, pen, kInk, texts, false);
}

// Where kept corners fall in a map of `rect` for an image of `size`.
cv::Point2f inRect(const cv::Point2f &p, cv::Size size, cv::Rect rect)
{
	return { float(rect.x + (p.x + 0.5) * rect.width / size.width),
		 float(rect.y + (p.y + 0.5) * rect.height / size.height) };
}

void drawCoveragePanel(const ReportScene &s, cv::Mat &img, cv::Rect rect, std::vector<PictureText> *texts)
{
	Coverage cov(s.pattern, s.imageSize, s.stop.coverage);
	for (const View &v : s.kept)
		if (v.imageSize == s.imageSize)
			cov.add(v.corners, nullptr, v.ids);
	const int cols = cov.options().gridCols, rows = cov.options().gridRows;
	const std::vector<double> counts(cov.cells().begin(), cov.cells().end());
	const double vmax = std::max(1.0, *std::max_element(counts.begin(), counts.end()));
	panelTitle(img, rect,
		   "coverage: accepted corners per cell, " + std::to_string(cov.occupiedCells()) + " of " +
			   std::to_string(cols * rows) + " cells reached",
		   texts);
	heatGrid(img, rect, counts, cols, rows, vmax, cv::COLORMAP_VIRIDIS, "%.0f", texts);
	for (const View &v : s.kept)
		if (v.imageSize == s.imageSize)
			for (const cv::Point2f &p : v.corners)
				cv::circle(img, inRect(p, s.imageSize, rect), 1, cv::Scalar(255, 255, 255), cv::FILLED);
	colourScale(img, { rect.x + rect.width + 10, rect.y, kScaleWidth - 10, rect.height }, vmax, cv::COLORMAP_VIRIDIS,
		    "%.0f", "corners", texts);
}

ProjectionUncertainty uncertaintyOf(const ReportScene &s)
{
	if (s.assessment && s.assessment->uncertainty.valid)
		return s.assessment->uncertainty;
	if (s.calibration)
		return projectionUncertainty(*s.calibration, s.stop.uncertainty);
	return {};
}

void drawUncertaintyPanel(const ReportScene &s, cv::Mat &img, cv::Rect rect, std::vector<PictureText> *texts)
{
	const ProjectionUncertainty u = uncertaintyOf(s);
	if (!u.valid || u.gridCols <= 0 || u.grid.size() != size_t(u.gridCols) * size_t(u.gridRows)) {
		panelTitle(img, rect, "projection uncertainty: no calibration yet", texts);
		cv::rectangle(img, rect, kNoData, cv::FILLED);
		return;
	}
	// The scale ends at the 90th percentile (at least twice the target): a few
	// corner cells far above the rest would leave the others one colour.
	std::vector<double> finite;
	for (double v : u.grid)
		if (std::isfinite(v))
			finite.push_back(v);
	if (finite.empty())
		finite.push_back(0.0);
	std::sort(finite.begin(), finite.end());
	const double vmax = std::max({ finite[finite.size() * 9 / 10], 2.0 * s.stop.targetUncertaintyPx, 1e-3 });
	panelTitle(img, rect,
		   "uncertainty (1 sigma, px): worst " + fmt("%.3f", u.worstPx) + ", mean " + fmt("%.3f", u.meanPx) +
			   (finite.back() > vmax ? ", scale ends at " + fmt("%.2f", vmax) : std::string()),
		   texts);
	heatGrid(img, rect, u.grid, u.gridCols, u.gridRows, vmax, cv::COLORMAP_TURBO, "%.2f", texts);
	colourScale(img, { rect.x + rect.width + 10, rect.y, kScaleWidth - 10, rect.height }, vmax, cv::COLORMAP_TURBO,
		    "%.3f", "px", texts);
}

// 1, 2 or 5 times a power of ten, at most `v`.
double roundDown125(double v)
{
	const double p = std::pow(10.0, std::floor(std::log10(v)));
	return v >= 5 * p ? 5 * p : v >= 2 * p ? 2 * p : p;
}

// The residual vectors, magnified so that the 95th percentile is 3 % of the
// image width long, drawn from each corner over the frame, dimmed (or dark grey).
double drawResidualPanel(const ReportScene &s, cv::Mat &img, cv::Rect rect, int *arrows,
			 std::vector<PictureText> *texts)
{
	cv::rectangle(img, rect, cv::Scalar(50, 50, 50), cv::FILLED);
	if (s.frame && s.frame->size() == s.imageSize && s.frame->type() == CV_8UC1) {
		cv::Mat small, bgr;
		cv::resize(*s.frame, small, rect.size(), 0, 0, cv::INTER_AREA);
		small.convertTo(small, -1, 0.35, 10.0); // dim: the arrows must stand out
		cv::cvtColor(small, bgr, cv::COLOR_GRAY2BGR);
		bgr.copyTo(img(rect));
	}
	std::vector<CornerResidual> res;
	if (s.calibration)
		res = cornerResiduals(s.pattern, *s.calibration, s.kept);
	if (res.empty()) {
		panelTitle(img, rect, "residuals: no calibration yet", texts);
		return 0.0;
	}
	std::vector<double> norms;
	for (const CornerResidual &r : res)
		norms.push_back(std::hypot(r.residual.x, r.residual.y));
	std::nth_element(norms.begin(), norms.begin() + long(norms.size() * 95 / 100), norms.end());
	const double p95 = std::max(norms[norms.size() * 95 / 100], 1e-3);
	const double m = roundDown125(0.03 * s.imageSize.width / p95);
	const double toRect = double(rect.width) / s.imageSize.width;
	for (const CornerResidual &r : res) {
		const cv::Point2f from = inRect(r.at, s.imageSize, rect);
		const cv::Point2f to = from + cv::Point2f(float(r.residual.x * m * toRect), float(r.residual.y * m * toRect));
		cv::arrowedLine(img, from, to, r.dropped ? cv::Scalar(60, 60, 255) : cv::Scalar(0, 230, 255), 1, cv::LINE_AA, 0,
				0.25);
		++*arrows;
	}
	panelTitle(img, rect, "residuals (seen - projected), magnified x" + fmt("%g", m), texts);
	draw::text(img,
		   std::to_string(res.size()) + " corners, 95 % under " + fmt("%.3f", p95) +
			   " px; red: dropped as outliers",
		   { rect.x + 6, rect.y + rect.height - 8 }, bodyPen(), cv::Scalar(230, 230, 230), texts, false);
	return m;
}

// One progress bar: its label, then the bar and the percentage.
void progressBar(cv::Mat &img, cv::Point at, int width, double f, const std::string &label,
		 std::vector<PictureText> *texts)
{
	const Pen pen = bodyPen();
	f = std::clamp(std::isfinite(f) ? f : 0.0, 0.0, 1.0);
	draw::text(img, label, at, pen, kInk, texts, false);
	const cv::Rect box(at.x, at.y + 6, width - 70, 12);
	cv::rectangle(img, cv::Rect(box.x, box.y, int(box.width * f), box.height),
		      f >= 1.0 ? cv::Scalar(60, 170, 60) : cv::Scalar(200, 140, 40), cv::FILLED);
	cv::rectangle(img, box, kInk, 1);
	draw::text(img, fmt("%.0f %%", f * 100.0), { box.x + box.width + 8, box.y + 11 }, pen, kInk, texts, false);
}

// Progress to done: each criterion of the stop rule as a bar.
int drawProgress(const ReportScene &s, cv::Mat &img, cv::Rect rect, std::vector<PictureText> *texts)
{
	int y = rect.y + 22;
	const int step = 40;
	const ProjectionUncertainty u = uncertaintyOf(s);
	if (s.stop.targetUncertaintyPx > 0.0) {
		const double f = u.valid && u.worstPx > 0 ? s.stop.targetUncertaintyPx / u.worstPx : 0.0;
		progressBar(img, { rect.x, y }, rect.width,
			    f, u.valid ? "worst uncertainty " + fmt("%.3f", u.worstPx) + " px, target " +
						 fmt("%.3f px", s.stop.targetUncertaintyPx)
				       : std::string("worst uncertainty: no calibration yet"),
			    texts);
		y += step;
	}
	const int views = int(s.kept.size());
	progressBar(img, { rect.x, y }, rect.width, s.stop.minViews > 0 ? double(views) / s.stop.minViews : 1.0,
		    std::to_string(views) + " views kept, at least " + std::to_string(s.stop.minViews) + " needed", texts);
	y += step;
	Coverage cov(s.pattern, s.imageSize, s.stop.coverage);
	for (const View &v : s.kept)
		if (v.imageSize == s.imageSize)
			cov.add(v.corners, nullptr, v.ids);
	const int reached = 4 - int(cov.missingImageCorners().size());
	progressBar(img, { rect.x, y }, rect.width, reached / 4.0,
		    "image corners reached: " + std::to_string(reached) + " of 4", texts);
	y += step;
	const auto ros = s.assessment ? s.assessment->coverage.progress() : cov.progress();
	const char *names[] = { "x", "y", "size", "skew" };
	for (int i = 0; i < 4; ++i)
		progressBar(img, { rect.x + (i % 2) * rect.width / 2, y + (i / 2) * step }, rect.width / 2 - 10, ros[i],
			    std::string("spread in ") + names[i], texts);
	return y + 2 * step;
}

// The calibration's headline figures, a line each.
std::vector<std::string> figureLines(const ReportScene &s)
{
	std::vector<std::string> lines;
	const Assessment *a = s.assessment;
	lines.push_back(a && a->done ? "done (" + a->stopReason + ")" : std::string("not done yet"));
	if (a && !a->done)
		for (size_t i = 0; i < a->missing.size() && i < 2; ++i)
			lines.push_back("missing: " + a->missing[i]);
	if (!s.calibration) {
		lines.push_back("no calibration yet");
		return lines;
	}
	const Calibration &c = *s.calibration;
	const CameraModel &m = c.model;
	lines.push_back(std::string("model ") + lensKindName(m.kind) + ", RMS " + fmt("%.3f px", c.rms) + ", " +
			std::to_string(c.viewNames.size()) + " views, " + std::to_string(c.cornersUsed) + " corners, " +
			std::to_string(c.outliersDropped) + " dropped");
	const std::vector<std::string> names = m.parameterNames();
	auto pm = [&](size_t i, const char *f) {
		return names[i] + " " + fmt(f, m.params[i]) + (c.stddev[i] > 0 ? " +- " + fmt(f, c.stddev[i]) : "");
	};
	lines.push_back(pm(CameraModel::Fx, "%.2f") + "   " + pm(CameraModel::Fy, "%.2f"));
	lines.push_back(pm(CameraModel::Cx, "%.2f") + "   " + pm(CameraModel::Cy, "%.2f"));
	std::string d;
	for (size_t i = CameraModel::kDistortion; i < names.size(); ++i) {
		d += (d.empty() ? "" : "   ") + pm(i, "%.4f");
		if ((i - CameraModel::kDistortion) % 2 == 1 || i + 1 == names.size()) {
			lines.push_back(d);
			d.clear();
		}
	}
	if (a)
		for (size_t i = 0; i < a->warnings.size() && i < 2; ++i)
			lines.push_back("warning: " + a->warnings[i]);
	return lines;
}

void drawSummary(const ReportScene &s, cv::Mat &img, cv::Rect rect, std::vector<PictureText> *texts)
{
	panelTitle(img, rect, "progress to done", texts);
	int y = drawProgress(s, img, rect, texts);
	const Pen pen = bodyPen();
	for (const std::string &line : figureLines(s))
		for (const std::string &part : draw::wrap(line, rect.width, pen)) {
			if (y > rect.y + rect.height)
				return;
			draw::text(img, part, { rect.x, y }, pen, kInk, texts, false);
			y += pen.lineHeight;
		}
}

} // namespace

ReportPicture reportLayout(cv::Size imageSize)
{
	ReportPicture pic;
	const Layout l = layoutFor(imageSize);
	pic.coverageMap = l.coverage;
	pic.uncertaintyMap = l.uncertainty;
	pic.residualPlot = l.residuals;
	pic.summary = l.summary;
	return pic;
}

ReportPicture drawReport(const ReportScene &scene)
{
	if (scene.imageSize.width <= 0 || scene.imageSize.height <= 0)
		return {};
	const Layout l = layoutFor(scene.imageSize);
	ReportPicture pic = reportLayout(scene.imageSize);
	pic.image = cv::Mat(l.canvas, CV_8UC3, kBackground);
	Pen title = draw::penFor(1500);
	title.scale = 0.8;
	title.thickness = 2;
	draw::text(pic.image,
		   "calibd report for " + scene.camera + ": " + std::to_string(scene.imageSize.width) + "x" +
			   std::to_string(scene.imageSize.height) + ", " + scene.pattern.toString(),
		   { kMargin, 40 }, title, kInk, &pic.texts, false);
	drawCoveragePanel(scene, pic.image, l.coverage, &pic.texts);
	drawUncertaintyPanel(scene, pic.image, l.uncertainty, &pic.texts);
	pic.magnification = drawResidualPanel(scene, pic.image, l.residuals, &pic.arrows, &pic.texts);
	drawSummary(scene, pic.image, l.summary, &pic.texts);
	return pic;
}

} // namespace calibd
