#pragma once

// Sample payload contents for the protocol and status-rendering tests: a
// calibration, its uncertainty, guidance and coverage, a capturing camera.

#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "protocol.h"
#include "protocol_payloads.h"

namespace calibd::testing {


// The parameters of the opencv5 model (fx fy cx cy s k1 k2 p1 p2 k3) in CameraModel::params.
inline constexpr int kOpenCv5Count = 10;

// The payload as a client reads it: sent, parsed back, unchanged.
inline nlohmann::json overTheWire(const nlohmann::json &j)
{
	std::string line = protocol::encodeLine(j);
	line.pop_back();
	const nlohmann::json back = nlohmann::json::parse(line);
	EXPECT_EQ(back, j);
	return back;
}

inline PatternSpec board()
{
	std::string error;
	const auto p = PatternSpec::parse("chessboard:9x6:0.025", &error);
	EXPECT_TRUE(p) << error;
	return p.value_or(PatternSpec{});
}

inline Calibration sampleCalibration()
{
	Calibration c;
	c.model.imageSize = { 640, 480 };
	for (int i = 0; i < kOpenCv5Count; ++i) {
		c.model.params[i] = 100.0 + i; // a distinct value for each parameter
		c.stddev[i] = 0.5 + i;
	}
	c.rms = 0.25;
	c.viewNames = { "a.png", "b.png" };
	c.perViewRms = { 0.2, 0.3 };
	c.cornersUsed = 108;
	c.outliersDropped = 2 + 54;      // b.png's two corners and all of c.png's
	c.perViewDroppedCorners = { {}, { 3, 17 } };
	c.droppedViews = { "c.png" };
	c.outlierThresholdPx = 1.5;
	c.pattern = board();
	c.summary.iterations = 7;
	c.summary.termination = "CONVERGENCE";
	c.summary.converged = true;
	c.summary.usable = true;
	c.summary.warmStarted = true;
	c.summary.timeMs = 12.5;
	c.summary.initialCost = 4.0;
	c.summary.finalCost = 1.0;
	return c;
}

inline ProjectionUncertainty sampleUncertainty()
{
	ProjectionUncertainty u;
	u.valid = true;
	u.worstPx = 0.3;
	u.meanPx = 0.1;
	u.worstAt = { 10.0, 470.0 };
	u.distance = 0.6;
	u.rotationAligned = true;
	u.gridCols = 16;
	u.gridRows = 12;
	for (int r = 0; r < u.gridRows; ++r)
		for (int c = 0; c < u.gridCols; ++c)
			u.grid.push_back(0.1 + 0.01 * r + 0.001 * c);
	u.grid[5] = std::nan(""); // a ray the lens does not have
	return u;
}

inline Guidance sampleGuidance()
{
	Guidance g;
	g.valid = true;
	g.region = "top-left corner";
	g.target = { 100.0, 80.0 };
	g.tiltAboutXDeg = 40.0;
	g.tiltAboutYDeg = -20.0;
	g.distance = 0.5;
	g.predictedWorstPx = 0.2;
	g.gain = 0.35;
	g.text = "tilt the board";
	g.outline = { { 50.0, 40.0 }, { 150.0, 42.0 }, { 148.0, 120.0 }, { 52.0, 118.0 } };
	return g;
}

// A 9x6 board's corners, 20 px apart, top-left at (x0, y0).
inline std::vector<cv::Point2f> cornersAt(float x0, float y0)
{
	std::vector<cv::Point2f> c;
	for (int q = 0; q < 6; ++q)
		for (int p = 0; p < 9; ++p)
			c.emplace_back(x0 + 20.0f * p, y0 + 20.0f * q);
	return c;
}

inline Coverage sampleCoverage(bool withPose)
{
	Coverage cov(board(), { 640, 480 });
	RtCamBoard pose;
	pose.rvec = { 0.3, 0.0, 0.0 };
	pose.tvec = { 0.0, 0.0, 0.5 };
	cov.add(cornersAt(5, 5), withPose ? &pose : nullptr);
	cov.add(cornersAt(460, 370));
	return cov;
}


// A capturing camera's status with its names, counters and decisions.
inline CameraStatus capturingStatus(const std::string &message)
{
	CameraStatus s;
	s.name = "left";
	s.source = "replay:/data";
	s.pattern = "chessboard:9x6:0.025";
	s.output = "/out/left.yaml";
	s.frames = { 5, 0, 5, 4, 2 };
	s.state = PipelineState::Capturing;
	s.stateMessage = message;
	s.views = 2;
	s.decisions = { { "gain", 2 }, { "no_board", 1 } };
	return s;
}


} // namespace calibd::testing
