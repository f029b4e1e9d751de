// calibd: camera-calibration daemon. This file only parses arguments and hands over.
#include <cstdio>
#include <string>

#include <CLI/CLI.hpp>

#include "calibd_version.h"
#include "once.h"

using namespace calibd;

int main(int argc, char **argv)
{
	CLI::App app{ "calibd " CALIBD_VERSION " - camera calibration daemon" };
	app.set_version_flag("--version", CALIBD_VERSION);

	bool once = false;
	bool json = false;
	std::string source, patternSpec, output, format = "opencv", gate = "information", name = "camera";
	app.add_flag("--once", once, "Run the pipeline once over a finite source, solve, write the YAML, exit");
	app.add_option("--source", source, "Source URI: replay:DIR|GLOB|VIDEO[?fps=N], v4l2:/dev/videoN[?...], libcamera:ID");
	app.add_option("--pattern", patternSpec, "Board: chessboard:COLSxROWS:SQUARE_METRES (inner corners)");
	app.add_option("--output", output, "Where to write the intrinsics YAML");
	app.add_option("--format", format, "Output layout: opencv (FileStorage) or ros (camera_info)")
		->check(CLI::IsMember({ "opencv", "ros" }));
	app.add_option("--gate", gate, "View gate: information (default) or none (every detected view)")
		->check(CLI::IsMember({ "information", "none" }));
	app.add_option("--name", name, "Camera name (ROS camera_name, status)");
	app.add_flag("--json", json, "Print the result as one JSON object on stdout");

	try {
		app.parse(argc, argv);
	} catch (const CLI::ParseError &e) {
		const int rc = app.exit(e);
		return rc == 0 ? kExitOk : kExitUsage;
	}

	if (!once) {
		fprintf(stderr, "calibd: daemon mode is not available in this build; use --once\n");
		return kExitUsage;
	}
	if (source.empty() || patternSpec.empty()) {
		fprintf(stderr, "calibd: --once needs --source and --pattern\n");
		return kExitUsage;
	}

	std::string error;
	auto pattern = PatternSpec::parse(patternSpec, &error);
	if (!pattern) {
		fprintf(stderr, "calibd: %s\n", error.c_str());
		return kExitUsage;
	}

	OnceRequest req;
	req.json = json;
	req.pipeline.name = name;
	req.pipeline.sourceUri = source;
	req.pipeline.pattern = *pattern;
	req.pipeline.outputPath = output;
	req.pipeline.outputFormat = *parseOutputFormat(format);
	req.pipeline.gate.mode = gate == "none" ? GateOptions::Mode::None : GateOptions::Mode::Information;
	return runOnce(std::move(req));
}
