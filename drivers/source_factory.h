#pragma once

// The factory that maps a source URI to a driver (explicit registration, no static
// initialisers).
#include <memory>
#include <string>

#include "frame_source.h"

namespace calibd {

// Creates the driver for a source URI ("replay:...", "v4l2:...", "libcamera:...");
// returns nullptr and says why in *error.
std::unique_ptr<FrameSource> createFrameSource(const std::string &uri, std::string *error);

} // namespace calibd
