#include "view_journal.h"

#include <algorithm>
#include <array>
#include <cerrno>
#include <cfloat>
#include <cmath>
#include <cstring>
#include <optional>
#include <fcntl.h>
#include <sys/file.h>
#include <sys/stat.h>
#include <unistd.h>

#include <nlohmann/json.hpp>

// On-disk layout:
//   header  "CALIBDJ1" (8 bytes)
//   record  u32 LE payload length | u32 LE CRC-32 (IEEE) of the payload | payload
// A payload is one compact JSON object with a "t" key: "view", "discard" or "reset".
// Corner coordinates are stored as JSON numbers converted from float; the shortest
// round-trip representation of the double makes float -> text -> float exact.

namespace calibd {

namespace {

constexpr std::string_view kMagic = "CALIBDJ1";
constexpr size_t kHeaderBytes = 8;
constexpr size_t kMaxCorners = 100000;
constexpr size_t kMaxString = 4096;
constexpr size_t kMaxFileBytes = size_t(512) << 20;

const std::array<uint32_t, 256> &crcTable()
{
	static const std::array<uint32_t, 256> table = [] {
		std::array<uint32_t, 256> t{};
		for (uint32_t i = 0; i < 256; ++i) {
			uint32_t c = i;
			for (int k = 0; k < 8; ++k)
				c = (c & 1) ? 0xedb88320u ^ (c >> 1) : c >> 1;
			t[i] = c;
		}
		return t;
	}();
	return table;
}

uint32_t crc32(std::string_view data)
{
	const auto &t = crcTable();
	uint32_t c = 0xffffffffu;
	for (unsigned char b : data)
		c = t[(c ^ b) & 0xff] ^ (c >> 8);
	return c ^ 0xffffffffu;
}

uint32_t readLe32(const char *p)
{
	const auto *u = reinterpret_cast<const unsigned char *>(p);
	return uint32_t(u[0]) | uint32_t(u[1]) << 8 | uint32_t(u[2]) << 16 | uint32_t(u[3]) << 24;
}

void writeLe32(char *p, uint32_t v)
{
	for (int i = 0; i < 4; ++i)
		p[i] = char((v >> (8 * i)) & 0xff);
}

int errnoFail(std::string *error, const std::string &what, const std::string &path)
{
	const int err = errno;
	if (error)
		*error = what + " '" + path + "': " + std::strerror(err);
	return -err;
}

bool getString(const nlohmann::json &j, const char *key, std::string *out)
{
	auto it = j.find(key);
	if (it == j.end())
		return true; // optional
	if (!it->is_string() || it->get_ref<const std::string &>().size() > kMaxString)
		return false;
	*out = it->get<std::string>();
	return true;
}

bool getUnsigned(const nlohmann::json &j, const char *key, uint64_t *out, bool required)
{
	auto it = j.find(key);
	if (it == j.end())
		return !required;
	if (!it->is_number_unsigned())
		return false;
	*out = it->get<uint64_t>();
	return true;
}

bool getSigned(const nlohmann::json &j, const char *key, int64_t *out)
{
	auto it = j.find(key);
	if (it == j.end())
		return true;
	if (it->is_number_unsigned()) {
		const uint64_t u = it->get<uint64_t>();
		if (u > uint64_t(INT64_MAX))
			return false;
		*out = int64_t(u);
		return true;
	}
	if (!it->is_number_integer())
		return false;
	*out = it->get<int64_t>();
	return true;
}

// "k": the corners' board point ids (a partial view); absent in a whole view
// and in journals written before partial views: all corners in board order.
bool parseCornerIds(const nlohmann::json &j, View *v)
{
	v->ids.clear();
	auto k = j.find("k");
	if (k == j.end())
		return true;
	if (!k->is_array() || k->size() != v->corners.size())
		return false;
	v->ids.reserve(k->size());
	for (const auto &id : *k) {
		if (!id.is_number_integer() || id.get<int64_t>() < 0 || id.get<int64_t>() > int64_t(kMaxCorners) ||
		    (!v->ids.empty() && id.get<int64_t>() <= v->ids.back()))
			return false;
		v->ids.push_back(static_cast<int>(id.get<int64_t>()));
	}
	return true;
}

// "s": each corner's covariance (xx, xy, yy), px^2; absent when the detection
// measured none, and in journals written before it was kept.
bool parseCornerCovariance(const nlohmann::json &j, View *v)
{
	v->cornerCovariance.clear();
	auto s = j.find("s");
	if (s == j.end())
		return true;
	if (!s->is_array() || s->size() != 3 * v->corners.size())
		return false;
	v->cornerCovariance.reserve(v->corners.size());
	for (size_t i = 0; i < s->size(); i += 3) {
		cv::Vec3f c;
		for (int k = 0; k < 3; ++k) {
			const auto &x = (*s)[i + size_t(k)];
			if (!x.is_number() || !std::isfinite(x.get<double>()) || std::fabs(x.get<double>()) > FLT_MAX)
				return false;
			c[k] = float(x.get<double>());
		}
		v->cornerCovariance.push_back(c);
	}
	return true;
}

bool parseView(const nlohmann::json &j, View *v)
{
	uint64_t id = 0, seq = 0, w = 0, h = 0;
	if (!getUnsigned(j, "id", &id, true) || !getUnsigned(j, "seq", &seq, false) ||
	    !getUnsigned(j, "w", &w, true) || !getUnsigned(j, "h", &h, true))
		return false;
	if (w == 0 || h == 0 || w > 65536 || h > 65536)
		return false;
	v->id = id;
	v->sequence = seq;
	v->imageSize = cv::Size(int(w), int(h));
	if (!getSigned(j, "ts", &v->timestampNs) || !getSigned(j, "at", &v->acceptedUnixMs) ||
	    !getString(j, "frame", &v->frameName) || !getString(j, "reason", &v->reason))
		return false;

	auto gain = j.find("gain");
	if (gain != j.end()) {
		if (gain->is_number())
			v->gain = gain->get<double>();
		else if (!gain->is_null())
			return false;
	}
	auto held = j.find("held");
	if (held != j.end()) {
		if (!held->is_boolean())
			return false;
		v->heldOut = held->get<bool>();
	}

	auto frames = j.find("n");
	if (frames != j.end()) {
		if (!frames->is_number_integer() || frames->get<int64_t>() < 1 || frames->get<int64_t>() > 1000000)
			return false;
		v->frames = static_cast<int>(frames->get<int64_t>());
	}

	auto c = j.find("c");
	if (c == j.end() || !c->is_array() || c->size() % 2 != 0 || c->empty() || c->size() > 2 * kMaxCorners)
		return false;
	v->corners.clear();
	v->corners.reserve(c->size() / 2);
	for (size_t i = 0; i < c->size(); i += 2) {
		const auto &x = (*c)[i];
		const auto &y = (*c)[i + 1];
		if (!x.is_number() || !y.is_number())
			return false;
		const double dx = x.get<double>(), dy = y.get<double>();
		if (!std::isfinite(dx) || !std::isfinite(dy) || std::fabs(dx) > FLT_MAX || std::fabs(dy) > FLT_MAX)
			return false;
		v->corners.emplace_back(float(dx), float(dy));
	}
	return parseCornerIds(j, v) && parseCornerCovariance(j, v);
}

std::string viewPayload(const View &v)
{
	nlohmann::json c = nlohmann::json::array();
	for (const auto &p : v.corners) {
		c.push_back(double(p.x));
		c.push_back(double(p.y));
	}
	nlohmann::json j = {
		{ "t", "view" }, { "id", v.id }, { "frame", v.frameName }, { "seq", v.sequence },
		{ "ts", v.timestampNs }, { "at", v.acceptedUnixMs }, { "w", v.imageSize.width },
		{ "h", v.imageSize.height }, { "reason", v.reason }, { "held", v.heldOut }, { "c", std::move(c) },
	};
	if (v.frames > 1)
		j["n"] = v.frames;
	if (!v.ids.empty())
		j["k"] = v.ids;
	if (!v.cornerCovariance.empty() && v.cornerCovariance.size() == v.corners.size()) {
		nlohmann::json s = nlohmann::json::array();
		for (const cv::Vec3f &c : v.cornerCovariance)
			for (int k = 0; k < 3; ++k)
				s.push_back(std::isfinite(c[k]) ? double(c[k]) : 0.0);
		j["s"] = std::move(s);
	}
	if (std::isfinite(v.gain))
		j["gain"] = v.gain;
	else
		j["gain"] = nullptr;
	return j.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
}

void appendWarning(ViewJournal::LoadReport *r, const std::string &w)
{
	if (!r->warning.empty())
		r->warning += "; ";
	r->warning += w;
}

bool allZero(std::string_view s)
{
	return std::all_of(s.begin(), s.end(), [](char c) { return c == 0; });
}

// True when `data` starts with a good header; otherwise says what it is.
bool checkHeader(std::string_view data, ViewJournal::LoadReport *r)
{
	if (data.size() >= kHeaderBytes && data.substr(0, kHeaderBytes) == kMagic)
		return true;
	if (data.size() < kHeaderBytes && kMagic.substr(0, data.size()) == data) {
		if (!data.empty()) {
			r->tornTail = true;
			appendWarning(r, "torn journal header dropped");
		}
	} else {
		r->corrupt = true;
		appendWarning(r, "not a view journal (bad header)");
	}
	return false;
}

// The payload of the record at *pos when its framing and checksum are good
// (*pos then moves past it); nothing, with the reason in *r, where the replay
// must stop.
std::optional<std::string_view> nextRecord(std::string_view data, size_t *pos, ViewJournal::LoadReport *r)
{
	const size_t at = *pos;
	const size_t remaining = data.size() - at;
	if (remaining < 8) {
		r->tornTail = true;
		appendWarning(r, "torn record header at offset " + std::to_string(at) + " dropped");
		return std::nullopt;
	}
	const uint32_t len = readLe32(data.data() + at);
	const uint32_t crc = readLe32(data.data() + at + 4);
	const size_t body = remaining - 8;
	if (len == 0 && allZero(data.substr(at))) {
		r->tornTail = true;
		appendWarning(r, "zero-filled tail at offset " + std::to_string(at) + " dropped");
		return std::nullopt;
	}
	if (len > body) {
		r->tornTail = true;
		appendWarning(r, "torn record at offset " + std::to_string(at) + " dropped (" + std::to_string(body) +
					 " of " + std::to_string(len) + " bytes)");
		return std::nullopt;
	}
	if (len == 0 || len > ViewJournal::kMaxRecordBytes || crc32(data.substr(at + 8, len)) != crc) {
		if (len == body) {
			r->tornTail = true;
			appendWarning(r, "corrupt last record at offset " + std::to_string(at) + " dropped");
		} else {
			r->corrupt = true;
			appendWarning(r, "corrupt record at offset " + std::to_string(at) + "; it and the " +
						 std::to_string(body - len) + " bytes after it were dropped");
		}
		return std::nullopt;
	}
	*pos = at + 8 + len;
	return data.substr(at + 8, len);
}

// Applies one well-framed record to *views. False when its payload cannot be
// used (the replay skips it and carries on).
bool applyRecord(std::string_view payload, std::vector<View> *views, ViewJournal::LoadReport *r)
{
	nlohmann::json j;
	if (payload.front() == '{')
		j = nlohmann::json::parse(payload.begin(), payload.end(), nullptr, false);
	const nlohmann::json *type = j.is_object() && j.contains("t") ? &j["t"] : nullptr;
	if (!type || !type->is_string())
		return false;
	const std::string &t = type->get_ref<const std::string &>();
	if (t == "view") {
		View v;
		if (!parseView(j, &v))
			return false;
		r->lastViewId = std::max(r->lastViewId, v.id);
		auto same = std::find_if(views->begin(), views->end(), [&](const View &o) { return o.id == v.id; });
		if (same != views->end())
			*same = std::move(v);
		else
			views->push_back(std::move(v));
	} else if (t == "discard") {
		uint64_t id = 0;
		if (!getUnsigned(j, "id", &id, true))
			return false;
		std::erase_if(*views, [&](const View &o) { return o.id == id; });
	} else if (t == "reset") {
		views->clear();
	} else {
		return false;
	}
	return true;
}

} // namespace

std::vector<View> ViewJournal::replay(std::string_view data, LoadReport *report)
{
	LoadReport local;
	LoadReport &r = report ? *report : local;
	r = LoadReport{};
	std::vector<View> views;
	if (!checkHeader(data, &r))
		return views;

	size_t pos = kHeaderBytes;
	r.goodBytes = pos;
	size_t skipped = 0;
	while (pos < data.size()) {
		const auto payload = nextRecord(data, &pos, &r);
		if (!payload)
			break;
		// Framing and checksum are good from here on: a payload we cannot use is
		// skipped and the replay carries on with the next record.
		r.goodBytes = pos;
		r.records++;
		if (!applyRecord(*payload, &views, &r))
			skipped++;
	}
	if (skipped)
		appendWarning(&r, std::to_string(skipped) + " unreadable record(s) skipped");
	return views;
}

ViewJournal::ViewJournal(Key, std::string path, int fd)
	: path_(std::move(path)), fd_(fd)
{
}

ViewJournal::~ViewJournal() = default;

namespace {

// Takes the journal's exclusive lock: one process per journal.
bool lockJournal(int fd, const std::string &path, std::string *error)
{
	if (flock(fd, LOCK_EX | LOCK_NB) == 0)
		return true;
	if (errno == EWOULDBLOCK) {
		if (error)
			*error = "view journal '" + path + "' is in use by another process";
	} else {
		errnoFail(error, "cannot lock view journal", path);
	}
	return false;
}

// Reads the whole journal (at most kMaxFileBytes) into *data.
bool readJournal(int fd, const std::string &path, std::string *data, std::string *error)
{
	struct stat st {};
	if (fstat(fd, &st) < 0) {
		errnoFail(error, "cannot stat view journal", path);
		return false;
	}
	if (size_t(st.st_size) > kMaxFileBytes) {
		if (error)
			*error = "view journal '" + path + "' is implausibly large (" + std::to_string(st.st_size) +
				 " bytes)";
		return false;
	}
	data->assign(size_t(st.st_size), '\0');
	size_t got = 0;
	while (got < data->size()) {
		const ssize_t n = pread(fd, data->data() + got, data->size() - got, off_t(got));
		if (n < 0 && errno == EINTR)
			continue;
		if (n < 0) {
			errnoFail(error, "cannot read view journal", path);
			return false;
		}
		if (n == 0)
			break;
		got += size_t(n);
	}
	data->resize(got);
	return true;
}

// Keeps a corrupt journal's bytes in PATH.corrupt for a post-mortem (best effort).
void saveCorruptCopy(const std::string &path, const std::string &data, ViewJournal::LoadReport *r)
{
	const std::string aside = path + ".corrupt";
	const int afd = ::open(aside.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0640);
	if (afd < 0)
		return;
	size_t off = 0;
	while (off < data.size()) {
		const ssize_t n = ::write(afd, data.data() + off, data.size() - off);
		if (n < 0 && errno == EINTR)
			continue;
		if (n <= 0)
			break;
		off += size_t(n);
	}
	fsync(afd);
	::close(afd);
	appendWarning(r, "the original was copied to '" + aside + "'");
}

// Cuts the journal back to its good records, writes the header to an empty
// one, and syncs it.
bool repairJournal(int fd, const std::string &path, const std::string &data, ViewJournal::LoadReport *r,
		   std::string *error)
{
	if (r->goodBytes < data.size()) {
		if (r->corrupt)
			saveCorruptCopy(path, data, r);
		if (ftruncate(fd, off_t(r->goodBytes)) < 0) {
			errnoFail(error, "cannot truncate view journal", path);
			return false;
		}
	}
	if (r->goodBytes == 0) {
		const ssize_t n = ::write(fd, kMagic.data(), kMagic.size());
		if (n != ssize_t(kMagic.size())) {
			if (n >= 0)
				errno = EIO;
			errnoFail(error, "cannot write view journal header", path);
			return false;
		}
	}
	if (fdatasync(fd) < 0) {
		errnoFail(error, "cannot sync view journal", path);
		return false;
	}
	return true;
}

} // namespace

std::unique_ptr<ViewJournal> ViewJournal::open(const std::string &path, std::vector<View> *views,
					       LoadReport *report, std::string *error)
{
	LoadReport local;
	LoadReport &r = report ? *report : local;
	r = LoadReport{};

	const int fd = ::open(path.c_str(), O_RDWR | O_CREAT | O_APPEND | O_CLOEXEC, 0640);
	if (fd < 0) {
		errnoFail(error, "cannot open view journal", path);
		return nullptr;
	}
	auto journal = std::make_unique<ViewJournal>(Key(), path, fd);
	std::string data;
	if (!lockJournal(fd, path, error) || !readJournal(fd, path, &data, error))
		return nullptr;
	std::vector<View> loaded = replay(data, &r);
	if (!repairJournal(fd, path, data, &r, error))
		return nullptr;
	if (views)
		*views = std::move(loaded);
	return journal;
}

int ViewJournal::appendRecord(const std::string &payload, std::string *error)
{
	if (payload.empty() || payload.size() > kMaxRecordBytes) {
		if (error)
			*error = "view journal record of " + std::to_string(payload.size()) + " bytes is out of range";
		return -EINVAL;
	}
	std::string rec(8, '\0');
	writeLe32(rec.data(), uint32_t(payload.size()));
	writeLe32(rec.data() + 4, crc32(payload));
	rec += payload;

	if (!fd_) {
		if (error)
			*error = "view journal '" + path_ + "' is not open";
		return -EBADF;
	}
	const off_t before = lseek(fd_.get(), 0, SEEK_END);
	size_t off = 0;
	while (off < rec.size()) {
		const ssize_t n = ::write(fd_.get(), rec.data() + off, rec.size() - off);
		if (n < 0 && errno == EINTR)
			continue;
		if (n <= 0) {
			if (n == 0)
				errno = EIO;
			const int ret = errnoFail(error, "cannot append to view journal", path_);
			// Take the partial record back out so later appends stay readable.
			if (before >= 0 && ftruncate(fd_.get(), before) < 0) {
				// Nothing more to do: replay drops the torn record.
			}
			return ret;
		}
		off += size_t(n);
	}
	if ((sync_ ? sync_(fd_.get()) : fdatasync(fd_.get())) < 0)
		return errnoFail(error, "cannot sync view journal", path_);
	return 0;
}

int ViewJournal::appendView(const View &view, std::string *error)
{
	if (view.corners.empty() || view.corners.size() > kMaxCorners || view.imageSize.width <= 0 ||
	    view.imageSize.height <= 0 || view.imageSize.width > 65536 || view.imageSize.height > 65536) {
		if (error)
			*error = "view " + std::to_string(view.id) + " has no corners or a bad image size";
		return -EINVAL;
	}
	if (!view.ids.empty() && view.ids.size() != view.corners.size()) {
		if (error)
			*error = "view " + std::to_string(view.id) + " has " + std::to_string(view.corners.size()) +
				 " corners but " + std::to_string(view.ids.size()) + " corner ids";
		return -EINVAL;
	}
	for (const auto &p : view.corners) {
		if (!std::isfinite(p.x) || !std::isfinite(p.y)) {
			if (error)
				*error = "view " + std::to_string(view.id) + " has a non-finite corner";
			return -EINVAL;
		}
	}
	return appendRecord(viewPayload(view), error);
}

int ViewJournal::appendDiscard(uint64_t viewId, std::string *error)
{
	return appendRecord(nlohmann::json{ { "t", "discard" }, { "id", viewId } }.dump(), error);
}

int ViewJournal::appendReset(std::string *error)
{
	return appendRecord(nlohmann::json{ { "t", "reset" } }.dump(), error);
}

} // namespace calibd
