#include "camera_state.h"

#include <filesystem>
#include <fstream>
#include <sstream>

#include "atomic_file.h"
#include "component_log.h"
#include "intrinsics_io.h"
#include "view_journal.h"

namespace calibd {

namespace fs = std::filesystem;

namespace {

constexpr const char *kOwnerFile = "camera";

std::string ownerText(const std::string &name, const std::string &sourceUri)
{
	return "name " + name + "\nsource " + sourceUri + "\n";
}

} // namespace

std::string cameraStateDir(const std::string &stateDir, const std::string &identityKey)
{
	if (stateDir.empty() || identityKey.empty())
		return {};
	return stateDir + "/" + identityKey;
}

CameraState loadCameraState(const std::string &dir, const std::string &logName)
{
	const logs::CameraLog log(logs::pipeline(), logName);
	CameraState s;
	s.dir = dir;
	std::error_code ec;
	fs::create_directories(dir, ec);
	if (ec) {
		s.error = "cannot create state directory " + dir + ": " + ec.message();
		log.error("{}", s.error);
		return s;
	}
	// Temporaries of writes a crash interrupted (the files themselves are intact).
	removeStaleTemporaries(dir + "/calibration.yaml");

	ViewJournal::LoadReport report;
	s.journal = ViewJournal::open(dir + "/views.journal", &s.views, &report, &s.error);
	if (!s.journal)
		log.error("view journal: {}; views will not survive a restart", s.error);
	if (!report.warning.empty())
		log.warn("view journal: {}", report.warning);
	s.lastViewId = report.lastViewId;

	const std::string calibPath = dir + "/calibration.yaml";
	if (fs::exists(calibPath, ec)) {
		std::string err;
		s.calibration = readIntrinsics(calibPath, &err);
		if (!s.calibration)
			log.warn("last calibration not read: {}", err);
	}
	return s;
}

int recordCameraOwner(const std::string &dir, const std::string &name, const std::string &sourceUri,
		      std::string *error)
{
	const std::string path = dir + "/" + kOwnerFile;
	const std::string text = ownerText(name, sourceUri);
	std::ifstream in(path);
	std::stringstream current;
	current << in.rdbuf();
	if (in && current.str() == text)
		return 0;
	return writeFileAtomic(path, text, error);
}

std::string findCameraIdentity(const std::string &stateDir, const std::string &name, const std::string &sourceUri)
{
	if (stateDir.empty())
		return {};
	const std::string wanted = ownerText(name, sourceUri);
	std::string best;
	fs::file_time_type bestTime{};
	std::error_code ec;
	for (const auto &e : fs::directory_iterator(stateDir, ec)) {
		if (!e.is_directory(ec))
			continue;
		std::ifstream in(e.path() / kOwnerFile);
		std::stringstream text;
		text << in.rdbuf();
		if (!in || text.str() != wanted)
			continue;
		const auto journalPath = e.path() / "views.journal";
		const auto t = fs::exists(journalPath, ec) ? fs::last_write_time(journalPath, ec) : fs::file_time_type{};
		if (best.empty() || t > bestTime) {
			best = e.path().filename().string();
			bestTime = t;
		}
	}
	return best;
}

} // namespace calibd
