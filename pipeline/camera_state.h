#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "calibration.h"
#include "view.h"

namespace calibd {

class ViewJournal;

// One camera's directory under the state directory, `<stateDir>/<identity key>/`:
// its view journal (views.journal), its last calibration (calibration.yaml), and
// `camera`, which names the camera and the source URI that wrote them, so that
// a restart can show them before the camera is back. Plain functions: no
// threads, no locks; the pipeline calls them outside its locks.
struct CameraState {
	std::string dir;
	std::unique_ptr<ViewJournal> journal; // null when it cannot be opened (see error)
	std::vector<View> views;              // replayed from the journal
	uint64_t lastViewId = 0;              // highest id ever recorded
	std::optional<Calibration> calibration; // calibration.yaml, when there is one
	std::string error;                    // the directory or the journal cannot be used
};

std::string cameraStateDir(const std::string &stateDir, const std::string &identityKey);

// Creates the directory, removes temporaries a crash left, opens and replays the
// journal and reads the last calibration. Logs what it drops, naming camera `logName`.
CameraState loadCameraState(const std::string &dir, const std::string &logName);

// Records, in `dir`, that camera `name` on `sourceUri` owns it. Returns 0 or -errno.
int recordCameraOwner(const std::string &dir, const std::string &name, const std::string &sourceUri,
		      std::string *error);

// The identity key under `stateDir` that camera `name` on `sourceUri` used last
// (the most recently changed directory whose `camera` file names both), or "".
std::string findCameraIdentity(const std::string &stateDir, const std::string &name, const std::string &sourceUri);

} // namespace calibd
