#pragma once

// Views of a board from a known camera, without images: the true corners of a
// board at a chosen pose, with optional Gaussian corner noise. Shared by the
// gate's unit and sequence tests.

#include <cmath>
#include <random>
#include <vector>

#include <opencv2/calib3d.hpp>

#include "calibration.h"
#include "camera_model.h"
#include "detection.h"
#include "pattern.h"
#include "uncertainty.h"
#include "view.h"

namespace calibd::testing {

// A 640x480 camera with noticeable barrel distortion.
inline CameraModel trueCamera(cv::Size size = { 640, 480 })
{
	CameraModel m;
	m.imageSize = size;
	const double s = size.width / 640.0;
	m.params = { 520.0 * s, 515.0 * s, 322.0 * s, 238.0 * s, 0.0, -0.28, 0.09, 0.0008, -0.0005, 0.0 };
	return m;
}

inline PatternSpec board9x6(double square = 0.025)
{
	PatternSpec p;
	p.cols = 9;
	p.rows = 6;
	p.squareSize = square;
	return p;
}

// Board whose centre is on the ray through `pixel` at depth `z`, tilted about its
// x then y axes (degrees; positive x: bottom edge away, positive y: left edge away)
// and rolled about the optical axis.
inline RtCamBoard poseAt(const CameraModel &m, const PatternSpec &p, cv::Point2d pixel, double z, double tiltX,
			double tiltY, double roll = 0.0)
{
	cv::Point2d xy;
	if (!m.undistort(pixel, &xy))
		xy = { (pixel.x - m.cx()) / m.fx(), (pixel.y - m.cy()) / m.fy() };
	const double ax = tiltX * M_PI / 180.0, ay = tiltY * M_PI / 180.0, az = roll * M_PI / 180.0;
	const cv::Matx33d Rx(1, 0, 0, 0, std::cos(ax), -std::sin(ax), 0, std::sin(ax), std::cos(ax));
	const cv::Matx33d Ry(std::cos(ay), 0, std::sin(ay), 0, 1, 0, -std::sin(ay), 0, std::cos(ay));
	const cv::Matx33d Rz(std::cos(az), -std::sin(az), 0, std::sin(az), std::cos(az), 0, 0, 0, 1);
	const cv::Matx33d R = Rz * Ry * Rx;
	const cv::Vec3d cb((p.cols - 1) * p.squareSize / 2.0, (p.rows - 1) * p.squareSize / 2.0, 0.0);
	RtCamBoard pose;
	cv::Rodrigues(R, pose.rvec);
	pose.tvec = cv::Vec3d(xy.x * z, xy.y * z, z) - R * cb;
	return pose;
}

inline std::vector<cv::Point2f> cornersAt(const CameraModel &m, const PatternSpec &p, const RtCamBoard &pose,
					  double noisePx = 0.0, std::mt19937 *rng = nullptr)
{
	std::vector<cv::Point2d> px;
	projectBoard(m, pose, p.boardPoints(), &px);
	std::normal_distribution<double> n(0.0, 1.0);
	std::vector<cv::Point2f> out;
	for (const auto &q : px) {
		double dx = 0.0, dy = 0.0;
		if (rng && noisePx > 0.0) {
			dx = noisePx * n(*rng);
			dy = noisePx * n(*rng);
		}
		out.emplace_back(static_cast<float>(q.x + dx), static_cast<float>(q.y + dy));
	}
	return out;
}

// Like poseAt(), but slides the board so that its corners reach `marginPx` from
// the image's left (sx = -1) or right (sx = +1) edge and top (sy = -1) or bottom
// (sy = +1) edge; 0 keeps it centred on that axis.
inline RtCamBoard poseReaching(const CameraModel &m, const PatternSpec &p, int sx, int sy, double z, double tiltX,
			      double tiltY, double roll = 0.0, double marginPx = 6.0)
{
	const double W = m.imageSize.width - 1.0, H = m.imageSize.height - 1.0;
	cv::Point2d at(W / 2.0, H / 2.0);
	RtCamBoard pose = poseAt(m, p, at, z, tiltX, tiltY, roll);
	for (int it = 0; it < 30; it++) {
		const auto c = cornersAt(m, p, pose);
		double x0 = 1e9, x1 = -1e9, y0 = 1e9, y1 = -1e9;
		for (const auto &q : c) {
			x0 = std::min<double>(x0, q.x);
			x1 = std::max<double>(x1, q.x);
			y0 = std::min<double>(y0, q.y);
			y1 = std::max<double>(y1, q.y);
		}
		const double dx = sx < 0 ? marginPx - x0 : sx > 0 ? W - marginPx - x1 : W / 2.0 - (x0 + x1) / 2.0;
		const double dy = sy < 0 ? marginPx - y0 : sy > 0 ? H - marginPx - y1 : H / 2.0 - (y0 + y1) / 2.0;
		if (std::abs(dx) < 0.2 && std::abs(dy) < 0.2)
			break;
		at += cv::Point2d(0.7 * dx, 0.7 * dy);
		pose = poseAt(m, p, at, z, tiltX, tiltY, roll);
	}
	return pose;
}

inline Detection detectionOf(const std::vector<cv::Point2f> &corners, cv::Size size, uint64_t seq = 0,
			     std::string name = "")
{
	Detection d;
	d.found = true;
	d.failure = Detection::Failure::None;
	d.corners = corners;
	d.imageSize = size;
	d.sharpness = 0.8;
	d.sequence = seq;
	d.frameName = name.empty() ? "f" + std::to_string(seq) : name;
	return d;
}

inline View viewOf(const std::vector<cv::Point2f> &corners, cv::Size size, uint64_t id, std::string name = "")
{
	View v;
	v.id = id;
	v.frameName = name.empty() ? "v" + std::to_string(id) : name;
	v.imageSize = size;
	v.corners = corners;
	return v;
}

// A calibration at the true model whose covariance is what views at `poses`
// with corner noise `noisePx` (per coordinate) give: the linearized result of
// a solve, without running one.
inline Calibration calibrationFrom(const CameraModel &m, const PatternSpec &p, const std::vector<RtCamBoard> &poses,
				   double noisePx, const std::vector<std::string> &names = {})
{
	Calibration c;
	c.model = m;
	c.pattern = p;
	c.poses = poses;
	c.rms = noisePx * std::sqrt(2.0);
	c.noiseVariance = noisePx * noisePx; // what the covariance below is scaled by
	c.summary.run = c.summary.converged = c.summary.usable = true;
	const IntrinsicMask mask = defaultFreeIntrinsics(m);
	IntrinsicMatrix info = IntrinsicMatrix::Zero(), v;
	for (size_t i = 0; i < poses.size(); i++) {
		if (viewInformation(m, poses[i], p.boardPoints(), &v))
			info += v / (noisePx * noisePx);
		c.viewNames.push_back(i < names.size() ? names[i] : "v" + std::to_string(i));
	}
	IntrinsicMatrix cov;
	if (covarianceFromInformation(info, mask, &cov)) {
		c.covariance.assign(cov.data(), cov.data() + cov.size()); // symmetric: order does not matter
		for (int i = 0; i < kIntrinsics; i++)
			c.stddev[i] = std::sqrt(cov(i, i));
	}
	return c;
}

// Projection error of `est` against `truth` over a grid: |project_est(ray_truth(u)) - u|,
// RMS over the grid, px.
inline double modelErrorRms(const CameraModel &truth, const CameraModel &est, int cols = 16, int rows = 12)
{
	double sum = 0.0;
	int n = 0;
	for (int r = 0; r < rows; r++)
		for (int c = 0; c < cols; c++) {
			const cv::Point2d u((truth.imageSize.width - 1.0) * c / (cols - 1),
					    (truth.imageSize.height - 1.0) * r / (rows - 1));
			cv::Point2d xy;
			if (!truth.undistort(u, &xy))
				continue;
			double pu, pv;
			CameraModel::projectNormalized(est.kind, est.params.data(), xy.x, xy.y, &pu, &pv);
			sum += (pu - u.x) * (pu - u.x) + (pv - u.y) * (pv - u.y);
			n++;
		}
	return n ? std::sqrt(sum / n) : INFINITY;
}

} // namespace calibd::testing
