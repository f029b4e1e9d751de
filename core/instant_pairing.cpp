#include "instant_pairing.h"

#include <algorithm>
#include <cstdlib>
#include <map>

namespace calibd {

namespace {

// The frame of `stream` from `*next` on nearest to `t` within the tolerance; frames
// before it that can no longer pair (too early for this reference frame, so for
// every later one) are passed and counted. Advances *next past the frame taken.
std::optional<uint64_t> takeNearest(const std::vector<FrameStamp> &stream, size_t *next, int64_t t, int64_t tol,
				    uint64_t *unpaired)
{
	while (*next < stream.size() && stream[*next].timestampNs < t - tol) {
		++*next;
		++*unpaired;
	}
	std::optional<size_t> best;
	for (size_t k = *next; k < stream.size() && stream[k].timestampNs <= t + tol; ++k)
		if (!best || std::llabs(stream[k].timestampNs - t) < std::llabs(stream[*best].timestampNs - t))
			best = k;
	if (!best)
		return std::nullopt;
	*unpaired += *best - *next; // passed over for a nearer one
	*next = *best + 1;
	return stream[*best].index;
}

} // namespace

Pairing pairByTime(const std::vector<std::vector<FrameStamp>> &streams, int64_t toleranceNs)
{
	Pairing p;
	p.unpaired.assign(streams.size(), 0);
	if (streams.empty())
		return p;
	std::vector<size_t> next(streams.size(), 0);
	for (const FrameStamp &ref : streams[0]) {
		Instant in;
		in.timestampNs = ref.timestampNs;
		in.frames.assign(streams.size(), std::nullopt);
		in.frames[0] = ref.index;
		for (size_t c = 1; c < streams.size(); ++c)
			in.frames[c] = takeNearest(streams[c], &next[c], ref.timestampNs, toleranceNs, &p.unpaired[c]);
		p.instants.push_back(std::move(in));
	}
	for (size_t c = 1; c < streams.size(); ++c)
		p.unpaired[c] += streams[c].size() - next[c];
	return p;
}

Pairing pairByName(const std::vector<std::vector<std::string>> &names)
{
	Pairing p;
	p.unpaired.assign(names.size(), 0);
	if (names.empty())
		return p;
	std::vector<std::map<std::string, uint64_t>> byName(names.size());
	for (size_t c = 1; c < names.size(); ++c)
		for (size_t i = 0; i < names[c].size(); ++i)
			byName[c].emplace(names[c][i], i);
	for (size_t i = 0; i < names[0].size(); ++i) {
		Instant in;
		in.timestampNs = int64_t(i);
		in.frames.assign(names.size(), std::nullopt);
		in.frames[0] = i;
		for (size_t c = 1; c < names.size(); ++c)
			if (auto it = byName[c].find(names[0][i]); it != byName[c].end()) {
				in.frames[c] = it->second;
				byName[c].erase(it);
			}
		p.instants.push_back(std::move(in));
	}
	for (size_t c = 1; c < names.size(); ++c)
		p.unpaired[c] = byName[c].size();
	return p;
}

StreamPairer::StreamPairer(size_t cameras, int64_t toleranceNs, int64_t horizonNs)
	: unpaired_(cameras, 0), tolerance_(std::max<int64_t>(toleranceNs, 0)),
	  horizon_(std::max(horizonNs, tolerance_))
{
}

std::vector<StreamPairer::Group> StreamPairer::offer(int camera, int64_t timestampNs, uint64_t token)
{
	if (camera < 0 || size_t(camera) >= unpaired_.size())
		return {};
	const Offered f{ camera, timestampNs, token };
	auto at = std::upper_bound(pending_.begin(), pending_.end(), timestampNs,
				   [](int64_t t, const Offered &o) { return t < o.timestampNs; });
	pending_.insert(at, f);
	newest_ = std::max(newest_, timestampNs);
	return finish(newest_ - horizon_);
}

std::vector<StreamPairer::Group> StreamPairer::flush()
{
	return finish(INT64_MAX);
}

// The oldest pending frame starts an instant: with it, each other camera's
// pending frame nearest to it within the tolerance. Repeated while the oldest
// is final (before `before`).
std::vector<StreamPairer::Group> StreamPairer::finish(int64_t before)
{
	std::vector<Group> out;
	while (!pending_.empty() && pending_.front().timestampNs < before) {
		const Offered first = pending_.front();
		pending_.pop_front();
		std::vector<std::optional<size_t>> best(unpaired_.size());
		for (size_t k = 0; k < pending_.size() && pending_[k].timestampNs <= first.timestampNs + tolerance_; ++k) {
			const Offered &o = pending_[k];
			if (o.camera == first.camera)
				continue;
			auto &b = best[size_t(o.camera)];
			if (!b || std::llabs(o.timestampNs - first.timestampNs) <
					  std::llabs(pending_[*b].timestampNs - first.timestampNs))
				b = k;
		}
		Group g{ first };
		std::vector<size_t> taken;
		for (const auto &b : best)
			if (b) {
				g.push_back(pending_[*b]);
				taken.push_back(*b);
			}
		std::sort(taken.rbegin(), taken.rend());
		for (size_t k : taken)
			pending_.erase(pending_.begin() + long(k));
		if (g.size() < 2) {
			unpaired_[size_t(first.camera)]++;
			int64_t miss = -1;
			for (const Offered &o : pending_)
				if (o.camera != first.camera && (miss < 0 || o.timestampNs - first.timestampNs < miss))
					miss = o.timestampNs - first.timestampNs; // pending is in time order: later frames
			if (miss >= 0)
				lastMissNs_ = miss;
			continue;
		}
		std::sort(g.begin(), g.end(), [](const Offered &a, const Offered &b) { return a.camera < b.camera; });
		out.push_back(std::move(g));
	}
	return out;
}

} // namespace calibd
