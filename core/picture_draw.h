#pragma once

// Drawing helpers shared by the live picture and the report (pictures.h);
// not for other users.

#include <string>
#include <vector>

#include <opencv2/core/mat.hpp>
#include <opencv2/imgproc.hpp>

#include "pictures.h"

namespace calibd::draw {

inline constexpr int kFont = cv::FONT_HERSHEY_SIMPLEX;

// Font scale, stroke and line height for a picture `width` px wide.
struct Pen {
	double scale = 0.5;
	int thickness = 1;
	int lineHeight = 20;
};
Pen penFor(int width);

// The line in the ASCII the picture fonts have ("40°" becomes "40 deg").
std::string ascii(const std::string &line);
// Draws one line (in ascii()) (baseline at `origin`), outlined in black so that it reads on
// any background unless `outlined` is false, and records it in *texts.
void text(cv::Mat &img, const std::string &line, cv::Point origin, const Pen &pen, const cv::Scalar &colour,
	  std::vector<PictureText> *texts, bool outlined = true);
// A sentence cut into lines of at most `width` px (a word longer than that
// gets a line of its own).
std::vector<std::string> wrap(const std::string &sentence, int width, const Pen &pen);
// Cell (c, r) of a cols x rows grid over `area`: the cells tile it exactly.
cv::Rect gridCell(cv::Rect area, int cols, int rows, int c, int r);
// Scales the pixels of `band` by `keep` (a dark band under text).
void darken(cv::Mat &img, cv::Rect band, double keep);
// Mixes `colour` into `cell` with weight `alpha`.
void blend(cv::Mat &img, cv::Rect cell, const cv::Scalar &colour, double alpha);

} // namespace calibd::draw
