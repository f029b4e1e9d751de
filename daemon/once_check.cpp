// `calibd --once --check FILE`: the verdict on a saved calibration, printed
// for a person or as one JSON object, and its exit code.
#include <cstdio>

#include <nlohmann/json.hpp>

#include "calibration_check.h"
#include "once.h"
#include "protocol_payloads.h"

namespace calibd {

namespace {

void printHuman(const OnceRequest &request, const CalibrationCheck &c)
{
	printf("check of %s against %d new views: %s\n", request.checkPath.c_str(), c.views,
	       checkVerdictName(c.verdict));
	printf("  %s\n", c.reason.c_str());
	if (c.rmsUnderSaved >= 0.0)
		printf("  reprojection RMS under the saved calibration %.4f px%s", c.rmsUnderSaved,
		       c.freeFit ? "" : "\n");
	if (c.freeFit)
		printf(", under the views' own %.4f px\n", c.rmsFree);
	if (c.savedRms > 0.0)
		printf("  (the saved calibration's own RMS: %.4f px)\n", c.savedRms);
	for (size_t i = 0; i < c.viewNames.size(); ++i)
		if (c.perViewRms[i] < 0.0)
			printf("  %s: no pose under the saved calibration\n", c.viewNames[i].c_str());
}

} // namespace

int reportCheck(const OnceRequest &request, const std::vector<View> &views)
{
	const Calibration &saved = *request.check;
	std::vector<ViewObservation> obs;
	for (const View &v : views) {
		if (v.imageSize != saved.model.imageSize) {
			fprintf(stderr, "calibd: %s is a calibration of %dx%d images; %s delivers %dx%d\n",
				request.checkPath.c_str(), saved.model.imageSize.width, saved.model.imageSize.height,
				request.pipeline.sourceUri.c_str(), v.imageSize.width, v.imageSize.height);
			return kExitUsage;
		}
		obs.push_back(v.observation());
	}
	if (obs.empty()) {
		fprintf(stderr, "calibd: --check: no view of the board in %s\n", request.pipeline.sourceUri.c_str());
		return kExitCalibration;
	}
	const CalibrationCheck c = checkCalibration(saved, Calibrator(request.pipeline.calibrator),
						    request.pipeline.pattern, obs);
	if (request.json)
		printf("%s\n", protocol::toJson(c, saved.model, request.checkPath).dump(2).c_str());
	else
		printHuman(request, c);
	switch (c.verdict) {
	case CheckVerdict::Holds:
		return kExitOk;
	case CheckVerdict::Moved:
		return kExitMoved;
	case CheckVerdict::Undecided:
		break;
	}
	return kExitCalibration;
}

} // namespace calibd
