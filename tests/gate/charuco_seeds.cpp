// The gate's ChArUco session (test_gate_sequence's
// CharucoSessionReachesDoneWithFewerViews) rendered with several draws of the
// noise and the hand jitter, and calibd's --once run on each with the board
// followed from frame to frame (detector.tracking_charuco, the default) and
// searched in every frame: (a) to the default stop, (b) over the whole session
// (--target-uncertainty 0 --max-views 1000). Prints, per draw and way, the
// views, the corners used, the model error against the truth (mean and worst
// over the image, worst at the image corners) and the uncertainty calibd reports,
// then the means over the draws and the paired differences.
//
// Not a ctest entry (minutes of CPU per draw): run it by hand,
//   build/tests/gate/charuco_seeds [--seeds 0,1,2,3,4] [--dir DIR] [--whole-only] [--views] [--corners]
// Draw 0 is the gate test's own session. With --dir the sessions are kept
// there and a session already rendered (truth.json present) is not rendered
// again. --views names the holds only one way kept; --corners prints each
// view of the whole session against the truth.

#include <fcntl.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "config.h"
#include "once.h"
#include "pipeline.h"
#include "sequence.h"
#include "synthetic_views.h"

using namespace calibd;
using namespace calibd::testing;

namespace {

const char *const kCharuco = "charuco:10x7:0.025:0.015:DICT_4X4_50";

struct Args {
	std::vector<int> seeds = { 0, 1, 2, 3, 4 };
	std::string dir;
	bool keep = false;
	bool wholeOnly = false;
	bool views = false;
	bool corners = false;
};

bool parseArgs(int argc, char **argv, Args *a)
{
	for (int i = 1; i < argc; i++) {
		const std::string s = argv[i];
		if (s == "--seeds" && i + 1 < argc) {
			a->seeds.clear();
			std::stringstream in(argv[++i]);
			std::string n;
			while (std::getline(in, n, ','))
				a->seeds.push_back(std::atoi(n.c_str()));
		} else if (s == "--dir" && i + 1 < argc) {
			a->dir = argv[++i];
			a->keep = true;
		} else if (s == "--whole-only") {
			a->wholeOnly = true;
		} else if (s == "--views") {
			a->views = true;
		} else if (s == "--corners") {
			a->corners = true;
		} else {
			fprintf(stderr,
				"usage: %s [--seeds 0,1,2,3,4] [--dir DIR] [--whole-only] [--views] [--corners]\n",
				argv[0]);
			return false;
		}
	}
	if (a->dir.empty())
		a->dir = (std::filesystem::temp_directory_path() / ("calibd-charuco-seeds-" + std::to_string(getpid())))
				 .string();
	return !a->seeds.empty();
}

// Draw 0 is SequenceOptions' default session; draw k another noise and jitter.
SequenceOptions sessionOptions(int seed)
{
	std::string why;
	SequenceOptions o;
	o.pattern = *PatternSpec::parse(kCharuco, &why);
	o.edgeMarginSquares = -0.5;
	o.supersample = 4;
	o.noiseSeed += 100000ull * static_cast<uint64_t>(seed);
	o.jitterSeed += static_cast<uint32_t>(seed);
	return o;
}

// Frame name -> hold index (-1: not a hold), from the session's truth.json.
std::map<std::string, int> holdsOf(const std::string &dir)
{
	std::ifstream in(dir + "/truth.json");
	const nlohmann::json t = nlohmann::json::parse(in, nullptr, false);
	std::map<std::string, int> out;
	if (t.is_object())
		for (const auto &f : t.at("frames"))
			out[f.at("name").get<std::string>()] = f.at("hold").get<int>();
	return out;
}

// The request calibd_main builds for --once on the session, the ChArUco board
// followed or searched; to the default stop or over the whole session.
bool requestFor(const std::string &dir, bool followCharuco, bool whole, OnceRequest *req)
{
	CommandLineCamera c;
	if (whole) {
		c.targetUncertaintyPx = 0.0;
		c.maxViews = 1000;
	}
	std::string why;
	req->json = true;
	req->pipeline.name = c.name;
	req->pipeline.sourceUri = "replay:" + dir + "?fps=30&realtime=0";
	req->pipeline.pattern = *PatternSpec::parse(kCharuco, &why);
	req->pipeline.gate.minCharucoCorners = c.minCharucoCorners;
	req->pipeline.tracking.charuco = followCharuco;
	if (!applyLensModel(c.model, &req->pipeline, &why) || !applyStopRule(c, &req->pipeline.stop, &why)) {
		fprintf(stderr, "charuco_seeds: %s\n", why.c_str());
		return false;
	}
	return true;
}

// calibd --once --json on the session, in this process, its stdout caught in
// a file. Null when it failed.
nlohmann::json runCalibd(const std::string &dir, bool followCharuco, bool whole)
{
	OnceRequest req;
	if (!requestFor(dir, followCharuco, whole, &req))
		return nullptr;
	const std::string out = dir + "/../calibd-" + (followCharuco ? "followed" : "searched") +
				(whole ? "-whole" : "-stop") + ".json";
	fflush(stdout);
	const int saved = dup(STDOUT_FILENO);
	const int fd = open(out.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
	if (saved < 0 || fd < 0)
		return nullptr;
	dup2(fd, STDOUT_FILENO);
	close(fd);
	const int rc = runOnce(std::move(req));
	fflush(stdout);
	dup2(saved, STDOUT_FILENO);
	close(saved);
	if (rc != kExitOk)
		return nullptr;
	std::ifstream in(out);
	return nlohmann::json::parse(in, nullptr, false);
}

// Each kept view's corners (averaged over its hold's frames) against the mean
// of the true corners over the same frames (the accepted one and those after
// it): RMS and worst distance, px. The whole session's views, one line each.
void printViewAccuracy(const std::string &dir, bool followCharuco)
{
	OnceRequest req;
	if (!requestFor(dir, followCharuco, true, &req))
		return;
	req.pipeline.oneShot = true;
	req.pipeline.saveWhenDone = false;
	Pipeline pipeline(req.pipeline, nullptr);
	std::string error;
	if (pipeline.start(true, &error) < 0) {
		fprintf(stderr, "charuco_seeds: %s\n", error.c_str());
		return;
	}
	pipeline.waitFinished();
	const std::vector<View> views = pipeline.views();
	pipeline.shutdown();
	std::ifstream in(dir + "/truth.json");
	const nlohmann::json frames = nlohmann::json::parse(in, nullptr, false).at("frames");
	std::map<std::string, size_t> index;
	for (size_t i = 0; i < frames.size(); i++)
		index[frames[i].at("name").get<std::string>()] = i;
	for (const View &v : views) {
		const size_t first = index.at(v.frameName);
		double sum2 = 0.0, worst = 0.0;
		size_t worstId = 0;
		for (size_t k = 0; k < v.corners.size(); k++) {
			const size_t id = v.ids.empty() ? k : static_cast<size_t>(v.ids[k]);
			cv::Point2d t(0, 0);
			for (int f = 0; f < v.frames; f++) {
				const auto &q = frames[first + f].at("corners")[id];
				t += cv::Point2d(q[0].get<double>(), q[1].get<double>());
			}
			const double d = cv::norm(cv::Point2d(v.corners[k]) - t / v.frames);
			sum2 += d * d;
			if (d > worst) {
				worst = d;
				worstId = id;
			}
		}
		printf("  %s %s hold %2d frames %d corners %2zu vs truth rms %.4f worst %.4f px (id %zu)\n",
		       followCharuco ? "followed" : "searched", v.frameName.c_str(),
		       frames[first].at("hold").get<int>(), v.frames, v.corners.size(),
		       std::sqrt(sum2 / std::max<size_t>(1, v.corners.size())), worst, worstId);
	}
}

struct Figures {
	int views = 0, corners = 0;
	double mean = NAN, worst = NAN, corner = NAN; // model error vs the truth, px
	double uMean = NAN, uWorst = NAN; // reported uncertainty, px
	std::set<int> holds;               // holds of the views kept
};

Figures figuresOf(const nlohmann::json &j, const CameraModel &truth, const std::map<std::string, int> &holds)
{
	Figures f;
	if (!j.is_object())
		return f;
	const auto names = j.value("accepted_views", std::vector<std::string>{});
	f.views = static_cast<int>(names.size());
	for (const auto &n : names)
		if (holds.count(n))
			f.holds.insert(holds.at(n));
	f.corners = j.value("corners_used", 0);
	const CameraModel est = modelOf(j, truth);
	const ModelError e = modelError(truth, est);
	f.mean = e.mean;
	f.worst = e.worst;
	f.corner = cornerModelError(truth, est);
	if (j["assessment"].is_object()) {
		f.uMean = j["assessment"]["uncertainty"].value("mean_px", NAN);
		f.uWorst = j["assessment"]["uncertainty"].value("worst_px", NAN);
	}
	return f;
}

std::string holdsText(const std::set<int> &a, const std::set<int> &b)
{
	std::string s;
	for (int h : a)
		if (!b.count(h))
			s += " " + std::to_string(h);
	return s.empty() ? " -" : s;
}

// One draw: followed and searched, to the stop and (b) over the whole session.
struct Draw {
	int seed = 0;
	Figures f[2][2]; // [whole][followed]
};

Draw runDraw(const Args &a, int seed)
{
	Draw d;
	d.seed = seed;
	const std::string dir = a.dir + "/seed" + std::to_string(seed) + "/video";
	const SequenceOptions o = sessionOptions(seed);
	if (!std::filesystem::exists(dir + "/truth.json")) {
		const auto t0 = std::chrono::steady_clock::now();
		const Sequence seq = renderSequence(dir, o);
		printf("draw %d: rendered %zu frames in %.1f s\n", seed, seq.frames.size(),
		       std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
	}
	const CameraModel truth = trueCamera();
	const auto holds = holdsOf(dir);
	for (int whole = a.wholeOnly ? 1 : 0; whole < 2; whole++)
		for (int followed = 1; followed >= 0; followed--) {
			const auto t0 = std::chrono::steady_clock::now();
			d.f[whole][followed] = figuresOf(runCalibd(dir, followed, whole), truth, holds);
			const Figures &f = d.f[whole][followed];
			printf("draw %d %-5s %-8s views %3d corners %5d error mean %.4f worst %.4f corners %.4f "
			       "uncertainty mean %.4f worst %.4f (%.0f s)\n",
			       seed, whole ? "whole" : "stop", followed ? "followed" : "searched", f.views, f.corners,
			       f.mean, f.worst, f.corner, f.uMean, f.uWorst,
			       std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
			fflush(stdout);
		}
	if (a.corners)
		for (int followed = 1; followed >= 0; followed--)
			printViewAccuracy(dir, followed);
	if (a.views)
		for (int whole = a.wholeOnly ? 1 : 0; whole < 2; whole++)
			printf("draw %d %s: holds only followed:%s; only searched:%s\n", seed, whole ? "whole" : "stop",
			       holdsText(d.f[whole][1].holds, d.f[whole][0].holds).c_str(),
			       holdsText(d.f[whole][0].holds, d.f[whole][1].holds).c_str());
	return d;
}

struct Stat {
	double mean = 0.0, sd = 0.0;
};

Stat statOf(const std::vector<double> &v)
{
	Stat s;
	if (v.empty())
		return s;
	for (double x : v)
		s.mean += x;
	s.mean /= v.size();
	for (double x : v)
		s.sd += (x - s.mean) * (x - s.mean);
	s.sd = v.size() > 1 ? std::sqrt(s.sd / (v.size() - 1)) : 0.0;
	return s;
}

// Means over the draws of each way, and the paired difference followed -
// searched with its standard error (sd / sqrt(draws)).
void printSummary(const std::vector<Draw> &draws, bool wholeOnly)
{
	struct Column {
		const char *name;
		double Figures::*field;
	};
	const Column cols[] = { { "error mean", &Figures::mean },
				{ "error worst", &Figures::worst },
				{ "error corners", &Figures::corner },
				{ "uncertainty mean", &Figures::uMean },
				{ "uncertainty worst", &Figures::uWorst } };
	for (int whole = wholeOnly ? 1 : 0; whole < 2; whole++) {
		printf("\n%s, %zu draws: followed / searched (mean +- sd), followed - searched (mean +- s.e.)\n",
		       whole ? "whole session" : "default stop", draws.size());
		std::vector<double> vf, vs, dv;
		for (const Draw &d : draws) {
			vf.push_back(d.f[whole][1].views);
			vs.push_back(d.f[whole][0].views);
			dv.push_back(vf.back() - vs.back());
		}
		auto line = [&](const char *name, const Stat &f, const Stat &s, const Stat &diff, int digits) {
			printf("  %-18s %.*f +- %.*f / %.*f +- %.*f   diff %+.*f +- %.*f\n", name, digits, f.mean,
			       digits, f.sd, digits, s.mean, digits, s.sd, digits, diff.mean, digits,
			       diff.sd / std::sqrt(static_cast<double>(draws.size())));
		};
		line("views", statOf(vf), statOf(vs), statOf(dv), 1);
		for (const Column &c : cols) {
			vf.clear(), vs.clear(), dv.clear();
			for (const Draw &d : draws) {
				vf.push_back(d.f[whole][1].*c.field);
				vs.push_back(d.f[whole][0].*c.field);
				dv.push_back(vf.back() - vs.back());
			}
			line(c.name, statOf(vf), statOf(vs), statOf(dv), 4);
		}
	}
}

} // namespace

int main(int argc, char **argv)
{
	Args a;
	if (!parseArgs(argc, argv, &a))
		return 2;
	std::vector<Draw> draws;
	for (int seed : a.seeds)
		draws.push_back(runDraw(a, seed));
	printSummary(draws, a.wholeOnly);
	std::error_code ec;
	if (!a.keep)
		std::filesystem::remove_all(a.dir, ec);
	return 0;
}
