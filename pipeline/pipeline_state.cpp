// Pipeline: what the state directory holds for this camera — the views and
// the last calibration of a previous run, shown before the camera is back, and
// the journal the views go to once its identity is known.
#include "camera_state.h"
#include "journal_writer.h"
#include "pipeline_impl.h"
#include "view_journal.h"

namespace calibd {

// At start, before any source opens: the camera's identity is known from a
// previous run when a state directory says this camera and source wrote it.
void Pipeline::Impl::loadFromDisk()
{
	const std::string key = findCameraIdentity(cfg.stateDir, cfg.name, cfg.sourceUri);
	if (key.empty())
		return;
	CameraState state = loadCameraState(cameraStateDir(cfg.stateDir, key), cfg.name);
	logger.info("from {}: {} views{}, shown until the camera opens", state.dir, state.views.size(),
		    state.calibration ? " and the last calibration" : "");
	results.restoreFromDisk(std::move(state.calibration));
	adoptCameraState(std::move(state), true);
	diskIdentityKey = key;
}

// The first camera opened in this run. Its views are those on disk when it is
// the camera of the previous run; otherwise its own directory's.
void Pipeline::Impl::onFirstIdentity(const SourceIdentity &id)
{
	if (cfg.stateDir.empty())
		return;
	const std::string key = id.key();
	const std::string dir = cameraStateDir(cfg.stateDir, key);
	if (key == diskIdentityKey) {
		results.setFromDisk(false);
		if (store.size() > 0)
			scheduler.request(true);
	} else {
		if (!diskIdentityKey.empty()) {
			logger.info("the source is now {}, not {}: leaving {}'s views", key, diskIdentityKey,
				    diskIdentityKey);
			results.reset(false);
			results.setFromDisk(false);
		}
		adoptCameraState(loadCameraState(dir, cfg.name), false);
		diskIdentityKey = key;
	}
	std::string err;
	if (recordCameraOwner(dir, cfg.name, cfg.sourceUri, &err) < 0)
		logger.warn("{}", err);
}

void Pipeline::Impl::adoptCameraState(CameraState state, bool fromDisk)
{
	std::shared_ptr<JournalWriter> writer;
	if (state.journal)
		writer = std::make_shared<JournalWriter>(std::move(state.journal), cfg.name);
	const size_t restored = state.views.size();
	store.restore(state.dir, std::move(writer), std::move(state.views), state.lastViewId, state.error);
	if (restored == 0 || fromDisk)
		return;
	logger.info("restored {} views from {}", restored, state.dir);
	scheduler.request(true);
}

} // namespace calibd
