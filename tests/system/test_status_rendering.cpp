// calibctl's status in words (daemon/calibctl/render.cpp) over a status
// reply with every field there is.

#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "protocol.h"
#include "protocol_payloads.h"
#include "protocol_samples.h"
#include "render.h"

using namespace calibd::protocol;
using namespace calibd::testing;
using calibd::Assessment;
using calibd::CameraStatus;
using calibd::LastFrame;
using calibd::Calibration;
using calibd::LensKind;

namespace {

// A status reply with every field there is filled in.
nlohmann::json fullStatusReply()
{
	CameraStatus s = capturingStatus("looking");
	s.sourceCounters = std::map<std::string, uint64_t>{ { "dropped", 3 } };
	s.identity = "usb-1.2:046d:0825";
	Calibration c = sampleCalibration();
	c.modelSelection.ran = true;
	c.modelSelection.rule = "leave_one_out";
	c.modelSelection.reason = "fewest parameters within 2 standard errors";
	c.modelSelection.candidates = { { LensKind::OpenCv5, 9, true, 0.21, "" },
					{ LensKind::Fisheye, 8, false, 0.0, "did not converge" } };
	s.calibration = c;
	Assessment a(sampleCoverage(true));
	a.uncertainty = sampleUncertainty();
	a.missing = { "worst uncertainty 0.30 px > 0.10 px" };
	a.warnings = { "reprojection RMS 1.5 px > 1.0 px" };
	a.guidance = sampleGuidance();
	a.maxRelativeFocalSigma = 0.004;
	s.assessment = a;
	s.calibrationError = calibd::CalibrationError{};
	s.calibrationError->message = "too few views";
	s.persistError = "disk full";
	s.lastFrame = LastFrame{ 41, true, "moving" };
	DaemonStatus d;
	d.version = "1.2.3";
	d.configPath = "/etc/calibd/calibd.yaml";
	d.control = { { "accepted", 4 } };
	d.detection = { 2, 4, 1, 1, 100, 310.0 };
	nlohmann::json reply = okReply();
	reply["cameras"] = nlohmann::json::array({ toJson(s) });
	reply["daemon"] = toJson(d);
	// A field a newer daemon may add is shown in words too.
	reply["cameras"][0]["future_field"] = { { "a", 1 }, { "b", { 1, 2 } } };
	return reply;
}

// Every place in `j` as a JSON pointer.
void pointers(const nlohmann::json &j, const nlohmann::json::json_pointer &at,
	      std::vector<nlohmann::json::json_pointer> *out)
{
	out->push_back(at);
	if (j.is_object())
		for (const auto &[k, v] : j.items())
			pointers(v, at / k, out);
	else if (j.is_array())
		for (size_t i = 0; i < j.size(); ++i)
			pointers(j[i], at / i, out);
}

} // namespace

// calibctl status for people: every field of a full status object in words,
// none of it as raw JSON.
TEST(StatusRendering, AFullStatusPrintsNoRawJson)
{
	const nlohmann::json reply = fullStatusReply();
	std::ostringstream out;
	calibd::renderStatus(overTheWire(reply), out);
	const std::string text = out.str();
	if (const char *dir = std::getenv("CALIBD_TEST_ARTEFACTS")) // to be read by people
		std::ofstream(std::string(dir) + "/status.txt") << text;
	for (const char c : { '{', '}', '[', ']', '"' })
		EXPECT_EQ(text.find(c), std::string::npos) << "'" << c << "' in:\n" << text;
	for (const char *words : { "tilt seen: about x", "°", "last frame 41: board found, gate: moving",
				   "next view: top-left corner", "board outline at (50, 40)", "uncertainty (1 sigma): worst",
				   "0.10 0.10", "per-view RMS", "solver: 7 iterations", "model auto (leave_one_out)", "identity",
				   "focal sigma", "warning: reprojection RMS", "missing: worst uncertainty",
				   "control accepted 4", "config /etc/calibd/calibd.yaml", "future_field: a 1; b (1, 2)",
				   "detection median", "persistence: disk full", "last solve:",
				   "detection: 2 thread(s) shared by 4 camera(s) (1 on a thread of its own), 1 busy; "
				   "a frame waited 3.1 ms for a thread on average" })
		EXPECT_NE(text.find(words), std::string::npos) << "no \"" << words << "\" in:\n" << text;
}

// The daemon's detection threads: a shared pool's figures, or a thread per camera.
TEST(StatusRendering, TheDetectionThreadsInWords)
{
	DaemonStatus d;
	d.detection.cameras = 3;
	const nlohmann::json j = toJson(d);
	EXPECT_EQ(j["detection"]["threads"], 0);
	EXPECT_EQ(j["detection"]["cameras"], 3);
	nlohmann::json reply = okReply();
	reply["cameras"] = nlohmann::json::array();
	reply["daemon"] = j;
	std::ostringstream out;
	calibd::renderStatus(overTheWire(reply), out);
	EXPECT_NE(out.str().find("detection: a thread per camera, 3 camera(s)"), std::string::npos) << out.str();

	d.detection = { 2, 3, 0, 0, 0, 0.0 };
	reply["daemon"] = toJson(d);
	std::ostringstream pool;
	calibd::renderStatus(overTheWire(reply), pool);
	EXPECT_NE(pool.str().find("detection: 2 thread(s) shared by 3 camera(s), 0 busy\n"), std::string::npos)
		<< pool.str();
}

// model: auto's rule travels in the JSON and calibctl names it; where no rule
// chose, the JSON and calibctl say why; a model given has no model_selection.
TEST(StatusRendering, ModelSelectionSaysWhichRuleChoseOrWhyNone)
{
	Calibration c = sampleCalibration();
	c.modelSelection.ran = true;
	c.modelSelection.rule = "leave_one_out";
	c.modelSelection.chosen = LensKind::Fisheye;
	c.modelSelection.views = 6;
	c.modelSelection.reason = "fisheye: the lowest held-out RMS (0.520 px)";
	c.modelSelection.candidates = { { LensKind::Fisheye, 8, true, 0.52, "", 6 } };
	nlohmann::json j = toJson(c)["model_selection"];
	EXPECT_EQ(j["rule"], "leave_one_out");
	EXPECT_EQ(j["ran"], true);
	std::ostringstream out;
	calibd::renderCalibration(toJson(c), out);
	EXPECT_NE(out.str().find("model auto (leave_one_out): fisheye: the lowest"), std::string::npos) << out.str();

	c.modelSelection = {};
	c.modelSelection.views = 3;
	c.modelSelection.reason = "no rule chose: leave-one-out needs at least 4 views, has 3";
	j = toJson(c)["model_selection"];
	EXPECT_EQ(j["ran"], false);
	EXPECT_TRUE(j["rule"].is_null());
	EXPECT_EQ(j["reason"], c.modelSelection.reason);
	std::ostringstream none;
	calibd::renderCalibration(toJson(c), none);
	EXPECT_NE(none.str().find("model auto: no rule chose: leave-one-out needs at least 4 views"), std::string::npos)
		<< none.str();
	EXPECT_EQ(none.str().find("held-out RMS"), std::string::npos) << none.str();

	c.modelSelection = {};
	EXPECT_FALSE(toJson(c).contains("model_selection"));
}

// Whatever a daemon sends in any field (null, another type), calibctl prints
// what it can and never throws.
TEST(StatusRendering, AnyFieldOfAnyTypeIsSurvived)
{
	const nlohmann::json reply = fullStatusReply();
	std::vector<nlohmann::json::json_pointer> all;
	pointers(reply, nlohmann::json::json_pointer(), &all);
	const nlohmann::json odd[] = { nullptr, "x", -1.5, true, nlohmann::json::array(), nlohmann::json::object(),
				       { 1, "a" } };
	for (const auto &at : all)
		for (const nlohmann::json &v : odd) {
			nlohmann::json changed = reply;
			changed[at] = v;
			std::ostringstream out;
			EXPECT_NO_THROW(calibd::renderStatus(changed, out)) << at.to_string() << " = " << v.dump();
		}
	EXPECT_GT(all.size(), 300u);
}

// A rig whose camera went away: its status names the camera and why, in JSON
// and in calibctl's words; a rig whose cameras all capture says nothing of it.
TEST(StatusRendering, ARigNamesTheCameraItWaitsFor)
{
	calibd::RigStatus s;
	s.name = "front";
	s.state = calibd::RigStatus::State::Collecting;
	s.instants = 3;
	s.cameras.resize(2);
	s.cameras[0].name = "left";
	s.cameras[0].pipelineState = calibd::PipelineState::Capturing;
	s.cameras[1].name = "right";
	s.cameras[1].pipelineState = calibd::PipelineState::Reconnecting;
	s.cameras[1].pipelineMessage = "device went away (ENODEV); waiting for it to come back";
	s.attention = "right is reconnecting: device went away (ENODEV); waiting for it to come back";
	const nlohmann::json j = toJson(s);
	EXPECT_EQ(j["attention"], s.attention);
	EXPECT_EQ(j["cameras"][0]["camera_state"], "capturing");
	EXPECT_EQ(j["cameras"][1]["camera_state"], "reconnecting");
	EXPECT_EQ(j["cameras"][1]["camera_message"], s.cameras[1].pipelineMessage);
	std::ostringstream out;
	calibd::renderRig(j, out);
	EXPECT_NE(out.str().find("waiting for a camera: right is reconnecting: device went away"), std::string::npos)
		<< out.str();
	EXPECT_NE(out.str().find("right        [reconnecting] offered"), std::string::npos) << out.str();
	EXPECT_EQ(out.str().find("[capturing]"), std::string::npos) << out.str();

	s.attention.clear();
	s.cameras[1].pipelineState = calibd::PipelineState::Capturing;
	const nlohmann::json back = toJson(s);
	EXPECT_TRUE(back["attention"].is_null());
	std::ostringstream again;
	calibd::renderRig(back, again);
	EXPECT_EQ(again.str().find("waiting for a camera"), std::string::npos) << again.str();
	EXPECT_EQ(again.str().find("[reconnecting]"), std::string::npos) << again.str();
}
