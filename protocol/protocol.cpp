#include "protocol.h"

#include <algorithm>

namespace calibd::protocol {

namespace {

constexpr bool tableInEnumOrder()
{
	for (size_t i = 0; i < kCommands.size(); ++i)
		if (kCommands[i].command != Command(i))
			return false;
	return true;
}
static_assert(tableInEnumOrder(), "kCommands must list the commands in the order of enum Command");

} // namespace

const CommandSpec *findCommand(std::string_view name)
{
	const auto it = std::find_if(kCommands.begin(), kCommands.end(),
				     [&](const CommandSpec &c) { return name == c.name; });
	return it == kCommands.end() ? nullptr : &*it;
}

const CommandSpec &commandSpec(Command command)
{
	return kCommands[size_t(command)];
}

bool isKnownCommand(std::string_view cmd)
{
	return findCommand(cmd) != nullptr;
}

bool parseRequest(std::string_view line, Request *request, nlohmann::json *reply)
{
	nlohmann::json j = nlohmann::json::parse(line.begin(), line.end(), nullptr, false);
	if (j.is_discarded() || !j.is_object()) {
		*reply = errorReply(code::kBadJson, j.is_discarded() ? "the line is not valid JSON"
									  : "a request must be a JSON object");
		return false;
	}
	nlohmann::json id;
	if (auto it = j.find("id"); it != j.end()) {
		if (!it->is_primitive()) {
			*reply = errorReply(code::kBadRequest, "\"id\" must be a string, number, boolean or null");
			return false;
		}
		id = *it;
	}
	auto v = j.find("v");
	if (v == j.end() || !v->is_number_integer() || v->get<int64_t>() != kVersion) {
		*reply = errorReply(code::kBadVersion,
					 "every message must carry \"v\": " + std::to_string(kVersion), id);
		return false;
	}
	auto cmd = j.find("cmd");
	if (cmd == j.end() || !cmd->is_string()) {
		*reply = errorReply(code::kBadRequest, "\"cmd\" (a string) is required", id);
		return false;
	}
	const std::string &name = cmd->get_ref<const std::string &>();
	const CommandSpec *spec = findCommand(name);
	if (!spec) {
		std::string known;
		for (const CommandSpec &c : kCommands)
			known += (known.empty() ? "" : ", ") + std::string(c.name);
		*reply = errorReply(code::kUnknownCommand,
					 "unknown command '" + name.substr(0, 64) + "' (known: " + known + ")", id);
		return false;
	}
	std::string camera;
	if (auto it = j.find("camera"); it != j.end() && !it->is_null()) {
		if (!it->is_string()) {
			*reply = errorReply(code::kBadRequest, "\"camera\" must be a string", id);
			return false;
		}
		camera = it->get<std::string>();
	}
	request->command = spec->command;
	request->cmd = name;
	request->camera = std::move(camera);
	request->id = std::move(id);
	request->body = std::move(j);
	return true;
}

void stamp(nlohmann::json *message, const nlohmann::json &id)
{
	(*message)["v"] = kVersion;
	if (!id.is_null())
		(*message)["id"] = id;
}

nlohmann::json makeRequest(const std::string &cmd, const std::string &camera)
{
	nlohmann::json j = { { "cmd", cmd } };
	stamp(&j);
	if (!camera.empty())
		j["camera"] = camera;
	return j;
}

nlohmann::json makeRequest(Command command, const std::string &camera)
{
	return makeRequest(commandSpec(command).name, camera);
}

nlohmann::json okReply(const nlohmann::json &id)
{
	nlohmann::json j = { { "ok", true } };
	stamp(&j, id);
	return j;
}

nlohmann::json errorReply(const char *errorCode, const std::string &message, const nlohmann::json &id)
{
	nlohmann::json j = { { "ok", false }, { "error", { { "code", errorCode }, { "message", message } } } };
	stamp(&j, id);
	return j;
}

nlohmann::json makeEvent(const std::string &event)
{
	nlohmann::json j = { { "event", event } };
	stamp(&j);
	return j;
}

std::string encodeLine(const nlohmann::json &message)
{
	std::string s = message.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
	s += '\n';
	return s;
}

bool validMessage(const nlohmann::json &message, std::string *error)
{
	if (!message.is_object()) {
		*error = "the daemon sent something that is not a JSON object";
		return false;
	}
	auto v = message.find("v");
	if (v == message.end() || !v->is_number_integer() || v->get<int64_t>() != kVersion) {
		*error = "the daemon speaks another protocol version (expected \"v\": " + std::to_string(kVersion) + ")";
		return false;
	}
	return true;
}

LineReader::Result LineReader::next(std::string *line)
{
	const size_t nl = buffer_.find('\n', start_);
	if (nl == std::string::npos) {
		if (buffer_.size() - start_ > max_)
			return Result::TooLong;
		// Compact once the consumed prefix dominates.
		if (start_ > 0 && start_ >= buffer_.size() / 2) {
			buffer_.erase(0, start_);
			start_ = 0;
		}
		return Result::NeedMore;
	}
	if (nl - start_ > max_)
		return Result::TooLong;
	size_t end = nl;
	if (end > start_ && buffer_[end - 1] == '\r')
		end--;
	line->assign(buffer_, start_, end - start_);
	start_ = nl + 1;
	if (start_ == buffer_.size()) {
		buffer_.clear();
		start_ = 0;
	}
	return Result::Line;
}

namespace {
constexpr char kB64[] = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
}

std::string base64Encode(const uint8_t *data, size_t size)
{
	std::string out;
	out.reserve((size + 2) / 3 * 4);
	size_t i = 0;
	for (; i + 2 < size; i += 3) {
		const uint32_t n = uint32_t(data[i]) << 16 | uint32_t(data[i + 1]) << 8 | data[i + 2];
		out += kB64[n >> 18];
		out += kB64[(n >> 12) & 63];
		out += kB64[(n >> 6) & 63];
		out += kB64[n & 63];
	}
	if (i < size) {
		uint32_t n = uint32_t(data[i]) << 16;
		if (i + 1 < size)
			n |= uint32_t(data[i + 1]) << 8;
		out += kB64[n >> 18];
		out += kB64[(n >> 12) & 63];
		out += i + 1 < size ? kB64[(n >> 6) & 63] : '=';
		out += '=';
	}
	return out;
}

std::optional<std::vector<uint8_t>> base64Decode(std::string_view text)
{
	auto value = [](char c) -> int {
		if (c >= 'A' && c <= 'Z')
			return c - 'A';
		if (c >= 'a' && c <= 'z')
			return c - 'a' + 26;
		if (c >= '0' && c <= '9')
			return c - '0' + 52;
		if (c == '+')
			return 62;
		if (c == '/')
			return 63;
		return -1;
	};
	if (text.size() % 4 != 0)
		return std::nullopt;
	std::vector<uint8_t> out;
	out.reserve(text.size() / 4 * 3);
	for (size_t i = 0; i < text.size(); i += 4) {
		int v[4];
		int pad = 0;
		for (int k = 0; k < 4; ++k) {
			const char c = text[i + k];
			if (c == '=' && i + 4 == text.size() && k >= 2) {
				v[k] = 0;
				pad++;
				continue;
			}
			if (pad)
				return std::nullopt; // data after padding
			v[k] = value(c);
			if (v[k] < 0)
				return std::nullopt;
		}
		const uint32_t n = uint32_t(v[0]) << 18 | uint32_t(v[1]) << 12 | uint32_t(v[2]) << 6 | uint32_t(v[3]);
		out.push_back(uint8_t(n >> 16));
		if (pad < 2)
			out.push_back(uint8_t((n >> 8) & 0xff));
		if (pad < 1)
			out.push_back(uint8_t(n & 0xff));
	}
	return out;
}

} // namespace calibd::protocol
