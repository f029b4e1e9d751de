// A rig's report (pictures.h): the rig from above, each camera's pose and sigma,
// the kept boards, and the figures.
#include <algorithm>
#include <cmath>
#include <cstdio>

#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

#include "picture_draw.h"
#include "pictures.h"

namespace calibd {

namespace {

const cv::Scalar kBackground(245, 245, 245);
const cv::Scalar kInk(30, 30, 30);
const cv::Scalar kBoard(150, 150, 150);
const cv::Scalar kCameraColours[] = { { 180, 90, 20 }, { 30, 30, 200 }, { 30, 150, 30 }, { 160, 40, 160 } };
constexpr int kMargin = 24;
constexpr int kTitle = 30;
constexpr int kPlotWidth = 700;

std::string fmt(const char *f, double a, double b = 0.0, double c = 0.0)
{
	char buf[160];
	std::snprintf(buf, sizeof buf, f, a, b, c);
	return buf;
}

// Camera c's centre and viewing direction in the reference's coordinates.
struct CameraPlace {
	cv::Vec3d centre, axis;
	cv::Matx22d covXz; // of the centre in x-z (the translation's sigmas); NaN: none
};

CameraPlace placeOf(const RigCalibration &rig, size_t c)
{
	cv::Matx33d R;
	cv::Rodrigues(rig.rtCamRef[c].rvec, R);
	const cv::Matx33d Rt = R.t();
	CameraPlace p{ -(Rt * rig.rtCamRef[c].tvec), Rt * cv::Vec3d(0, 0, 1), cv::Matx22d::all(NAN) };
	if (c < rig.rtCamRefSigma.size()) {
		const auto &s = rig.rtCamRefSigma[c];
		const cv::Matx33d cov = Rt * cv::Matx33d::diag({ s[3] * s[3], s[4] * s[4], s[5] * s[5] }) * R;
		p.covXz = { cov(0, 0), cov(0, 2), cov(2, 0), cov(2, 2) };
	}
	return p;
}

// The kept boards' x axis through their centre, in the reference's x-z plane.
std::vector<std::pair<cv::Point2d, cv::Point2d>> boardSegments(const PatternSpec &pattern, const RigCalibration &rig)
{
	std::vector<std::pair<cv::Point2d, cv::Point2d>> out;
	const double a = pattern.squareSize, yc = (pattern.rows - 1) * a / 2.0;
	for (size_t i = 0; i < rig.rtRefBoard.size(); ++i) {
		if (i >= rig.instantSeen.size() || !rig.instantSeen[i])
			continue;
		cv::Matx33d R;
		cv::Rodrigues(rig.rtRefBoard[i].rvec, R);
		const cv::Vec3d l = R * cv::Vec3d(-a, yc, 0) + rig.rtRefBoard[i].tvec;
		const cv::Vec3d r = R * cv::Vec3d(pattern.cols * a, yc, 0) + rig.rtRefBoard[i].tvec;
		out.push_back({ { l[0], l[2] }, { r[0], r[2] } });
	}
	return out;
}

// Metres in the x-z plane to picture px: everything drawn fits the plot.
struct TopView {
	cv::Rect plot;
	cv::Point2d mid;
	double scale = 1.0;
	cv::Point at(const cv::Point2d &xz) const
	{
		return { int(std::lround(plot.x + plot.width / 2.0 + (xz.x - mid.x) * scale)),
			 int(std::lround(plot.y + plot.height / 2.0 - (xz.y - mid.y) * scale)) };
	}
};

TopView fitView(cv::Rect plot, const std::vector<CameraPlace> &cams,
		const std::vector<std::pair<cv::Point2d, cv::Point2d>> &boards)
{
	std::vector<cv::Point2d> pts;
	for (const CameraPlace &c : cams)
		pts.push_back({ c.centre[0], c.centre[2] });
	for (const auto &[l, r] : boards)
		pts.insert(pts.end(), { l, r });
	double x0 = 0, x1 = 0, z0 = 0, z1 = 0;
	for (const cv::Point2d &p : pts)
		if (std::isfinite(p.x) && std::isfinite(p.y)) {
			x0 = std::min(x0, p.x), x1 = std::max(x1, p.x), z0 = std::min(z0, p.y), z1 = std::max(z1, p.y);
		}
	// Room around it all: for the cameras' labels beside them and below.
	const double span = std::max({ x1 - x0, z1 - z0, 0.05 });
	x0 -= 0.3 * span, x1 += 0.3 * span, z0 -= 0.15 * span, z1 += 0.05 * span;
	TopView v{ plot, { (x0 + x1) / 2.0, (z0 + z1) / 2.0 }, 0.0 };
	v.scale = std::min(plot.width / (x1 - x0), plot.height / (z1 - z0));
	return v;
}

// 1, 2 or 5 times a power of ten, at most x.
double roundDown125(double x)
{
	const double p = std::pow(10.0, std::floor(std::log10(x)));
	return x >= 5 * p ? 5 * p : x >= 2 * p ? 2 * p : p;
}

// The magnification that draws the largest sigma ellipse about 30 px across its semi-axis.
double sigmaMagnification(const std::vector<CameraPlace> &cams, double scale)
{
	double worst = 0.0;
	for (size_t c = 1; c < cams.size(); ++c) {
		const cv::Matx22d &m = cams[c].covXz;
		if (std::isfinite(m(0, 0)) && std::isfinite(m(1, 1)))
			worst = std::max(worst, std::sqrt(std::max(m(0, 0), m(1, 1))));
	}
	return worst > 0.0 ? std::max(1.0, roundDown125(30.0 / (worst * scale))) : 0.0;
}

void drawEllipse(cv::Mat &img, const TopView &v, const CameraPlace &c, double magnification, const cv::Scalar &colour)
{
	cv::Mat vals, vecs;
	if (!std::isfinite(c.covXz(0, 0)) || !cv::eigen(cv::Mat(c.covXz), vals, vecs))
		return;
	const double a = std::sqrt(std::max(0.0, vals.at<double>(0))) * v.scale * magnification;
	const double b = std::sqrt(std::max(0.0, vals.at<double>(1))) * v.scale * magnification;
	// The picture's y runs against z: the angle's sign flips.
	const double angle = -std::atan2(vecs.at<double>(0, 1), vecs.at<double>(0, 0)) * 180.0 / CV_PI;
	cv::ellipse(img, v.at({ c.centre[0], c.centre[2] }), cv::Size(std::max(1, int(a)), std::max(1, int(b))), angle, 0,
		    360, colour, 2, cv::LINE_AA);
}

// Camera c: its centre, its viewing direction, its sigma ellipse and its labels.
void drawCamera(cv::Mat &img, const TopView &v, const RigReportScene &s, const CameraPlace &p, size_t c,
		double magnification, RigReportPicture *pic)
{
	const cv::Scalar colour = kCameraColours[c % 4];
	const cv::Point at = v.at({ p.centre[0], p.centre[2] });
	const cv::Point2d dir = cv::Point2d(p.axis[0], p.axis[2]) * (1.0 / std::max(1e-9, std::hypot(p.axis[0], p.axis[2])));
	cv::arrowedLine(img, at, at + cv::Point(int(50 * dir.x), int(-50 * dir.y)), colour, 2, cv::LINE_AA, 0, 0.25);
	cv::circle(img, at, 7, colour, cv::FILLED, cv::LINE_AA);
	if (c > 0 && magnification > 0.0)
		drawEllipse(img, v, p, magnification, colour);
	pic->cameraAt.push_back(at);
	const draw::Pen pen = draw::penFor(900);
	const std::string name = c < s.cameras.size() ? s.cameras[c] : fmt("camera %.0f", double(c));
	const RigCalibration &rig = s.calibration;
	std::vector<std::string> lines = { c == 0 ? name + " (reference)" : name };
	if (c > 0) {
		const PoseSigma sigma = poseSigmaOf(rig, c);
		lines.push_back(fmt("%.1f mm, %.2f deg", 1000.0 * cv::norm(rig.rtCamRef[c].tvec),
				    cv::norm(rig.rtCamRef[c].rvec) * 180.0 / CV_PI));
		lines.push_back(fmt("sigma %.3f mm, %.4f deg", sigma.translationMm, sigma.rotationDeg));
	}
	// The reference's label to its left, the others' to their right, the lines below its centre.
	for (size_t k = 0; k < lines.size(); ++k) {
		int base = 0;
		const int width = cv::getTextSize(lines[k], draw::kFont, pen.scale, pen.thickness, &base).width;
		const int x = c == 0 ? at.x - 16 - width : at.x + 16;
		draw::text(img, lines[k], { x, at.y + 6 + int(k) * pen.lineHeight }, pen, colour, &pic->texts, false);
	}
}

// The figures beside the plot: the solve's, each camera's, and the status lines.
void drawPanel(cv::Mat &img, const RigReportScene &s, RigReportPicture *pic)
{
	const draw::Pen pen = draw::penFor(900);
	const int x = pic->plot.br().x + kMargin, width = img.cols - x - kMargin;
	int y = pic->plot.y + pen.lineHeight;
	const RigCalibration &rig = s.calibration;
	std::vector<std::string> lines = { fmt("RMS %.3f px over %.0f corners", rig.rms, double(rig.cornersUsed)),
					   fmt("%.0f kept boards drawn", double(pic->boards)) };
	for (size_t c = 1; c < rig.cameras.size() && c < rig.rtCamRef.size(); ++c) {
		const PoseSigma sigma = poseSigmaOf(rig, c);
		lines.push_back((c < s.cameras.size() ? s.cameras[c] : "camera") +
				fmt(": baseline %.1f mm +- %.3f mm, rotation %.3f deg", 1000.0 * cv::norm(rig.rtCamRef[c].tvec),
				    sigma.translationMm, cv::norm(rig.rtCamRef[c].rvec) * 180.0 / CV_PI) +
				fmt(" +- %.4f deg", sigma.rotationDeg));
	}
	lines.push_back(pic->sigmaMagnification > 0.0 ? fmt("ellipses: 1 sigma of each centre, x%.0f", pic->sigmaMagnification)
						     : "no sigma (no covariance yet)");
	lines.insert(lines.end(), s.status.begin(), s.status.end());
	for (const std::string &line : lines)
		for (const std::string &part : draw::wrap(line, width, pen)) {
			draw::text(img, part, { x, y }, pen, kInk, &pic->texts, false);
			y += pen.lineHeight;
		}
}

} // namespace

RigReportPicture drawRigReport(const RigReportScene &s)
{
	RigReportPicture pic;
	pic.image = cv::Mat(kRigReportSize, CV_8UC3, kBackground);
	pic.plot = cv::Rect(kMargin, kMargin + kTitle, kPlotWidth, kRigReportSize.height - 2 * kMargin - kTitle);
	const RigCalibration &rig = s.calibration;
	const size_t n = std::min(rig.cameras.size(), rig.rtCamRef.size());
	std::vector<CameraPlace> cams;
	for (size_t c = 0; c < n; ++c)
		cams.push_back(placeOf(rig, c));
	const auto boards = boardSegments(s.pattern, rig);
	const TopView view = fitView(pic.plot, cams, boards);
	pic.pxPerMetre = view.scale;
	cv::rectangle(pic.image, pic.plot, cv::Scalar(255, 255, 255), cv::FILLED);
	cv::rectangle(pic.image, pic.plot, cv::Scalar(200, 200, 200), 1);
	for (const auto &[l, r] : boards) {
		cv::line(pic.image, view.at(l), view.at(r), kBoard, 2, cv::LINE_AA);
		pic.boards++;
	}
	pic.sigmaMagnification = sigmaMagnification(cams, view.scale);
	for (size_t c = 0; c < n; ++c)
		drawCamera(pic.image, view, s, cams[c], c, pic.sigmaMagnification, &pic);
	// A scale bar: 10 cm (or 1 cm on a small rig).
	const double bar = view.scale * 0.1 > 40 ? 0.1 : 1.0;
	const cv::Point b0(pic.plot.x + 16, pic.plot.br().y - 16);
	cv::line(pic.image, b0, b0 + cv::Point(int(bar * view.scale), 0), kInk, 2);
	const draw::Pen pen = draw::penFor(900);
	draw::text(pic.image, bar < 1.0 ? "10 cm" : "1 m", b0 + cv::Point(0, -8), pen, kInk, &pic.texts, false);
	draw::text(pic.image, "rig " + s.rig + " from above: the reference's x to the right, z (forward) up",
		   { kMargin, kMargin + kTitle - 10 }, pen, kInk, &pic.texts, false);
	drawPanel(pic.image, s, &pic);
	return pic;
}

} // namespace calibd
