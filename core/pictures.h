#pragma once

// The pictures an operator looks at: the live picture (the frame with its
// detection, the gate's decision, the coverage so far and where to put the
// board next) and the report (coverage and uncertainty heat maps, residuals,
// the calibration's figures). Pure functions of the data they are given: the
// pipeline calls them when a picture is asked for, never on the worker's path.
// Each returns, beside the image, where it put things (texts, outline, maps)
// so that tests read the layout instead of the pixels.

#include <string>
#include <vector>

#include <opencv2/core/mat.hpp>
#include <opencv2/core/types.hpp>

#include "assessment.h"
#include "calibration.h"
#include "detection.h"
#include "pattern.h"
#include "rig_calibration.h"
#include "view.h"

namespace calibd {

// One line of text drawn on a picture, and the box it occupies (picture px).
struct PictureText {
	std::string text;
	cv::Rect box;
};

// What the live picture shows. References are borrowed for the call.
struct LiveScene {
	const PatternSpec &pattern;
	const Detection &detection;  // of the frame drawn
	const std::string &decision; // the gate's reason for that frame ("" when unknown)
	const std::vector<View> &kept; // the accepted views (their corners: the coverage)
	const Guidance *guidance = nullptr; // where to put the board next, or none
	bool done = false;           // the stop rule was met
};

struct LivePicture {
	enum class Board { NotFound, Partial, Found };
	cv::Mat image;       // BGR
	double scale = 1.0;  // picture px per frame px
	Board board = Board::NotFound;
	std::vector<PictureText> texts;    // every line drawn, top to bottom
	std::vector<cv::Point2d> outline;  // the guidance's board outline as drawn (picture px), or empty
	int coverageCells = 0;             // coverage cells tinted
};

// The frame (8-bit grey, any size) downscaled to at most `maxWidth` px wide
// (<= 0: full size) with: the detection (found: green corners and the board's
// edge; found in part: yellow; not found: a red banner), the gate's decision in
// words, the accepted corners' coverage (tinted cells, dots) and the guidance
// (the board's outline at the suggested pose, its centre, the sentence).
LivePicture drawLivePicture(const cv::Mat &grey, const LiveScene &scene, int maxWidth);

// The gate's decision for a frame in words, with its name: "refused (moving):
// the board moved, hold it still".
std::string decisionText(const std::string &reason);

// One corner's residual under a calibration: where it was seen and the observed
// minus the projected position, px.
struct CornerResidual {
	cv::Point2f at;
	cv::Point2f residual;
	bool dropped = false; // left out of the fit as an outlier
};

// The residuals of the kept views the calibration used (matched by frame name,
// with the calibration's pose of each), computed by projecting the board.
std::vector<CornerResidual> cornerResiduals(const PatternSpec &pattern, const Calibration &calib,
					    const std::vector<View> &kept);

// What the report shows.
struct ReportScene {
	const std::string &camera;       // the camera's name
	const PatternSpec &pattern;
	cv::Size imageSize;
	const std::vector<View> &kept;
	const Calibration *calibration = nullptr; // the latest, or none yet
	const Assessment *assessment = nullptr;   // of that calibration, or none
	const StopOptions &stop;                  // what `done` needs
	const cv::Mat *frame = nullptr; // a frame of the camera (8-bit grey), dimmed under the residuals, or none
};

struct ReportPicture {
	cv::Mat image; // BGR
	cv::Rect coverageMap;    // the coverage heat map (picture px)
	cv::Rect uncertaintyMap; // the projection-uncertainty heat map
	cv::Rect residualPlot;   // the residual vectors over the image
	cv::Rect summary;        // the figures and progress
	double magnification = 0.0; // of the residual vectors (0: none drawn)
	int arrows = 0;             // residual vectors drawn
	std::vector<PictureText> texts;
};

// One picture for a rig with no browser: coverage and uncertainty heat maps
// with their colour scales and values, the residual vectors magnified over the
// image (the factor stated), progress to done and the calibration's figures.
ReportPicture drawReport(const ReportScene &scene);
// Where drawReport() puts its maps for an image of `imageSize` (no image drawn).
ReportPicture reportLayout(cv::Size imageSize);

// What a rig's report shows (pictures_rig.cpp).
struct RigReportScene {
	const std::string &rig;                  // the rig's name
	const std::vector<std::string> &cameras; // its cameras' names, the reference first
	const PatternSpec &pattern;
	const RigCalibration &calibration;       // the latest joint solve
	const std::vector<std::string> &status;  // the rig's state in words, one line each
};

struct RigReportPicture {
	cv::Mat image;                    // BGR, kRigReportSize
	cv::Rect plot;                    // the rig seen from above
	double pxPerMetre = 0.0;          // of the plot
	std::vector<cv::Point> cameraAt;  // each camera's centre as drawn (picture px)
	double sigmaMagnification = 0.0;  // of the sigma ellipses (0: none drawn)
	int boards = 0;                   // kept boards drawn
	std::vector<PictureText> texts;
};
inline const cv::Size kRigReportSize(1200, 760);

// The rig from above: each camera's centre and viewing direction in the
// reference's x-z plane (x right, z forward, up the picture), the 1-sigma
// ellipse of its position from the translation's covariance (magnified, the
// factor stated), labelled with its baseline, rotation and sigmas; each kept
// instant's board as a segment (its x axis at its centre's height); beside it
// the figures and `status`.
RigReportPicture drawRigReport(const RigReportScene &scene);

} // namespace calibd
