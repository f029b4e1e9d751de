// Pipeline: the solver thread — takes jobs from the SolveScheduler, solves on a
// snapshot of the views, publishes the calibration and its assessment, and
// writes the state directory's calibration and, when done, the output.
#include <chrono>

#include "calibd_version.h"
#include "frame_source.h"
#include "pipeline_impl.h"
#include "protocol_payloads.h"

namespace calibd {

namespace {

// The views that go into a solve: not held out, all of the first view's size.
std::vector<ViewObservation> observations(const std::vector<View> &all, const logs::CameraLog &log, cv::Size *size)
{
	std::vector<ViewObservation> obs;
	obs.reserve(all.size());
	for (const View &v : all) {
		if (v.heldOut)
			continue;
		if (size->empty())
			*size = v.imageSize;
		if (v.imageSize != *size) {
			log.warn("view {} is {}x{}, others {}x{}: left out of the solve", v.id, v.imageSize.width,
				 v.imageSize.height, size->width, size->height);
			continue;
		}
		obs.push_back(v.observation());
	}
	return obs;
}

} // namespace

void Pipeline::Impl::solverLoop()
{
	while (auto job = scheduler.next()) {
		const auto views = store.snapshot();
		const auto warm = results.calibration();
		scheduler.begin(&*job, warm != nullptr);
		const auto outcome = solve(*views, job->full ? nullptr : warm.get());
		scheduler.finish(*job, outcome);
	}
}

// Solves on `all` (held-out ones excluded). Publishes the result.
SolveScheduler::Outcome Pipeline::Impl::solve(const std::vector<View> &all, const Calibration *warm)
{
	cv::Size size;
	const std::vector<ViewObservation> obs = observations(all, logger, &size);
	CalibrationError err;
	if (static_cast<int>(obs.size()) < cfg.calibrator.minViews) {
		err.code = CalibrationError::Code::TooFewViews;
		err.message = std::to_string(obs.size()) + " usable view(s), at least " +
			      std::to_string(cfg.calibrator.minViews) + " needed";
		results.fail(err);
		return SolveScheduler::Outcome::Failed;
	}

	const auto t0 = std::chrono::steady_clock::now();
	std::optional<Calibrator> chosen;
	if (cfg.autoModel) {
		updateModelSelection(obs, size, warm == nullptr);
		CalibratorOptions o = cfg.calibrator;
		if (selection.ran)
			o.lens = selection.chosen;
		chosen.emplace(o);
	}
	auto result = (chosen ? *chosen : calibrator).calibrate(cfg.pattern, size, obs, &err, warm, scheduler.cancelFlag());
	const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
	if (!result) {
		if (err.code == CalibrationError::Code::Cancelled)
			return SolveScheduler::Outcome::Cancelled;
		logger.warn("calibration failed ({}): {}", calibrationErrorCodeName(err.code), err.message);
		results.fail(err);
		stats.recordSolve(ms, false);
		return SolveScheduler::Outcome::Failed;
	}

	if (cfg.autoModel)
		result->modelSelection = selection;
	fillProvenance(*result, all.size());
	auto published = std::make_shared<const Calibration>(std::move(*result));
	results.publish(published);
	stats.recordSolve(ms, true);
	onNewCalibration(*published);
	assess(*published, all);
	return SolveScheduler::Outcome::Solved;
}

void Pipeline::Impl::updateModelSelection(const std::vector<ViewObservation> &obs, cv::Size size, bool full)
{
	if ((selection.ran && !full) || static_cast<int>(obs.size()) < modelSelectionMinViews(cfg.calibrator))
		return;
	ModelSelection next =
		selectLensModel(cfg.calibrator, cfg.pattern, size, obs, scheduler.cancelFlag(), {}, &selectionMemory);
	if (scheduler.cancelFlag()->load())
		return; // a newer request: keep the last choice
	if (next.ran && (!selection.ran || next.chosen != selection.chosen))
		logger.info("model auto: {} ({} views)", next.reason, next.views);
	if (next.ran || !selection.ran)
		selection = std::move(next);
}

void Pipeline::Impl::fillProvenance(Calibration &c, size_t viewCount) const
{
	const SourceSupervisor::Info info = supervisor.info();
	const SourceIdentity &id = info.identity;
	auto &p = c.provenance;
	p["camera_name"] = cfg.name;
	p["source"] = cfg.sourceUri;
	p["source_description"] = info.description;
	p["source_identity"] = id.key();
	const std::pair<const char *, const std::string *> identityFields[] = {
		{ "source_driver", &id.driver },
		{ "source_card", &id.card },
		{ "source_bus_info", &id.busInfo },
		{ "source_vendor_product", &id.vendorProduct },
		{ "source_serial", &id.serial },
	};
	for (const auto &[key, value] : identityFields)
		if (!value->empty())
			p[key] = *value;
	for (const auto &[k, v] : info.provenance)
		if (provenance_key::isKnown(k))
			p["source_" + k] = v;
	p["gate"] = cfg.gate.mode == GateOptions::Mode::None ? "none" : "information";
	p["detector"] = cfg.detector.method == DetectorOptions::Method::Classic ? "classic" : "sector_based";
	p["views_kept"] = std::to_string(viewCount);
	p["software"] = std::string("calibd ") + CALIBD_VERSION;
}

void Pipeline::Impl::onNewCalibration(const Calibration &c)
{
	emit(protocol::calibrationEvent(c));

	// The last calibration survives a restart next to the journal.
	const std::string dir = cameraDir();
	if (dir.empty() || !c.summary.usable)
		return;
	std::string err;
	if (writeIntrinsics(dir + "/calibration.yaml", c, OutputFormat::OpenCv, cfg.name, &err) < 0) {
		logger.error("{}", err);
		results.setWriteError(err);
	} else {
		results.setWriteError("");
	}
}

// Runs the stop rule on a new calibration: uncertainty, coverage, guidance.
void Pipeline::Impl::assess(const Calibration &c, const std::vector<View> &kept)
{
	// The guidance asks for no view the gate would refuse as a duplicate.
	StopOptions stop = cfg.stop;
	stop.guidanceDuplicatePx = cfg.gate.quality.duplicatePx;
	auto a = std::make_shared<const Assessment>(assessCalibration(cfg.pattern, c, kept, stop));
	bool firstWarning = false;
	const bool newlyDone = results.assess(a, c.summary.usable, &firstWarning);
	if (firstWarning)
		logger.warn("{}", a->warnings.front());
	emit(protocol::assessmentEvent(*a));
	if (!a->done && a->guidance.valid)
		emit(protocol::guidanceEvent(a->guidance));
	if (newlyDone)
		onDone(*a);
}

void Pipeline::Impl::onDone(const Assessment &a)
{
	setState(State::Done, a.brief());
	if (!cfg.saveWhenDone || cfg.outputPath.empty())
		return;
	const auto c = results.calibration();
	if (!c)
		return;
	std::string err;
	if (writeIntrinsics(cfg.outputPath, *c, cfg.outputFormat, cfg.name, &err) == 0) {
		emit(protocol::savedEvent(cfg.outputPath));
	} else {
		logger.error("{}", err);
		results.setWriteError(err);
	}
}

} // namespace calibd
