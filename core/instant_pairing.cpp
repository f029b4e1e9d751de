#include "instant_pairing.h"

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

} // namespace calibd
