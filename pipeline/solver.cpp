// The solver (solver.h): takes jobs from the SolveScheduler, solves on a snapshot
// of the views, publishes the calibration and its assessment, and writes the state
// directory's calibration and, when done, the output.
#include "solver.h"

#include <chrono>

#include "calibd_version.h"
#include "frame_source.h"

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

Solver::Solver(PipelineParts parts)
	: p_(std::move(parts)), logger_(logs::pipeline(), p_.cfg.name), calibrator_(p_.cfg.calibrator)
{
}

void Solver::run()
{
	while (auto job = p_.scheduler.next()) {
		const auto views = p_.store.snapshot();
		const auto warm = p_.results.calibration();
		p_.scheduler.begin(&*job, warm != nullptr);
		const auto outcome = solve(*views, job->full ? nullptr : warm.get());
		p_.scheduler.finish(*job, outcome);
	}
}

// Solves on `all` (held-out ones excluded). Publishes the result.
SolveScheduler::Outcome Solver::solve(const std::vector<View> &all, const Calibration *warm)
{
	cv::Size size;
	const std::vector<ViewObservation> obs = observations(all, logger_, &size);
	CalibrationError err;
	if (static_cast<int>(obs.size()) < p_.cfg.calibrator.minViews) {
		err.code = CalibrationError::Code::TooFewViews;
		err.message = std::to_string(obs.size()) + " usable view(s), at least " +
			      std::to_string(p_.cfg.calibrator.minViews) + " needed";
		p_.results.fail(err);
		return SolveScheduler::Outcome::Failed;
	}

	const auto t0 = std::chrono::steady_clock::now();
	std::optional<Calibrator> chosen;
	if (p_.cfg.autoModel) {
		updateModelSelection(obs, size, warm == nullptr);
		CalibratorOptions o = p_.cfg.calibrator;
		if (selection_.ran)
			o.lens = selection_.chosen;
		chosen.emplace(o);
	}
	auto result = (chosen ? *chosen : calibrator_).calibrate(p_.cfg.pattern, size, obs, &err, warm, p_.scheduler.cancelFlag());
	const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
	if (!result) {
		if (err.code == CalibrationError::Code::Cancelled)
			return SolveScheduler::Outcome::Cancelled;
		if (const auto better = modelSuggestion(obs, size, -1.0, warm == nullptr))
			err.message += "; " + better->text();
		logger_.warn("calibration failed ({}): {}", calibrationErrorCodeName(err.code), err.message);
		p_.results.fail(err);
		p_.stats.recordSolve(ms, false);
		return SolveScheduler::Outcome::Failed;
	}

	if (p_.cfg.autoModel)
		result->modelSelection = selection_;
	const double maxRms = p_.cfg.stop.maxRmsPx;
	std::optional<ModelSuggestion> better;
	if (!result->summary.usable || (maxRms > 0.0 && result->rms > maxRms))
		better = modelSuggestion(obs, size, result->summary.usable ? result->rms : -1.0, warm == nullptr);
	else
		suggestion_.reset();
	fillProvenance(*result, all.size());
	auto published = std::make_shared<const Calibration>(std::move(*result));
	p_.results.publish(published);
	p_.stats.recordSolve(ms, true);
	onNewCalibration(published);
	assess(*published, all, better ? &*better : nullptr);
	return SolveScheduler::Outcome::Solved;
}

void Solver::updateModelSelection(const std::vector<ViewObservation> &obs, cv::Size size, bool full)
{
	// Until a rule has chosen, at every solve (below the fewest views it
	// takes, that is only its reason why not); then at full solves.
	if (selection_.ran && !full)
		return;
	ModelSelection next =
		selectLensModel(p_.cfg.calibrator, p_.cfg.pattern, size, obs, p_.scheduler.cancelFlag(), {}, &selectionMemory_);
	if (p_.scheduler.cancelFlag()->load())
		return; // a newer request: keep the last choice
	if (next.ran && (!selection_.ran || next.chosen != selection_.chosen))
		logger_.info("model auto: {} ({} views)", next.reason, next.views);
	if (next.ran || !selection_.ran)
		selection_ = std::move(next);
}

// A model that fits views the one asked for fits badly (a failed or unusable
// solve, or one above stop.max_rms_px: `rms`, negative for none), looked for
// at full solves only (it costs a selection); the solves in between keep the
// last one found while their results stay bad. None under model: auto.
std::optional<ModelSuggestion> Solver::modelSuggestion(const std::vector<ViewObservation> &obs, cv::Size size,
						       double rms, bool full)
{
	if (p_.cfg.autoModel)
		return std::nullopt;
	if (full)
		suggestion_ = suggestLensModel(p_.cfg.calibrator, p_.cfg.pattern, size, obs, rms, p_.cfg.stop.maxRmsPx,
					       p_.scheduler.cancelFlag());
	return suggestion_;
}

void Solver::fillProvenance(Calibration &c, size_t viewCount) const
{
	const SourceSupervisor::Info info = p_.supervisor.info();
	const SourceIdentity &id = info.identity;
	auto &p = c.provenance;
	p["camera_name"] = p_.cfg.name;
	p["source"] = p_.cfg.sourceUri;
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
	// The driver's provenance is read when the source starts; what it has delivered
	// since is the pipeline's count.
	p[std::string("source_") + provenance_key::kFramesDelivered] = std::to_string(p_.slot.counts().delivered);
	p["gate"] = p_.cfg.gate.mode == GateOptions::Mode::None ? "none" : "information";
	p["detector"] = p_.cfg.detector.method == DetectorOptions::Method::Classic ? "classic" : "sector_based";
	p["views_kept"] = std::to_string(viewCount);
	p["software"] = std::string("calibd ") + CALIBD_VERSION;
}

void Solver::onNewCalibration(const std::shared_ptr<const Calibration> &published)
{
	const Calibration &c = *published;
	p_.emit(events::Calibrated{ published });

	// The last calibration survives a restart next to the journal.
	const std::string dir = p_.store.directory();
	if (dir.empty() || !c.summary.usable)
		return;
	std::string err;
	if (writeIntrinsics(dir + "/calibration.yaml", c, OutputFormat::OpenCv, p_.cfg.name, &err) < 0) {
		logger_.error("{}", err);
		p_.results.setWriteError(err);
	} else {
		p_.results.setWriteError("");
	}
}

// Runs the stop rule on a new calibration: uncertainty, coverage, guidance.
void Solver::assess(const Calibration &c, const std::vector<View> &kept, const ModelSuggestion *better)
{
	// The guidance asks for no view the gate would refuse as a duplicate.
	StopOptions stop = p_.cfg.stop;
	stop.guidanceDuplicatePx = p_.cfg.gate.quality.duplicatePx;
	auto a = std::make_shared<const Assessment>(assessCalibration(p_.cfg.pattern, c, kept, stop, better));
	bool firstWarning = false;
	const bool newlyDone = p_.results.assess(a, c.summary.usable, &firstWarning);
	// calibd --once prints the warnings of the calibration it prints, not
	// those of a solve on fewer views.
	if (firstWarning && !p_.cfg.oneShot)
		logger_.warn("{}", a->warnings.front());
	p_.emit(events::Assessed{ a });
	if (!a->done && a->guidance.valid)
		p_.emit(events::GuidanceChanged{ a->guidance });
	if (newlyDone)
		onDone(*a);
}

void Solver::onDone(const Assessment &a)
{
	p_.setState(PipelineState::Done, a.brief());
	if (!p_.cfg.saveWhenDone || p_.cfg.outputPath.empty())
		return;
	const auto c = p_.results.calibration();
	if (!c)
		return;
	std::string err;
	std::vector<std::string> notes;
	const int rc = writeCalibrationFiles(p_.cfg, p_.cfg.outputPath, *c, &notes, &err);
	for (const std::string &n : notes)
		logger_.warn("{}: {}", p_.cfg.kalibrPath, n);
	if (rc == 0) {
		p_.emit(events::Saved{ p_.cfg.outputPath });
	} else {
		logger_.error("{}", err);
		p_.results.setWriteError(err);
	}
}

} // namespace calibd
