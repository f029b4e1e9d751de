#pragma once

#include <ostream>

#include <nlohmann/json.hpp>

namespace calibd {

// Human renderings of calibd's replies and events for calibctl. Every function
// copes with missing or unexpected keys (older or newer daemons): it shows what
// is there and skips the rest.
void renderStatus(const nlohmann::json &reply, std::ostream &out);
void renderCamera(const nlohmann::json &camera, std::ostream &out);
void renderCalibration(const nlohmann::json &calib, std::ostream &out, const char *indent = "  ");
void renderViews(const nlohmann::json &reply, std::ostream &out);
void renderEvent(const nlohmann::json &event, std::ostream &out);
// A rig's status (the "rig" of a `rig` reply or a rig event, an entry of status's "rigs").
void renderRig(const nlohmann::json &rig, std::ostream &out);
// A `rig` reply: the status, the instants of `views`, what discard or save did.
void renderRigReply(const nlohmann::json &reply, std::ostream &out);

// "[#####.....]  50%" for a fraction in [0, 1].
std::string bar(double fraction, int width = 20);

} // namespace calibd
