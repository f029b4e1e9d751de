// The live picture and the report (core/pictures.h), read through the layout
// the drawing functions return and a few pixel statistics.
#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <string>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "assessment.h"
#include "pictures.h"
#include "uncertainty.h"

using namespace calibd;

namespace {

const cv::Size kImage(640, 480);

PatternSpec board()
{
	std::string error;
	return *PatternSpec::parse("chessboard:9x6:0.025", &error);
}

CameraModel pinhole()
{
	return CameraModel::fromOpenCv(cv::Matx33d(500, 0, 319.5, 0, 500, 239.5, 0, 0, 1), { 0, 0, 0, 0, 0 }, kImage);
}

// The hypothetical view of `region` at the given tilt, as a guidance would ask for it.
Guidance guidanceFor(const std::string &region, double tx, double ty)
{
	Guidance g;
	for (const HypotheticalView &h : hypotheticalViews(board(), pinhole(), 0.5, 40.0))
		if (h.region == region && h.tiltAboutXDeg == tx && h.tiltAboutYDeg == ty) {
			g.valid = true;
			g.region = h.region;
			g.target = h.target;
			g.tiltAboutXDeg = tx;
			g.tiltAboutYDeg = ty;
			g.distance = 0.5;
			g.pose = h.pose;
			g.outline = boardOutline(board(), pinhole(), h.pose);
			g.text = "hold the board in the " + region + " of the image";
		}
	return g;
}

// Where the diagonals of a quadrilateral cross.
cv::Point2d diagonalsCross(const std::vector<cv::Point2d> &q)
{
	const cv::Point2d a = q[0], b = q[2], c = q[1], d = q[3];
	const cv::Point2d r = b - a, s = d - c;
	const double t = ((c - a).x * s.y - (c - a).y * s.x) / (r.x * s.y - r.y * s.x);
	return a + t * r;
}

// A view of the board at `pose`, its corners moved by `offset` (a known residual).
View viewAt(const std::string &name, const RtCamBoard &pose, cv::Point2f offset)
{
	std::vector<cv::Point2d> px;
	EXPECT_TRUE(projectBoard(pinhole(), pose, board().boardPoints(), &px));
	View v;
	v.frameName = name;
	v.imageSize = kImage;
	for (const cv::Point2d &p : px)
		v.corners.emplace_back(float(p.x) + offset.x, float(p.y) + offset.y);
	return v;
}

bool hasText(const std::vector<PictureText> &texts, const std::string &part)
{
	return std::any_of(texts.begin(), texts.end(),
			   [&](const PictureText &t) { return t.text.find(part) != std::string::npos; });
}

// With CALIBD_TEST_ARTEFACTS set, the pictures are kept there to be looked at.
void keep(const std::string &name, const cv::Mat &img)
{
	if (const char *dir = std::getenv("CALIBD_TEST_ARTEFACTS"))
		cv::imwrite(std::string(dir) + "/" + name + ".png", img);
}

cv::Mat greyFrame()
{
	return cv::Mat(kImage, CV_8UC1, cv::Scalar(128));
}

} // namespace

TEST(Pictures, TheOutlineIsTheBoardAtTheGuidedPose)
{
	for (const auto &[region, tx, ty] : { std::tuple{ "top-left corner", 0.0, 0.0 },
					      std::tuple{ "right edge", 0.0, 40.0 }, std::tuple{ "centre", -40.0, 0.0 } }) {
		const Guidance g = guidanceFor(region, tx, ty);
		ASSERT_TRUE(g.valid) << region;
		ASSERT_EQ(g.outline.size(), 4u);
		// The board's centre is where the diagonals of its outline cross (a
		// pinhole keeps lines straight): on the guidance's target.
		const cv::Point2d c = diagonalsCross(g.outline);
		EXPECT_NEAR(c.x, g.target.x, 0.5) << region;
		EXPECT_NEAR(c.y, g.target.y, 0.5) << region;
		// Top-left first, clockwise: the board's x axis runs right in the image.
		EXPECT_LT(g.outline[0].x, g.outline[1].x);
		EXPECT_LT(g.outline[1].y, g.outline[2].y);
	}
	// Tilted about y: the edge turned away looks shorter.
	const Guidance t = guidanceFor("centre", 0.0, 40.0);
	EXPECT_LT(cv::norm(t.outline[3] - t.outline[0]), cv::norm(t.outline[2] - t.outline[1]));
}

TEST(Pictures, TheLivePictureDrawsTheOutlineWhereTheGuidanceAsks)
{
	const Guidance g = guidanceFor("top-left corner", 0.0, 0.0);
	const Detection none;
	const std::string decision = "no_board";
	const std::vector<View> kept;
	const LiveScene scene{ board(), none, decision, kept, &g, false };
	for (int width : { 0, 320 }) {
		const LivePicture pic = drawLivePicture(greyFrame(), scene, width);
		const double s = width > 0 ? 0.5 : 1.0;
		ASSERT_EQ(pic.image.cols, width > 0 ? 320 : 640);
		EXPECT_DOUBLE_EQ(pic.scale, s);
		ASSERT_EQ(pic.outline.size(), 4u);
		for (int i = 0; i < 4; ++i) {
			EXPECT_NEAR(pic.outline[i].x, (g.outline[i].x + 0.5) * s - 0.5, 1e-3);
			// The outline is drawn: the middle of each edge is magenta, not grey.
			const cv::Point2d mid = (pic.outline[i] + pic.outline[(i + 1) % 4]) / 2.0;
			const cv::Vec3b px = pic.image.at<cv::Vec3b>(int(std::lround(mid.y)), int(std::lround(mid.x)));
			EXPECT_GT(int(px[0]) - int(px[1]), 60) << "edge " << i << " at width " << width;
		}
		EXPECT_TRUE(hasText(pic.texts, "next: hold the board in the top-left corner"));
	}
	// Done: no outline, the picture says so.
	const LiveScene done{ board(), none, decision, kept, &g, true };
	const LivePicture finished = drawLivePicture(greyFrame(), done, 0);
	EXPECT_TRUE(finished.outline.empty());
	EXPECT_TRUE(hasText(finished.texts, "done"));
}

TEST(Pictures, ARefusedFrameCarriesItsReason)
{
	const Guidance g = guidanceFor("centre", 0.0, 0.0);
	Detection det;
	det.found = true;
	det.failure = Detection::Failure::None;
	det.imageSize = kImage;
	det.corners = viewAt("x", g.pose, {}).corners;
	const std::vector<View> kept;
	for (const std::string reason : { "moving", "blurry", "duplicate", "low_gain" }) {
		const LiveScene scene{ board(), det, reason, kept, nullptr, false };
		const LivePicture pic = drawLivePicture(greyFrame(), scene, 0);
		keep("live_refused_" + reason, pic.image);
		EXPECT_EQ(pic.board, LivePicture::Board::Found);
		EXPECT_TRUE(hasText(pic.texts, "refused (" + reason + ")")) << reason;
		EXPECT_TRUE(hasText(pic.texts, "board found: 54 corners"));
		// The corners are drawn in green: a ring round each.
		const cv::Point c(int(std::lround(det.corners[10].x)), int(std::lround(det.corners[10].y)));
		std::vector<cv::Mat> ch;
		cv::split(pic.image(cv::Rect(c.x - 6, c.y - 6, 13, 13)), ch);
		EXPECT_GT(cv::countNonZero(ch[1] > ch[2] + 40), 6) << "at " << c;
	}
	const std::string gain = "gain";
	const LivePicture accepted = drawLivePicture(greyFrame(), LiveScene{ board(), det, gain, kept, nullptr, false }, 0);
	EXPECT_TRUE(hasText(accepted.texts, "accepted (gain)"));
	EXPECT_NE(decisionText("partial").find("refused"), std::string::npos);
	EXPECT_EQ(decisionText("something_new"), "decision: something_new");
}

TEST(Pictures, FoundPartialAndNotFoundAreTold)
{
	const std::vector<View> kept;
	const std::string reason = "partial";
	Detection det;
	det.failure = Detection::Failure::Partial;
	LivePicture pic = drawLivePicture(greyFrame(), LiveScene{ board(), det, reason, kept, nullptr, false }, 0);
	EXPECT_EQ(pic.board, LivePicture::Board::Partial);
	EXPECT_TRUE(hasText(pic.texts, "board partly outside the image"));

	// A ChArUco view holding some of the corners.
	det.found = true;
	det.failure = Detection::Failure::None;
	det.corners = { { 100, 100 }, { 120, 100 }, { 100, 120 } };
	det.ids = { 0, 1, 9 };
	const std::string coverage = "coverage";
	pic = drawLivePicture(greyFrame(), LiveScene{ board(), det, coverage, kept, nullptr, false }, 0);
	EXPECT_EQ(pic.board, LivePicture::Board::Partial);
	EXPECT_TRUE(hasText(pic.texts, "board found in part: 3 of 54 corners"));
}

TEST(Pictures, NoBoardIsNotJustTheGreyFrame)
{
	const Guidance g = guidanceFor("centre", 0.0, 0.0);
	const std::vector<View> kept = { viewAt("a", guidanceFor("top-left corner", 0, 0).pose, {}),
					 viewAt("b", guidanceFor("bottom-right corner", 0, 0).pose, {}) };
	const Detection none;
	const std::string reason = "no_board";
	const LivePicture pic = drawLivePicture(greyFrame(), LiveScene{ board(), none, reason, kept, &g, false }, 0);
	keep("live_no_board", pic.image);
	EXPECT_EQ(pic.board, LivePicture::Board::NotFound);
	EXPECT_TRUE(hasText(pic.texts, "no board found"));
	EXPECT_TRUE(hasText(pic.texts, "refused (no_board)"));
	EXPECT_TRUE(hasText(pic.texts, "2 views kept"));
	EXPECT_GT(pic.coverageCells, 2);
	cv::Mat diff;
	cv::cvtColor(pic.image, diff, cv::COLOR_BGR2GRAY);
	cv::absdiff(diff, cv::Scalar(128), diff);
	const double changed = cv::countNonZero(diff > 10) / double(diff.total());
	EXPECT_GT(changed, 0.1) << "the picture is mostly the bare grey frame";
	// Coloured pixels (the coverage tint, the outline), not only grey ones.
	std::vector<cv::Mat> ch;
	cv::split(pic.image, ch);
	cv::Mat spread;
	cv::absdiff(ch[1], ch[2], spread);
	EXPECT_GT(cv::countNonZero(spread > 20), 2000);
}

TEST(Pictures, ResidualsAreSeenMinusProjected)
{
	const Guidance g = guidanceFor("centre", 0.0, 0.0);
	Calibration c;
	c.model = pinhole();
	c.viewNames = { "a" };
	c.poses = { g.pose };
	c.perViewDroppedCorners = { { 5 } };
	const std::vector<View> kept = { viewAt("a", g.pose, { 0.25f, -0.5f }), viewAt("unused", g.pose, {}) };
	const std::vector<CornerResidual> r = cornerResiduals(board(), c, kept);
	ASSERT_EQ(r.size(), 54u);
	for (size_t k = 0; k < r.size(); ++k) {
		EXPECT_NEAR(r[k].residual.x, 0.25, 1e-3);
		EXPECT_NEAR(r[k].residual.y, -0.5, 1e-3);
		EXPECT_EQ(r[k].dropped, k == 5);
	}
}

namespace {

// Mean and spread of a picture's pixels inside `r`.
void stats(const cv::Mat &img, cv::Rect r, double *mean, double *sd)
{
	cv::Mat grey;
	cv::cvtColor(img(r), grey, cv::COLOR_BGR2GRAY);
	cv::Scalar m, s;
	cv::meanStdDev(grey, m, s);
	*mean = m[0];
	*sd = s[0];
}

} // namespace

TEST(Pictures, TheReportHasItsMapsAndArrows)
{
	std::vector<View> kept;
	Calibration c;
	c.model = pinhole();
	c.rms = 0.2;
	int i = 0;
	for (const HypotheticalView &h : hypotheticalViews(board(), pinhole(), 0.5, 40.0)) {
		const std::string name = "v" + std::to_string(i++);
		kept.push_back(viewAt(name, h.pose, { 0.1f * float(i % 3), -0.05f * float(i % 5) }));
		c.viewNames.push_back(name);
		c.poses.push_back(h.pose);
	}
	Coverage cov(board(), kImage);
	Assessment a(cov);
	a.uncertainty.valid = true;
	a.uncertainty.gridCols = 16;
	a.uncertainty.gridRows = 12;
	for (int r = 0; r < 12; ++r)
		for (int col = 0; col < 16; ++col)
			a.uncertainty.grid.push_back(0.05 + 0.01 * std::hypot(col - 7.5, r - 5.5));
	a.uncertainty.worstPx = 0.14;
	a.uncertainty.meanPx = 0.09;
	const StopOptions stop;
	const std::string name = "left";
	const PatternSpec pattern = board();
	const cv::Mat frame = greyFrame();
	const ReportPicture pic = drawReport(ReportScene{ name, pattern, kImage, kept, &c, &a, stop, &frame });
	ASSERT_FALSE(pic.image.empty());
	keep("report", pic.image);
	EXPECT_GE(pic.image.cols, 1000);
	const ReportPicture layout = reportLayout(kImage);
	EXPECT_EQ(layout.coverageMap, pic.coverageMap);
	EXPECT_EQ(layout.residualPlot, pic.residualPlot);
	double bgMean, bgSd;
	stats(pic.image, cv::Rect(0, pic.image.rows - 10, 10, 10), &bgMean, &bgSd);
	for (const cv::Rect &r : { pic.coverageMap, pic.uncertaintyMap }) {
		double m, sd;
		stats(pic.image, r, &m, &sd);
		EXPECT_GT(std::abs(m - bgMean), 30.0) << r;
		EXPECT_GT(sd, 10.0) << r << ": a map of one colour";
	}
	EXPECT_EQ(pic.arrows, int(kept.size() * 54));
	EXPECT_GT(pic.magnification, 1.0);
	EXPECT_TRUE(hasText(pic.texts, "magnified x"));
	EXPECT_TRUE(hasText(pic.texts, "0.14")); // a value printed in its cell or on the scale
	EXPECT_TRUE(hasText(pic.texts, "fx 500.00"));
	EXPECT_TRUE(hasText(pic.texts, "views kept"));
	// The arrows are there: yellow pixels in the residual plot.
	std::vector<cv::Mat> ch;
	cv::split(pic.image(pic.residualPlot), ch);
	EXPECT_GT(cv::countNonZero((ch[2] > 150) & (ch[0] < 100)), 500);
}
