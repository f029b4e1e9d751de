#include <cmath>
#include <cstdlib>
#include <fstream>
#include <map>
#include <random>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "protocol.h"
#include "protocol_payloads.h"
#include "protocol_samples.h"
#include "render.h"

using namespace calibd;
using namespace calibd::protocol;
using namespace calibd::testing;

namespace {

nlohmann::json refused(const std::string &line)
{
	Request req;
	nlohmann::json reply;
	EXPECT_FALSE(parseRequest(line, &req, &reply)) << line;
	EXPECT_EQ(reply.value("v", 0), 1);
	EXPECT_EQ(reply.value("ok", true), false);
	return reply;
}

std::string codeOf(const nlohmann::json &reply)
{
	return reply.contains("error") ? reply["error"].value("code", "") : "";
}

} // namespace

TEST(Protocol, ParsesAValidRequest)
{
	Request req;
	nlohmann::json reply;
	ASSERT_TRUE(parseRequest(R"({"v":1,"cmd":"discard","camera":"left","id":"a7","view":3})", &req, &reply));
	EXPECT_EQ(req.cmd, "discard");
	EXPECT_EQ(req.camera, "left");
	EXPECT_EQ(req.id, "a7");
	EXPECT_EQ(req.body["view"], 3);
	ASSERT_TRUE(parseRequest(R"({"v":1,"cmd":"status"})", &req, &reply));
	EXPECT_TRUE(req.camera.empty());
	EXPECT_TRUE(req.id.is_null());
}

TEST(Protocol, RefusesWithTheRightCode)
{
	EXPECT_EQ(codeOf(refused("not json")), code::kBadJson);
	EXPECT_EQ(codeOf(refused("[1,2]")), code::kBadJson);
	EXPECT_EQ(codeOf(refused(R"({"cmd":"status"})")), code::kBadVersion);
	EXPECT_EQ(codeOf(refused(R"({"v":2,"cmd":"status"})")), code::kBadVersion);
	EXPECT_EQ(codeOf(refused(R"({"v":1})")), code::kBadRequest);
	EXPECT_EQ(codeOf(refused(R"({"v":1,"cmd":5})")), code::kBadRequest);
	EXPECT_EQ(codeOf(refused(R"({"v":1,"cmd":"explode"})")), code::kUnknownCommand);
	EXPECT_EQ(codeOf(refused(R"({"v":1,"cmd":"status","camera":7})")), code::kBadRequest);
	EXPECT_EQ(codeOf(refused(R"({"v":1,"cmd":"status","id":{"x":1}})")), code::kBadRequest);
	// The id is echoed even when the request is refused, once it could be read.
	EXPECT_EQ(refused(R"({"v":1,"cmd":"explode","id":42})")["id"], 42);
}

TEST(Protocol, EncodedLinesAreOneLineAndSurviveBadUtf8)
{
	nlohmann::json j = okReply(3);
	j["text"] = std::string("a\nb\xff\xfe");
	const std::string line = encodeLine(j);
	EXPECT_EQ(line.find('\n'), line.size() - 1);
	auto back = nlohmann::json::parse(line);
	EXPECT_EQ(back["v"], 1);
	EXPECT_EQ(back["id"], 3);
}

TEST(Protocol, LineReaderSplitsAndLimits)
{
	LineReader r(16);
	std::string line;
	r.append("{\"a\":1}\n{\"b\"");
	ASSERT_EQ(r.next(&line), LineReader::Result::Line);
	EXPECT_EQ(line, "{\"a\":1}");
	EXPECT_EQ(r.next(&line), LineReader::Result::NeedMore);
	r.append(":2}\r\n");
	ASSERT_EQ(r.next(&line), LineReader::Result::Line);
	EXPECT_EQ(line, "{\"b\":2}");
	r.append(std::string(17, 'x'));
	EXPECT_EQ(r.next(&line), LineReader::Result::TooLong);

	LineReader r2(16);
	r2.append(std::string(20, 'y') + "\n");
	EXPECT_EQ(r2.next(&line), LineReader::Result::TooLong);
}

TEST(Protocol, Base64RoundTrip)
{
	std::mt19937 rng(1);
	for (size_t n = 0; n < 70; ++n) {
		std::vector<uint8_t> data(n);
		for (auto &b : data)
			b = uint8_t(rng());
		const std::string enc = base64Encode(data.data(), data.size());
		EXPECT_EQ(enc.size() % 4, 0u);
		auto dec = base64Decode(enc);
		ASSERT_TRUE(dec) << n;
		EXPECT_EQ(*dec, data);
	}
	EXPECT_FALSE(base64Decode("abc"));
	EXPECT_FALSE(base64Decode("ab=c"));
	EXPECT_FALSE(base64Decode("a*cd"));
}

TEST(Protocol, EveryCommandIsKnown)
{
	for (const CommandSpec &c : kCommands) {
		Request req;
		nlohmann::json reply;
		const std::string line = encodeLine(makeRequest(c.command, "x"));
		ASSERT_TRUE(parseRequest(line.substr(0, line.size() - 1), &req, &reply)) << c.name;
		EXPECT_EQ(req.command, c.command) << c.name;
		EXPECT_EQ(req.cmd, c.name);
		EXPECT_EQ(req.camera, "x");
	}
}

TEST(Protocol, TheCommandTableIsComplete)
{
	// The wire names are the protocol: a renamed command is a new command.
	const std::vector<std::string> names = { "status", "start",   "stop",     "capture", "calibrate", "save", "reset",
						 "views",  "discard", "snapshot", "watch",   "report",    "web",  "rig",
						 "check" };
	ASSERT_EQ(kCommands.size(), names.size());
	for (size_t i = 0; i < names.size(); ++i) {
		const CommandSpec *c = findCommand(names[i]);
		ASSERT_NE(c, nullptr) << names[i];
		EXPECT_EQ(&commandSpec(c->command), c);
		EXPECT_EQ(c->name, names[i]);
		EXPECT_GT(std::string(c->help).size(), 5u) << names[i];
		// Only status, watch and web serve every camera at once; rig names a rig, not a camera.
		EXPECT_EQ(c->needsCamera,
			  names[i] != "status" && names[i] != "watch" && names[i] != "web" && names[i] != "rig")
			<< names[i];
	}
	EXPECT_EQ(findCommand("Status"), nullptr);
	EXPECT_EQ(findCommand(""), nullptr);
	EXPECT_FALSE(isKnownCommand("explode"));
	// The unknown-command error lists what is known.
	const auto reply = refused(R"({"v":1,"cmd":"explode"})");
	const std::string message = reply["error"].value("message", "");
	for (const std::string &n : names)
		EXPECT_NE(message.find(n), std::string::npos) << n;
}

/* -------------------------------------------------------------------------- */
/* Payloads: every field, by name and by value                                 */

namespace {

using calibd::Assessment;
using calibd::RtCamBoard;
using calibd::Calibration;
using calibd::CameraModel;
using calibd::LensKind;
using calibd::Coverage;
using calibd::CrossValidation;
using calibd::Guidance;
using calibd::PatternSpec;
using calibd::ProjectionUncertainty;
using calibd::View;

std::set<std::string> keysOf(const nlohmann::json &j)
{
	std::set<std::string> k;
	for (const auto &[key, value] : j.items())
		k.insert(key);
	return k;
}


} // namespace

TEST(ProtocolPayloads, Calibration)
{
	const Calibration c = sampleCalibration();
	const auto j = overTheWire(toJson(c));
	EXPECT_EQ(keysOf(j), (std::set<std::string>{ "camera_matrix", "model", "distortion_model", "distortion",
						     "distortion_names", "rms", "image_width", "image_height",
						     "stddev", "per_view_rms", "views", "corners_used",
						     "outliers_dropped", "outlier_threshold_px", "dropped_views",
						     "unposed_views", "pattern", "solver" }));
	EXPECT_EQ(j["model"], "opencv5");
	EXPECT_EQ(j["distortion_model"], "plumb_bob");
	EXPECT_EQ(j["distortion_names"], nlohmann::json({ "k1", "k2", "p1", "p2", "k3" }));
	const auto &p = c.model.params;
	EXPECT_EQ(j["camera_matrix"], (nlohmann::json{ { p[CameraModel::Fx], p[CameraModel::Skew], p[CameraModel::Cx] },
						       { 0.0, p[CameraModel::Fy], p[CameraModel::Cy] },
						       { 0.0, 0.0, 1.0 } }));
	EXPECT_EQ(j["distortion"], (nlohmann::json{ p[CameraModel::K1], p[CameraModel::K2], p[CameraModel::P1],
						    p[CameraModel::P2], p[CameraModel::K3] }));
	EXPECT_EQ(j["rms"], 0.25);
	EXPECT_EQ(j["image_width"], 640);
	EXPECT_EQ(j["image_height"], 480);
	const std::map<std::string, int> sd = { { "fx", CameraModel::Fx }, { "fy", CameraModel::Fy },
						{ "cx", CameraModel::Cx }, { "cy", CameraModel::Cy },
						{ "skew", CameraModel::Skew }, { "k1", CameraModel::K1 },
						{ "k2", CameraModel::K2 }, { "p1", CameraModel::P1 },
						{ "p2", CameraModel::P2 }, { "k3", CameraModel::K3 } };
	EXPECT_EQ(j["stddev"].size(), sd.size());
	for (const auto &[name, index] : sd)
		EXPECT_EQ(j["stddev"][name], c.stddev[index]) << name;
	EXPECT_EQ(j["per_view_rms"], nlohmann::json::parse(R"([{"view":"a.png","rms":0.2},{"view":"b.png","rms":0.3}])"));
	EXPECT_EQ(j["views"], nlohmann::json({ "a.png", "b.png" }));
	EXPECT_EQ(j["corners_used"], 108);
	EXPECT_EQ(j["outliers_dropped"], 56);
	EXPECT_EQ(j["outlier_threshold_px"], 1.5);
	EXPECT_EQ(j["dropped_views"], nlohmann::json({ "c.png" }));
	EXPECT_EQ(j["pattern"], "chessboard:9x6:0.025");
	EXPECT_EQ(j["solver"], nlohmann::json::parse(R"({"iterations":7,"termination":"CONVERGENCE","converged":true,
		"usable":true,"warm_start":true,"time_ms":12.5,"initial_cost":4.0,"final_cost":1.0})"));

	Calibration bad = c;
	bad.rms = std::nan("");
	bad.stddev[CameraModel::K3] = INFINITY;
	const auto b = overTheWire(toJson(bad));
	EXPECT_TRUE(b["rms"].is_null());
	EXPECT_TRUE(b["stddev"]["k3"].is_null());
}

TEST(ProtocolPayloads, Uncertainty)
{
	EXPECT_EQ(toJson(ProjectionUncertainty{}), nlohmann::json({ { "valid", false } }));
	const ProjectionUncertainty u = sampleUncertainty();
	auto j = overTheWire(toJson(u));
	const nlohmann::json values = j["values"];
	j.erase("values");
	EXPECT_EQ(j, nlohmann::json::parse(R"({"valid":true,"worst_px":0.3,"mean_px":0.1,"worst_at":[10.0,470.0],
		"distance_m":0.6,"grid":[16,12],"rotation_aligned":true})"));
	// values: `rows` arrays of `cols` numbers, row-major as the grid, px.
	ASSERT_TRUE(values.is_array());
	ASSERT_EQ(values.size(), size_t(j["grid"][1]));
	for (size_t r = 0; r < values.size(); ++r) {
		ASSERT_EQ(values[r].size(), size_t(j["grid"][0])) << "row " << r;
		for (size_t c = 0; c < values[r].size(); ++c) {
			const double v = u.grid[r * u.gridCols + c];
			if (std::isfinite(v))
				EXPECT_NEAR(values[r][c].get<double>(), v, 1e-4) << r << "," << c;
			else
				EXPECT_TRUE(values[r][c].is_null()) << r << "," << c;
		}
	}
	// A grid whose size does not match its values is left out, not sent wrong.
	ProjectionUncertainty bad = u;
	bad.grid.pop_back();
	EXPECT_FALSE(toJson(bad).contains("values"));
}

TEST(ProtocolPayloads, Coverage)
{
	const Coverage cov = sampleCoverage(false);
	const auto j = overTheWire(toJson(cov));
	EXPECT_EQ(keysOf(j), (std::set<std::string>{ "views", "grid", "occupied", "corners_covered", "missing_corners",
						     "progress", "tilt_deg" }));
	EXPECT_EQ(j["views"], 2);
	EXPECT_EQ(j["grid"]["cols"], cov.options().gridCols);
	EXPECT_EQ(j["grid"]["rows"], cov.options().gridRows);
	EXPECT_EQ(j["grid"]["counts"], nlohmann::json(cov.cells()));
	EXPECT_EQ(j["occupied"], cov.occupiedCells());
	EXPECT_EQ(j["corners_covered"], false);
	EXPECT_EQ(j["missing_corners"], nlohmann::json(cov.missingImageCorners()));
	EXPECT_EQ(j["missing_corners"].size(), 2u); // top-right and bottom-left
	const auto bars = cov.progress();
	EXPECT_EQ(j["progress"], (nlohmann::json{ { "x", bars[0] }, { "y", bars[1] }, { "size", bars[2] },
						  { "skew", bars[3] } }));
	EXPECT_TRUE(j["tilt_deg"].is_null());

	const auto posed = toJson(sampleCoverage(true));
	ASSERT_TRUE(posed["tilt_deg"].is_object());
	EXPECT_EQ(keysOf(posed["tilt_deg"]), (std::set<std::string>{ "about_x", "about_y" }));
	EXPECT_EQ(posed["tilt_deg"]["about_x"].size(), 2u);
}

TEST(ProtocolPayloads, Guidance)
{
	EXPECT_TRUE(toJson(Guidance{}).is_null());
	const auto j = overTheWire(toJson(sampleGuidance()));
	EXPECT_EQ(j, nlohmann::json::parse(R"({"region":"top-left corner","target_px":[100.0,80.0],
		"tilt_deg":{"about_x":40.0,"about_y":-20.0},"distance_m":0.5,"predicted_worst_px":0.2,"gain":0.35,
		"text":"tilt the board","outline_px":[[50.0,40.0],[150.0,42.0],[148.0,120.0],[52.0,118.0]]})"));
	// No outline could be computed: none is sent.
	Guidance g = sampleGuidance();
	g.outline.clear();
	EXPECT_FALSE(toJson(g).contains("outline_px"));
}

// The outline a real guidance carries: the board's four outer corners at the
// suggested pose, finite, around the target.
TEST(ProtocolPayloads, GuidanceOutlineOfARealCalibration)
{
	const PatternSpec pattern = board();
	Calibration c = sampleCalibration();
	c.model = CameraModel::fromOpenCv(cv::Matx33d(500, 0, 319.5, 0, 500, 239.5, 0, 0, 1), { 0, 0, 0, 0, 0 },
					  { 640, 480 });
	const auto views = calibd::hypotheticalViews(pattern, c.model, 0.5, 40.0);
	ASSERT_FALSE(views.empty());
	Guidance g = sampleGuidance();
	g.target = views[0].target;
	g.pose = views[0].pose;
	g.outline = calibd::boardOutline(pattern, c.model, g.pose);
	const auto j = overTheWire(toJson(g));
	ASSERT_TRUE(j.contains("outline_px"));
	ASSERT_EQ(j["outline_px"].size(), 4u);
	double sx = 0, sy = 0;
	for (const auto &p : j["outline_px"]) {
		ASSERT_EQ(p.size(), 2u);
		ASSERT_TRUE(p[0].is_number() && p[1].is_number()) << p.dump();
		EXPECT_TRUE(std::isfinite(p[0].get<double>()) && std::isfinite(p[1].get<double>()));
		sx += p[0].get<double>() / 4;
		sy += p[1].get<double>() / 4;
	}
	EXPECT_NEAR(sx, g.target.x, 5.0);
	EXPECT_NEAR(sy, g.target.y, 5.0);
}

TEST(ProtocolPayloads, Assessment)
{
	Assessment a(sampleCoverage(false));
	a.missing = { "no corners in the top-right corner" };
	a.warnings = { "reprojection RMS 1.5 px > 1.0 px" };
	a.views = 2;
	a.maxRelativeFocalSigma = 0.004;
	a.uncertainty = sampleUncertainty();
	a.guidance = sampleGuidance();
	const auto j = overTheWire(toJson(a));
	EXPECT_EQ(keysOf(j), (std::set<std::string>{ "done", "stop_reason", "missing", "warnings", "views",
						     "focal_rel_sigma", "uncertainty", "coverage", "guidance" }));
	EXPECT_EQ(j["done"], false);
	EXPECT_TRUE(j["stop_reason"].is_null());
	EXPECT_EQ(j["missing"], nlohmann::json(a.missing));
	EXPECT_EQ(j["warnings"], nlohmann::json(a.warnings));
	EXPECT_EQ(j["views"], 2);
	EXPECT_EQ(j["focal_rel_sigma"], 0.004);
	EXPECT_EQ(j["uncertainty"], toJson(a.uncertainty));
	EXPECT_EQ(j["coverage"], toJson(a.coverage));
	EXPECT_EQ(j["guidance"], toJson(a.guidance));

	a.done = true;
	a.stopReason = "uncertainty";
	EXPECT_EQ(toJson(a)["stop_reason"], "uncertainty");
	EXPECT_EQ(toJson(a)["done"], true);
}

TEST(ProtocolPayloads, CrossValidation)
{
	CrossValidation cv;
	cv.error = "too few views";
	EXPECT_EQ(toJson(cv), nlohmann::json({ { "valid", false }, { "error", "too few views" } }));
	cv.valid = true;
	cv.evenViews = 5;
	cv.oddViews = 4;
	cv.meanDiffPx = 0.1;
	cv.worstDiffPx = 0.4;
	cv.worstAt = { 1.0, 2.0 };
	cv.rmsEvenUnderOdd = 0.31;
	cv.rmsOddUnderEven = 0.32;
	cv.rmsEven = 0.21;
	cv.rmsOdd = 0.22;
	EXPECT_EQ(overTheWire(toJson(cv)), nlohmann::json::parse(R"({"valid":true,"views":{"even":5,"odd":4},
		"model_diff_px":{"mean":0.1,"worst":0.4,"worst_at":[1.0,2.0]},"predicted_diff_px":null,
		"held_out_rms_px":{"even_under_odd":0.31,"odd_under_even":0.32},"fit_rms_px":{"even":0.21,"odd":0.22}})"));
	cv.predicted = true;
	cv.predictedMeanDiffPx = 0.12;
	cv.predictedWorstDiffPx = 0.5;
	EXPECT_EQ(overTheWire(toJson(cv))["predicted_diff_px"], nlohmann::json::parse(R"({"mean":0.12,"worst":0.5})"));
}

TEST(ProtocolPayloads, Views)
{
	View v;
	v.id = 7;
	v.frameName = "b.png";
	v.sequence = 42;
	v.acceptedUnixMs = 1700000000000;
	v.imageSize = { 640, 480 };
	v.corners = { { 1.5f, 2.5f }, { 3.0f, 4.0f } };
	v.reason = "gain";
	v.gain = 0.5;
	v.heldOut = true;
	v.frames = 3;
	const auto plain = overTheWire(toJson(v, nullptr, false));
	EXPECT_EQ(plain, nlohmann::json::parse(R"({"id":7,"frame":"b.png","sequence":42,"reason":"gain","gain":0.5,
		"held_out":true,"frames":3,"accepted_unix_ms":1700000000000,"image_size":[640,480],"corners":2,
		"partial":false})"));
	// A partial view (some of a ChArUco board's corners) says so, and lists its corner ids with its points.
	View part = v;
	part.ids = { 4, 9 };
	EXPECT_EQ(overTheWire(toJson(part, nullptr, false))["partial"], true);
	EXPECT_EQ(overTheWire(toJson(part, nullptr, true))["corner_ids"], nlohmann::json::parse("[4,9]"));
	EXPECT_FALSE(overTheWire(toJson(v, nullptr, true)).contains("corner_ids"));

	const Calibration c = sampleCalibration();
	const auto full = overTheWire(toJson(v, &c, true));
	EXPECT_EQ(full["rms"], 0.3); // b.png's in the calibration
	EXPECT_EQ(full["corners_dropped"], 2);
	EXPECT_FALSE(full.contains("dropped"));
	EXPECT_EQ(full["points"], nlohmann::json::parse("[[1.5,2.5],[3.0,4.0]]"));
	EXPECT_EQ(keysOf(full).size(), keysOf(plain).size() + 3);
	View first = v;
	first.frameName = "a.png";
	EXPECT_EQ(overTheWire(toJson(first, &c, false))["corners_dropped"], 0);
	View whole = v;
	whole.frameName = "c.png";
	const auto droppedWhole = overTheWire(toJson(whole, &c, false));
	EXPECT_EQ(droppedWhole["dropped"], true);
	EXPECT_FALSE(droppedWhole.contains("rms"));
	EXPECT_FALSE(droppedWhole.contains("corners_dropped"));

	View other = v;
	other.frameName = "unused.png";
	other.gain = std::nan("");
	const auto list = viewList({ v, other }, &c, false);
	ASSERT_EQ(list.size(), 2u);
	EXPECT_EQ(list[0], toJson(v, &c, false));
	EXPECT_FALSE(list[1].contains("rms")); // not in the calibration
	EXPECT_FALSE(list[1].contains("corners_dropped"));
	EXPECT_FALSE(list[1].contains("dropped"));
	EXPECT_TRUE(list[1]["gain"].is_null());
}

TEST(ProtocolPayloads, EventNamesAreTheWireNames)
{
	EXPECT_STREQ(event::kState, "state");
	EXPECT_STREQ(event::kSource, "source");
	EXPECT_STREQ(event::kViewAccepted, "view_accepted");
	EXPECT_STREQ(event::kViewAveraged, "view_averaged");
	EXPECT_STREQ(event::kFrames, "frames");
	EXPECT_STREQ(event::kCalibration, "calibration");
	EXPECT_STREQ(event::kAssessment, "assessment");
	EXPECT_STREQ(event::kGuidance, "guidance");
	EXPECT_STREQ(event::kSaved, "saved");
	EXPECT_STREQ(event::kWarning, "warning");
}

TEST(ProtocolPayloads, Events)
{
	auto check = [](const nlohmann::json &e, const char *name, const std::set<std::string> &fields) {
		std::string error;
		EXPECT_TRUE(validMessage(e, &error)) << error;
		EXPECT_EQ(e.value("event", ""), name);
		EXPECT_EQ(e.value("camera", ""), "left");
		std::set<std::string> expected = fields;
		expected.insert({ "v", "event", "camera" });
		EXPECT_EQ(keysOf(overTheWire(e)), expected) << name;
	};
	auto wire = [](const PipelineEvent &e) { return toJson(e, "left"); };
	const auto state = wire(events::StateChanged{ PipelineState::Capturing, "opened" });
	check(state, event::kState, { "state", "message" });
	EXPECT_EQ(state["state"], "capturing");
	EXPECT_EQ(state["message"], "opened");

	const auto source = wire(events::SourceTrouble{ events::SourceTrouble::Kind::Stall, "no frame for 2 s" });
	check(source, event::kSource, { "kind", "message" });
	EXPECT_EQ(source["kind"], "stall");
	EXPECT_EQ(wire(events::SourceTrouble{ events::SourceTrouble::Kind::Error, "gone" })["kind"], "error");

	const auto accepted = wire(events::ViewAccepted{ 9, "c.png", "coverage", 0.75, 4 });
	check(accepted, event::kViewAccepted, { "id", "frame", "reason", "gain", "views" });
	EXPECT_EQ(accepted, nlohmann::json::parse(R"({"v":1,"event":"view_accepted","camera":"left","id":9,
		"frame":"c.png","reason":"coverage","gain":0.75,"views":4})"));

	const auto averaged = wire(events::ViewAveraged{ 9, 6 });
	check(averaged, event::kViewAveraged, { "id", "frames" });
	EXPECT_EQ(averaged["id"], 9);
	EXPECT_EQ(averaged["frames"], 6);

	const auto frames = wire(events::FramesCounted{ { 10, 1, 9, 8, 3 } });
	check(frames, event::kFrames, { "frames" });
	EXPECT_EQ(frames["frames"], nlohmann::json::parse(R"({"delivered":10,"skipped":1,"processed":9,"detected":8,
		"kept":3})"));

	const auto c = std::make_shared<const Calibration>(sampleCalibration());
	const auto calib = wire(events::Calibrated{ c });
	check(calib, event::kCalibration, { "views", "rms", "fx", "fy", "cx", "cy", "usable", "solve_ms" });
	EXPECT_EQ(calib["views"], 2);
	EXPECT_EQ(calib["rms"], 0.25);
	EXPECT_EQ(calib["fx"], c->model.fx());
	EXPECT_EQ(calib["fy"], c->model.fy());
	EXPECT_EQ(calib["cx"], c->model.cx());
	EXPECT_EQ(calib["cy"], c->model.cy());
	EXPECT_EQ(calib["usable"], true);
	EXPECT_EQ(calib["solve_ms"], 12.5);

	auto a = std::make_shared<Assessment>(sampleCoverage(false));
	a->guidance = sampleGuidance();
	const auto assessed = wire(events::Assessed{ a });
	check(assessed, event::kAssessment, { "assessment" });
	EXPECT_EQ(assessed["assessment"], toJson(*a));

	const auto guided = wire(events::GuidanceChanged{ a->guidance });
	check(guided, event::kGuidance, { "guidance" });
	EXPECT_EQ(guided["guidance"]["text"], "tilt the board");

	const auto saved = wire(events::Saved{ "/var/lib/calibd/left.yaml" });
	check(saved, event::kSaved, { "path" });
	EXPECT_EQ(saved["path"], "/var/lib/calibd/left.yaml");

	const auto warned = wire(events::Warning{ "view 3 not written: disk full" });
	check(warned, event::kWarning, { "message" });
	EXPECT_EQ(warned["message"], "view 3 not written: disk full");
}

TEST(ProtocolPayloads, CameraStatus)
{
	CameraStatus s = capturingStatus("");
	s.detectMedianMs = 4.5;
	s.solveMedianMs = 30.0;
	s.solveLastMs = 31.0;
	const std::set<std::string> always = { "name",	     "source",	 "pattern",   "output",	     "frames",
					       "source_counters", "state",	 "state_message", "views",   "identity", "from_disk",
					       "decisions",	     "timing_ms", "calibration", "done",	     "assessment",
					       "last_frame" };
	const auto bare = overTheWire(toJson(s));
	EXPECT_EQ(keysOf(bare), always);
	EXPECT_EQ(bare["name"], "left");
	EXPECT_EQ(bare["source"], "replay:/data");
	EXPECT_EQ(bare["output"], "/out/left.yaml");
	EXPECT_EQ(bare["frames"], toJson(s.frames));
	EXPECT_TRUE(bare["source_counters"].is_null());
	EXPECT_TRUE(bare["identity"].is_null());
	EXPECT_EQ(bare["from_disk"], false);
	s.fromDisk = true;
	EXPECT_EQ(overTheWire(toJson(s))["from_disk"], true);
	EXPECT_TRUE(bare["calibration"].is_null());
	EXPECT_TRUE(bare["assessment"].is_null());
	EXPECT_TRUE(bare["last_frame"].is_null()); // no frame yet
	EXPECT_EQ(bare["decisions"], nlohmann::json::parse(R"({"gain":2,"no_board":1})"));
	EXPECT_EQ(bare["timing_ms"], nlohmann::json::parse(R"({"detect_median":4.5,"solve_median":30.0,"solve_last":31.0})"));

	s.sourceCounters = std::map<std::string, uint64_t>{ { "dropped", 3 } };
	s.identity = "usb-1.2:046d:0825";
	s.calibration = sampleCalibration();
	Assessment a(sampleCoverage(true));
	a.uncertainty = sampleUncertainty();
	a.missing = { "more views" };
	a.guidance = sampleGuidance();
	s.assessment = a;
	s.calibrationError = calibd::CalibrationError{};
	s.calibrationError->message = "too few views";
	s.persistError = "disk full";
	s.lastFrame = LastFrame{ 41, true, "moving" };
	const auto full = overTheWire(toJson(s));
	std::set<std::string> more = always;
	more.insert({ "coverage", "uncertainty", "missing", "guidance", "calibration_error", "persist_error" });
	EXPECT_EQ(keysOf(full), more);
	EXPECT_EQ(full["source_counters"]["dropped"], 3);
	EXPECT_EQ(full["identity"], "usb-1.2:046d:0825");
	EXPECT_EQ(full["calibration"], toJson(*s.calibration));
	EXPECT_EQ(full["assessment"], toJson(a));
	EXPECT_EQ(full["uncertainty"], toJson(a.uncertainty));
	EXPECT_EQ(full["missing"], nlohmann::json({ "more views" }));
	EXPECT_EQ(full["guidance"], "tilt the board");
	EXPECT_EQ(keysOf(full["coverage"]), (std::set<std::string>{ "x", "y", "size", "skew", "regions", "tilt_deg" }));
	ASSERT_EQ(full["coverage"]["regions"].size(), size_t(a.coverage.options().gridRows));
	EXPECT_EQ(full["coverage"]["regions"][0].size(), size_t(a.coverage.options().gridCols));
	// 16 corners in the top-left cell fill it; none are in the top-right one.
	EXPECT_EQ(full["coverage"]["regions"][0][0], 1.0);
	EXPECT_EQ(full["coverage"]["regions"][0][a.coverage.options().gridCols - 1], 0.0);
	EXPECT_EQ(full["calibration_error"]["message"], "too few views");
	EXPECT_TRUE(full["calibration_error"]["code"].is_string());
	EXPECT_EQ(full["persist_error"], "disk full");
	EXPECT_EQ(full["last_frame"], nlohmann::json::parse(R"({"sequence":41,"found":true,"decision":"moving"})"));
	// The assessment carries the uncertainty's values and the guidance's outline.
	EXPECT_EQ(full["assessment"]["uncertainty"]["values"].size(), 12u);
	EXPECT_EQ(full["assessment"]["guidance"]["outline_px"].size(), 4u);

	// Done: no guidance sentence for the operator.
	s.assessment->done = true;
	EXPECT_FALSE(toJson(s).contains("guidance"));
}

TEST(ProtocolPayloads, DaemonStatusAndCalibrateReply)
{
	DaemonStatus d;
	d.version = "1.2.3";
	d.pid = 99;
	d.uptimeSec = 5;
	d.configPath = "/etc/calibd/calibd.yaml";
	d.clients = 2;
	d.watchers = 1;
	d.control = { { "accepted", 4 } };
	d.detection = { 2, 4, 1, 2, 10, 12.5 };
	EXPECT_EQ(overTheWire(toJson(d)), nlohmann::json::parse(R"({"version":"1.2.3","pid":99,"uptime_s":5,
		"config":"/etc/calibd/calibd.yaml","clients":2,"watchers":1,"control":{"accepted":4},
		"detection":{"threads":2,"cameras":4,"dedicated":1,"busy":2,"steps":10,"wait_ms_total":12.5}})"));

	const Calibration c = sampleCalibration();
	calibd::CalibrationError none;
	const auto ok = overTheWire(calibrateReply(c, none, 12));
	EXPECT_EQ(ok["ok"], true);
	EXPECT_EQ(ok["id"], 12);
	EXPECT_EQ(ok["calibration"], toJson(c));

	calibd::CalibrationError err;
	err.code = calibd::CalibrationError::Code::TooFewViews;
	err.message = "2 views, 3 needed";
	const auto refusedReply = overTheWire(calibrateReply(std::nullopt, err));
	EXPECT_EQ(codeOf(refusedReply), code::kNotReady);
	EXPECT_EQ(refusedReply["error"]["message"], "2 views, 3 needed");
	EXPECT_EQ(refusedReply["error"]["reason"], calibd::calibrationErrorCodeName(err.code));
	EXPECT_FALSE(refusedReply.contains("id"));
	err.message.clear();
	EXPECT_EQ(calibrateReply(std::nullopt, err)["error"]["message"], "no calibration could be made");
}

// A fisheye result on the wire: the model, its four coefficients by name with
// their standard deviations; calibctl shows them with ± sigma.
TEST(ProtocolPayloads, FisheyeCalibrationNamesItsModel)
{
	Calibration c = sampleCalibration();
	c.model.kind = LensKind::Fisheye;
	for (int i = CameraModel::kDistortion; i < CameraModel::kIntrinsicCount; ++i)
		c.model.params[i] = c.stddev[i] = 0.0;
	const double k[4] = { 0.039, 0.041, -0.033, 0.0087 };
	for (int i = 0; i < 4; ++i) {
		c.model.params[CameraModel::kDistortion + i] = k[i];
		c.stddev[CameraModel::kDistortion + i] = 0.001 * (i + 1);
	}
	const auto j = overTheWire(toJson(c));
	EXPECT_EQ(j["model"], "fisheye");
	EXPECT_EQ(j["distortion_model"], "equidistant");
	EXPECT_EQ(j["distortion"], nlohmann::json({ k[0], k[1], k[2], k[3] }));
	EXPECT_EQ(j["distortion_names"], nlohmann::json({ "k1", "k2", "k3", "k4" }));
	std::set<std::string> names;
	for (const auto &[name, v] : j["stddev"].items())
		names.insert(name);
	EXPECT_EQ(names, (std::set<std::string>{ "fx", "fy", "cx", "cy", "skew", "k1", "k2", "k3", "k4" }));
	EXPECT_EQ(j["stddev"]["k3"], 0.003);

	std::ostringstream out;
	calibd::renderCalibration(j, out);
	const std::string text = out.str();
	EXPECT_NE(text.find("model fisheye (equidistant)"), std::string::npos) << text;
	EXPECT_NE(text.find("k3 -0.03300 ± 0.00300"), std::string::npos) << text;
	EXPECT_NE(text.find("k4 0.00870 ± 0.00400"), std::string::npos) << text;
	EXPECT_EQ(text.find("p1"), std::string::npos) << text;
}


// A live rig's status over the wire: the target (which camera it is for, the
// place, the tilt, the board's pose, the sigmas) and, per camera, its image
// size, the target's outline and the kept boards come back as they were typed;
// without a target it is null and no camera carries an outline.
TEST(ProtocolPayloads, RigStatusCarriesTheTargetAndTheOverlap)
{
	RigStatus s;
	s.name = "front";
	s.state = RigStatus::State::Collecting;
	s.instants = 2;
	s.rms = 0.1;
	s.guidance = "hold the board where left and right both see it";
	s.cameras.resize(2);
	s.cameras[0].name = "left";
	s.cameras[1].name = "right";
	for (RigCameraStatus &c : s.cameras) {
		c.posed = true;
		c.imageSize = { 640, 480 };
		c.keptOutlines = { { { 10, 20 }, { 200, 22 }, { 198, 150 } }, { { 300, 300 }, { 400, 300 }, { 400, 400 }, { 300, 400 } } };
	}
	s.cameras[0].targetOutline = { { 400, 50 }, { 600, 52 }, { 598, 180 }, { 402, 178 } };
	s.cameras[1].targetOutline = { { 330, 50 }, { 530, 52 }, { 528, 180 }, { 332, 178 } };
	s.target.valid = true;
	s.target.camera = 1;
	s.target.region = "top-right corner";
	s.target.tiltAboutYDeg = -40.0;
	s.target.distanceM = 0.6;
	s.target.rtRefBoard = { { 0, 0, 0 }, { 0.1, -0.12, 0.6 } };
	s.target.sigmaPx = 0.4;
	s.target.predictedSigmaPx = 0.25;

	const nlohmann::json j = overTheWire(protocol::toJson(s));
	const nlohmann::json &t = j["target"];
	EXPECT_EQ(t["camera"], "right");
	EXPECT_EQ(t["region"], "top-right corner");
	EXPECT_EQ(t["tilt_deg"]["about_x"].get<double>(), 0.0);
	EXPECT_EQ(t["tilt_deg"]["about_y"].get<double>(), -40.0);
	EXPECT_EQ(t["distance_m"].get<double>(), 0.6);
	EXPECT_EQ(t["sigma_px"].get<double>(), 0.4);
	EXPECT_EQ(t["predicted_sigma_px"].get<double>(), 0.25);
	EXPECT_EQ(t["rt_ref_board"]["t"], nlohmann::json::parse("[0.1,-0.12,0.6]"));
	EXPECT_EQ(t["rt_ref_board"]["R"], nlohmann::json::parse("[[1.0,0.0,0.0],[0.0,1.0,0.0],[0.0,0.0,1.0]]"));
	EXPECT_EQ(j["guidance"], s.guidance);
	for (size_t c = 0; c < 2; ++c) {
		const nlohmann::json &cam = j["cameras"][c];
		EXPECT_EQ(cam["image_size"], nlohmann::json::parse("[640,480]"));
		ASSERT_EQ(cam["target_outline_px"].size(), 4u);
		for (size_t k = 0; k < 4; ++k) {
			EXPECT_EQ(cam["target_outline_px"][k][0].get<double>(), s.cameras[c].targetOutline[k].x);
			EXPECT_EQ(cam["target_outline_px"][k][1].get<double>(), s.cameras[c].targetOutline[k].y);
		}
		ASSERT_EQ(cam["kept_outlines_px"].size(), 2u);
		EXPECT_EQ(cam["kept_outlines_px"][0].size(), 3u);
		EXPECT_EQ(cam["kept_outlines_px"][1][2], nlohmann::json::parse("[400.0,400.0]"));
	}

	s.target = {};
	for (RigCameraStatus &c : s.cameras)
		c.targetOutline.clear();
	const nlohmann::json none = overTheWire(protocol::toJson(s));
	EXPECT_TRUE(none["target"].is_null());
	EXPECT_FALSE(none["cameras"][0].contains("target_outline_px"));
	// The fields that were there before are still there, under the same names.
	for (const char *k : { "name", "state", "message", "instants", "duplicates", "rms", "distance_m",
			       "worst_sigma_px", "target_px", "guidance", "saved", "persist_error", "cameras" })
		EXPECT_TRUE(none.contains(k)) << k;
}
