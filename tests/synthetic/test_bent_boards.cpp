// Close-up boards on a wide lens: a board held close fills most of the frame
// and its rows bend strongly. Those views are the most informative a wide lens
// gives; the grid check must keep them (a bend is no corner that jumped to the
// next saddle) and still refuse the corners that do jump.
#include <cmath>
#include <cstdio>

#include <gtest/gtest.h>
#include <opencv2/calib3d.hpp>

#include "calibrator.h"
#include "detector.h"
#include "renderer.h"

using namespace calibd;

namespace {

PatternSpec board()
{
	std::string error;
	return *PatternSpec::parse("chessboard:9x6:0.03", &error);
}

// A GoPro-class wide lens that the 5-coefficient model describes: about 120
// degrees across the 640 px width, strong barrel distortion.
CameraModel wideLens()
{
	return CameraModel::fromOpenCv(cv::Matx33d(300.0, 0, 321.0, 0, 300.5, 239.0, 0, 0, 1),
				       { -0.30, 0.11, 0.0004, -0.0003, -0.018 }, { 640, 480 });
}

struct CloseUps {
	int rendered = 0; // views whose every corner (and margin) is in the image
	int found = 0;
	int openCv = 0;   // found by plain OpenCV (findChessboardCorners, else findChessboardCornersSB)
	int offGrid = 0;  // refused by the grid check
	double worstPx = 0.0; // the found corners' worst error against the truth
	double slowestMs = 0.0;
	std::vector<ViewObservation> views;
	std::vector<std::string> missed;
};

CloseUps renderCloseUps(const CameraModel &lens, int count, uint32_t seed)
{
	RenderOptions ro;
	ro.supersample = 4;
	ro.blurSigma = 0.6;
	ro.noiseSigma = 2.0;
	const Renderer renderer(lens, ro);
	DetectorOptions dopt;
	// Stills, searched as the pipeline searches them; a budget a loaded machine
	// does not run out of (the slowest view's time is printed).
	dopt.timeBudgetMs = 30000.0;
	dopt.exhaustive = true;
	const Detector detector(board(), dopt);
	PoseSetOptions po;
	po.minCoverage = 0.45; // the board's squares over 45-80 % of the image
	po.maxCoverage = 0.80;
	po.marginSquares = 0.5;
	po.minTiltDeg = 5.0;
	po.maxTiltDeg = 35.0;
	CloseUps out;
	const std::vector<RtCamBoard> poses = generatePoses(lens, board(), count, seed, po);
	for (size_t i = 0; i < poses.size(); ++i) {
		const RenderedView v = renderer.render(board(), poses[i], 100 + i);
		if (!v.cornersInside)
			continue;
		++out.rendered;
		const Detection d = detector.detect(v.image);
		out.slowestMs = std::max(out.slowestMs, d.timeMs);
		std::vector<cv::Point2f> theirs;
		const bool opencv = cv::findChessboardCorners(v.image, board().size(), theirs) ||
				    cv::findChessboardCornersSB(v.image, board().size(), theirs);
		out.openCv += opencv;
		out.offGrid += d.failure == Detection::Failure::OffGrid;
		if (!d.found) {
			out.missed.push_back("view " + std::to_string(i) + " (" + detectionFailureName(d.failure) +
					     (opencv ? ", OpenCV finds it)" : ", OpenCV neither)"));
			continue;
		}
		++out.found;
		for (size_t k = 0; k < d.corners.size(); ++k)
			out.worstPx = std::max(out.worstPx, double(cv::norm(d.corners[k] - v.corners[k])));
		out.views.push_back({ "close" + std::to_string(i), d.corners, {} });
	}
	return out;
}

} // namespace

// No close-up board is refused by the grid check, every board plain OpenCV finds
// is kept, every corner kept is true (none jumped to the next saddle), and they
// calibrate the lens to its truth. (Of the 16, one — at the image's edge, tilted,
// its far squares 8 px across — is found by neither; OpenCV's SB finds it only
// with CALIB_CB_EXHAUSTIVE, which also takes 7x5 parts of 9x6 boards.)
TEST(BentBoards, CloseUpsOnAWideLensAreAllKept)
{
	const CameraModel lens = wideLens();
	const CloseUps c = renderCloseUps(lens, 16, 5);
	std::string missed;
	for (const std::string &m : c.missed)
		missed += " " + m;
	printf("close-ups on a wide lens: %d of %d found, plain OpenCV %d (missed:%s), worst corner %.3f px from the "
	       "truth, slowest search %.0f ms\n",
	       c.found, c.rendered, c.openCv, missed.c_str(), c.worstPx, c.slowestMs);
	ASSERT_GE(c.rendered, 10) << "the poses must give close-ups";
	EXPECT_EQ(c.offGrid, 0);
	EXPECT_GE(c.found, c.openCv);
	EXPECT_GE(c.found, c.rendered - 1);
	EXPECT_LT(c.worstPx, 0.25);
	CalibrationError err;
	const auto calib = Calibrator(CalibratorOptions{}).calibrate(board(), lens.imageSize, c.views, &err);
	ASSERT_TRUE(calib) << err.message;
	printf("calibrated on the close-ups: RMS %.4f px, fx %.2f (truth %.2f), %d corners dropped\n", calib->rms,
	       calib->model.fx(), lens.fx(), calib->outliersDropped);
	EXPECT_LT(calib->rms, 0.1);
	EXPECT_LT(std::abs(calib->model.fx() / lens.fx() - 1.0), 2e-3);
}
