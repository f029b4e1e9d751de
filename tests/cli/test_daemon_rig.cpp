// A rig in the daemon, end to end: two paced replays of a rendered stereo pair
// (each board held for a few frames, as an operator holds it) stamped on the
// recording's clock, a `rigs:` entry in the config, `calibctl --rig` to follow
// it; kill -9 loses no kept instant; a bad rig in the config is refused with
// its file and line.
#include <csignal>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sys/wait.h>
#include <thread>
#include <unistd.h>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "rendered_pair.h"
#include "wait_for.h"

namespace fs = std::filesystem;
using namespace calibd;

namespace {

const char *kPattern = test::kPairPattern;
using test::kRightFromLeft;

std::string readFile(const fs::path &p)
{
	std::ifstream in(p, std::ios::binary);
	return { std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>() };
}

int writeHeldPair(const fs::path &dir, int count, int hold)
{
	return test::writeStereoPair(dir, count, hold);
}

class DaemonRig : public ::testing::Test {
protected:
	void SetUp() override
	{
		tmp_ = fs::temp_directory_path() / ("calibd-drig-" + std::to_string(::getpid()) + "-" +
						    ::testing::UnitTest::GetInstance()->current_test_info()->name());
		fs::remove_all(tmp_);
		fs::create_directories(tmp_ / "state");
	}
	void TearDown() override
	{
		stop(SIGTERM);
		fs::remove_all(tmp_);
	}

	fs::path writeConfig(const std::string &rigs)
	{
		const fs::path cfg = tmp_ / "calibd.yaml";
		std::ofstream out(cfg);
		out << "socket: " << (tmp_ / "control.sock").string() << "\nstate_dir: " << (tmp_ / "state").string()
		    << "\ncameras:\n";
		for (const char *name : { "left", "right" })
			out << "  - name: " << name << "\n    source: replay:" << (tmp_ / name).string()
			    << "?fps=5&clock=recording\n    pattern: " << kPattern
			    << "\n    detector: { time_budget_ms: 5000 }\n";
		out << rigs;
		return cfg;
	}
	void start(const fs::path &cfg)
	{
		pid_ = ::fork();
		if (pid_ == 0) {
			const std::string log = (tmp_ / "calibd.log").string();
			FILE *f = std::freopen(log.c_str(), "a", stderr);
			(void)f;
			::execl(CALIBD_BINARY, CALIBD_BINARY, "--config", cfg.c_str(), "--log-level", "debug", nullptr);
			::_exit(127);
		}
	}
	void stop(int sig)
	{
		if (pid_ <= 0)
			return;
		::kill(pid_, sig);
		int status;
		::waitpid(pid_, &status, 0);
		pid_ = -1;
	}
	// calibctl --json ARGS: its exit code, the reply in *reply.
	int ctlExit(const std::string &args, nlohmann::json *reply)
	{
		const fs::path out = tmp_ / "ctl.out";
		const std::string cmd = std::string(CALIBCTL_BINARY) + " --socket " + (tmp_ / "control.sock").string() +
					" --json " + args + " >" + out.string() + " 2>/dev/null";
		const int status = std::system(cmd.c_str());
		*reply = nlohmann::json::parse(readFile(out), nullptr, false);
		return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
	}
	// calibctl --json ARGS: the reply, or null.
	nlohmann::json ctl(const std::string &args)
	{
		nlohmann::json reply;
		return ctlExit(args, &reply) == 0 ? reply : nullptr;
	}
	nlohmann::json rigStatus()
	{
		const nlohmann::json r = ctl("--rig front status");
		return r.is_object() && r.contains("rig") ? r["rig"] : nlohmann::json();
	}

	fs::path tmp_;
	pid_t pid_ = -1;
};

const char *kRig = "rigs:\n  - name: front\n    cameras: [left, right]\n    sync_tolerance_ms: 8\n"
		   "    output: front.yaml\n    stop: { min_instants: 6, target_uncertainty_px: 0 }\n";

} // namespace

TEST_F(DaemonRig, PairedInstantsCalibrateTheRigAndSurviveKill9)
{
	ASSERT_EQ(writeHeldPair(tmp_, 12, 4), 12);
	const fs::path cfg = writeConfig(kRig);
	start(cfg);
	nlohmann::json st;
	const bool placed = test::waitFor(
		[&] {
			st = rigStatus();
			return st.is_object() && st.value("instants", 0) >= 8 && st["cameras"][1].value("posed", false);
		},
		std::chrono::seconds(120), std::chrono::milliseconds(200));
	ASSERT_TRUE(placed) << st.dump(1) << "\n" << readFile(tmp_ / "calibd.log").substr(0, 4000);
	const auto &right = st["cameras"][1];
	const auto &t = right["rt_cam_ref"]["t"];
	printf("rig: %d instants (%d duplicates), RMS %.3f px, right t [%.5f %.5f %.5f] m, sigma %.4f deg / %.3f mm "
	       "(%.3f px at %.2f m)\n",
	       st["instants"].get<int>(), st["duplicates"].get<int>(), st["rms"].get<double>(), t[0].get<double>(),
	       t[1].get<double>(), t[2].get<double>(), right["sigma_rotation_deg"].get<double>(),
	       right["sigma_translation_mm"].get<double>(), right["projection_sigma_px"].get<double>(),
	       st["distance_m"].get<double>());
	for (int k = 0; k < 3; ++k)
		EXPECT_NEAR(t[k].get<double>(), kRightFromLeft.tvec[k], 0.001) << k;
	EXPECT_GT(right["sigma_translation_mm"].get<double>(), 0.0);
	EXPECT_GT(st["duplicates"].get<int>(), 0) << "each held board's later frames";

	// The status lists the rig; views lists its instants; save writes its files.
	const nlohmann::json all = ctl("status");
	ASSERT_TRUE(all.is_object());
	// Every frame pairs, except where the other camera lost one to load (a frame
	// skipped while detection was behind, or dropped late by the paced replay): each
	// such loss can leave the view beside it, and the next one (its stillness then
	// judged against an older frame), unpaired. Without load that is none.
	for (int c = 0; c < 2; ++c) {
		const nlohmann::json &other = all["cameras"][1 - c];
		const nlohmann::json &k = other["source_counters"];
		const uint64_t lost = other["frames"].value("skipped", uint64_t(0)) +
				      (k.is_object() ? k.value("sequence_gaps", uint64_t(0)) : 0);
		EXPECT_LE(st["cameras"][c]["unpaired"].get<uint64_t>(), 2 * lost) << c << " " << all.dump(1);
	}
	ASSERT_EQ(all["rigs"].size(), 1u);
	const nlohmann::json views = ctl("--rig front views");
	ASSERT_TRUE(views.is_object());
	const size_t kept = views["instants"].size();
	EXPECT_GE(kept, 8u);
	const nlohmann::json saved = ctl("--rig front save");
	ASSERT_TRUE(saved.is_object());
	EXPECT_TRUE(fs::exists(tmp_ / "state" / "front.yaml"));
	EXPECT_TRUE(fs::exists(tmp_ / "state" / "front.camchain.yaml"));
	EXPECT_FALSE(ctl("--rig back status").is_object()) << "an unknown rig is an error";

	// report: the rig from above, written by calibctl as a PNG of the report's size, not blank.
	const fs::path png = tmp_ / "rig-report.png";
	const nlohmann::json reported = ctl("--rig front report " + png.string());
	ASSERT_TRUE(reported.is_object());
	const cv::Mat picture = cv::imread(png.string(), cv::IMREAD_COLOR);
	ASSERT_EQ(picture.cols, 1200);
	ASSERT_EQ(picture.rows, 760);
	cv::Scalar mean, spread;
	cv::meanStdDev(picture, mean, spread);
	EXPECT_GT(spread[0], 10.0) << "a blank picture";

	// check: the camchain just saved holds against the kept instants (exit 0);
	// with the right camera 8 mm further along the baseline it has moved (exit 4).
	nlohmann::json check;
	ASSERT_EQ(ctlExit("--rig front check", &check), 0) << check.dump(1);
	EXPECT_EQ(check["verdict"], "holds") << check.dump(1);
	ASSERT_EQ(check["cameras"].size(), 2u);
	EXPECT_GE(check["cameras"][1]["pose"]["instants"].get<int>(), 6);
	std::string chain = readFile(tmp_ / "state" / "front.camchain.yaml");
	const size_t row = chain.find("T_cn_cnm1:\n  - [");
	ASSERT_NE(row, std::string::npos) << chain;
	const size_t last = chain.find(']', row);
	const size_t comma = chain.rfind(", ", last);
	const double tx = std::stod(chain.substr(comma + 2, last - comma - 2));
	chain.replace(comma + 2, last - comma - 2, std::to_string(tx - 0.008));
	const fs::path knocked = tmp_ / "knocked.camchain.yaml";
	std::ofstream(knocked) << chain;
	EXPECT_EQ(ctlExit("--rig front check " + knocked.string(), &check), 4) << check.dump(1);
	EXPECT_EQ(check["verdict"], "moved") << check.dump(1);
	EXPECT_EQ(check["cameras"][1]["pose"]["verdict"], "moved");
	EXPECT_NEAR(check["cameras"][1]["pose"]["translation_mm"].get<double>(), 8.0, 1.0);
	EXPECT_EQ(ctlExit("--rig front check " + (tmp_ / "none.yaml").string(), &check), 1);

	// kill -9, restart: every kept instant is back, and the rig is solved again.
	stop(SIGKILL);
	start(cfg);
	nlohmann::json again;
	ASSERT_TRUE(test::waitFor(
		[&] {
			again = rigStatus();
			return again.is_object() && again.value("instants", 0) >= int(kept);
		},
		std::chrono::seconds(60), std::chrono::milliseconds(200)))
		<< again.dump(1);
	const nlohmann::json discarded = ctl("--rig front discard " + views["instants"][0]["id"].dump());
	EXPECT_TRUE(discarded.is_object());
}

TEST_F(DaemonRig, BadRigsAreRefusedWithTheirLine)
{
	struct Case {
		std::string rigs, says;
	};
	const Case cases[] = {
		{ "rigs:\n  - name: front\n    cameras: [left, middle]\n", "calibd.yaml:14: rigs[0].cameras[1]: no camera named 'middle'" },
		{ "rigs:\n  - name: front\n    cameras: [left, left]\n", "rigs[0].cameras[1]: camera 'left' is in this rig twice" },
		{ "rigs:\n  - name: front\n    cameras: [left]\n", "rigs[0].cameras: a list of at least two camera names" },
		{ "rigs:\n  - name: front\n    cameras: [left, right]\n    sync_tolerance_ms: -1\n", "rigs[0].sync_tolerance_ms" },
		{ "rigs:\n  - name: front\n    cameras: [left, right]\n    stop: { min_instants: 1 }\n", "rigs[0].stop.min_instants" },
	};
	fs::create_directories(tmp_ / "left");
	fs::create_directories(tmp_ / "right");
	for (const Case &c : cases) {
		const fs::path cfg = writeConfig(c.rigs);
		const std::string cmd = std::string(CALIBD_BINARY) + " --config " + cfg.string() + " --check-config 2>" +
					(tmp_ / "err").string();
		const int status = std::system(cmd.c_str());
		EXPECT_EQ(WEXITSTATUS(status), 2) << c.rigs;
		const std::string err = readFile(tmp_ / "err");
		EXPECT_NE(err.find(c.says), std::string::npos) << c.rigs << "\n" << err;
	}
}
