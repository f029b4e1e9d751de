// The pipeline's view store on disk and in memory: the state directory, the
// view journal, and the averaged views that replace accepted ones.
#include <algorithm>
#include <filesystem>

#include <spdlog/spdlog.h>

#include "atomic_file.h"
#include "pipeline_impl.h"
#include "view_journal.h"

namespace calibd {

/* -------------------------------------------------------------------------- */
/* Persistence                                                                 */

std::string Pipeline::Impl::stateDirForCamera() const
{
	std::lock_guard lock(mutex);
	if (cfg.stateDir.empty() || !haveIdentity)
		return {};
	return cfg.stateDir + "/" + identity.key();
}

void Pipeline::Impl::loadJournal()
{
	const std::string dir = stateDirForCamera();
	if (dir.empty())
		return;
	std::error_code ec;
	std::filesystem::create_directories(dir, ec);
	if (ec) {
		const std::string why = "cannot create state directory " + dir + ": " + ec.message();
		spdlog::error("[{}] {}", cfg.name, why);
		std::lock_guard lock(mutex);
		journalError = why;
		return;
	}
	// Temporaries of writes a crash interrupted (the files themselves are intact).
	removeStaleTemporaries(dir + "/calibration.yaml");

	std::vector<View> loaded;
	ViewJournal::LoadReport report;
	std::string err;
	std::unique_ptr<ViewJournal> opened = ViewJournal::open(dir + "/views.journal", &loaded, &report, &err);
	if (!opened)
		spdlog::error("[{}] view journal: {}; views will not survive a restart", cfg.name, err);
	if (!report.warning.empty())
		spdlog::warn("[{}] view journal: {}", cfg.name, report.warning);

	// reset and discard (the operator's thread) append to the journal under `mutex`.
	std::lock_guard lock(mutex);
	journal = std::move(opened);
	if (!journal)
		journalError = err;
	if (loaded.empty())
		return;
	// Ids of discarded views are never handed out again.
	nextViewId = std::max(nextViewId, report.lastViewId + 1);
	for (const View &v : loaded)
		nextViewId = std::max(nextViewId, v.id + 1);
	views = std::make_shared<const std::vector<View>>(std::move(loaded));
	spdlog::info("[{}] restored {} views from {}", cfg.name, views->size(), dir);
	requestSolveLocked(true);
}

// Called with `mutex` held.
void Pipeline::Impl::journalView(const View &v)
{
	if (!journal)
		return;
	std::string err;
	if (journal->appendView(v, &err) < 0) {
		journalError = err;
		spdlog::error("[{}] cannot journal view {}: {}", cfg.name, v.id, err);
	} else {
		journalError.clear();
	}
}

/* -------------------------------------------------------------------------- */
/* Solver                                                                      */

// Called with `mutex` held. Returns the request's number.

uint64_t Pipeline::Impl::finishAverage(nlohmann::json *event)
{
	if (average.frames() < 2) {
		average.end();
		return 0;
	}
	const uint64_t id = average.viewId();
	const int frames = average.frames();
	std::vector<cv::Point2f> mean = average.mean();
	average.end();
	std::lock_guard lock(mutex);
	// The operator may have discarded the view, or reset them all, meanwhile.
	const auto it = std::find_if(views->begin(), views->end(), [&](const View &v) { return v.id == id; });
	if (it == views->end())
		return 0;
	auto next = std::make_shared<std::vector<View>>(*views);
	View &v = (*next)[it - views->begin()];
	v.corners = std::move(mean);
	v.frames = frames;
	journalView(v);
	views = std::move(next);
	*event = { { "event", "view_averaged" }, { "id", id }, { "frames", frames } };
	return requestSolveLocked(false);
}

} // namespace calibd
