// Input of the style test of scripts/check_log_calls.py: each call whose comment
// says BAD must be reported on its line, the others not. Not compiled.
#pragma once

void fixture()
{
	logs::v4l2().warn("v4l2: {} is busy", path);                        // BAD
	logs::replay().warn("replay: skipping '{}'", name);                 // BAD
	logger.info("[{}] state {}", name, state);                          // BAD
	log_.error("[front] view journal: {}", err);                        // BAD
	logs::socket().warn("control socket: accept: {}", why);             // BAD
	logs::web()                                                         // BAD (reported where it starts)
		.debug(
			"web: {}", message);
	spdlog::info("opened {}", what);                                    // BAD (the default logger)
	log.log(spdlog::level::info, "pipeline: {}", x);                    // BAD
	logs::v4l2().warn("{}: setting {} fps failed: {}", who, fps, why); // a device path, not a prefix
	logger.info("state {}{}{}", a, b, c);
	log_.warn("source stalled: {}", message);
	logs::daemon().info("reload: starting camera '{}'", name);          // "reload" is no component
	// logs::v4l2().warn("v4l2: in a comment");
	/* spdlog::warn("v4l2: in a block comment"); */
	const char *text = "logs::v4l2().warn(\"v4l2: in a string\")";
	fprintf(stderr, "calibd: %s\n", text);                             // not a log call
}
