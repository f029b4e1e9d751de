#include <random>

#include <gtest/gtest.h>

#include "protocol.h"

using namespace calibd::protocol;

namespace {

nlohmann::json refused(const std::string &line)
{
	Request req;
	nlohmann::json reply;
	EXPECT_FALSE(parseRequest(line, &req, &reply)) << line;
	EXPECT_EQ(reply.value("v", 0), 1);
	EXPECT_EQ(reply.value("ok", true), false);
	return reply;
}

std::string codeOf(const nlohmann::json &reply)
{
	return reply.contains("error") ? reply["error"].value("code", "") : "";
}

} // namespace

TEST(Protocol, ParsesAValidRequest)
{
	Request req;
	nlohmann::json reply;
	ASSERT_TRUE(parseRequest(R"({"v":1,"cmd":"discard","camera":"left","id":"a7","view":3})", &req, &reply));
	EXPECT_EQ(req.cmd, "discard");
	EXPECT_EQ(req.camera, "left");
	EXPECT_EQ(req.id, "a7");
	EXPECT_EQ(req.body["view"], 3);
	ASSERT_TRUE(parseRequest(R"({"v":1,"cmd":"status"})", &req, &reply));
	EXPECT_TRUE(req.camera.empty());
	EXPECT_TRUE(req.id.is_null());
}

TEST(Protocol, RefusesWithTheRightCode)
{
	EXPECT_EQ(codeOf(refused("not json")), code::kBadJson);
	EXPECT_EQ(codeOf(refused("[1,2]")), code::kBadJson);
	EXPECT_EQ(codeOf(refused(R"({"cmd":"status"})")), code::kBadVersion);
	EXPECT_EQ(codeOf(refused(R"({"v":2,"cmd":"status"})")), code::kBadVersion);
	EXPECT_EQ(codeOf(refused(R"({"v":1})")), code::kBadRequest);
	EXPECT_EQ(codeOf(refused(R"({"v":1,"cmd":5})")), code::kBadRequest);
	EXPECT_EQ(codeOf(refused(R"({"v":1,"cmd":"explode"})")), code::kUnknownCommand);
	EXPECT_EQ(codeOf(refused(R"({"v":1,"cmd":"status","camera":7})")), code::kBadRequest);
	EXPECT_EQ(codeOf(refused(R"({"v":1,"cmd":"status","id":{"x":1}})")), code::kBadRequest);
	// The id is echoed even when the request is refused, once it could be read.
	EXPECT_EQ(refused(R"({"v":1,"cmd":"explode","id":42})")["id"], 42);
}

TEST(Protocol, EncodedLinesAreOneLineAndSurviveBadUtf8)
{
	nlohmann::json j = okReply(3);
	j["text"] = std::string("a\nb\xff\xfe");
	const std::string line = encodeLine(j);
	EXPECT_EQ(line.find('\n'), line.size() - 1);
	auto back = nlohmann::json::parse(line);
	EXPECT_EQ(back["v"], 1);
	EXPECT_EQ(back["id"], 3);
}

TEST(Protocol, LineReaderSplitsAndLimits)
{
	LineReader r(16);
	std::string line;
	r.append("{\"a\":1}\n{\"b\"");
	ASSERT_EQ(r.next(&line), LineReader::Result::Line);
	EXPECT_EQ(line, "{\"a\":1}");
	EXPECT_EQ(r.next(&line), LineReader::Result::NeedMore);
	r.append(":2}\r\n");
	ASSERT_EQ(r.next(&line), LineReader::Result::Line);
	EXPECT_EQ(line, "{\"b\":2}");
	r.append(std::string(17, 'x'));
	EXPECT_EQ(r.next(&line), LineReader::Result::TooLong);

	LineReader r2(16);
	r2.append(std::string(20, 'y') + "\n");
	EXPECT_EQ(r2.next(&line), LineReader::Result::TooLong);
}

TEST(Protocol, Base64RoundTrip)
{
	std::mt19937 rng(1);
	for (size_t n = 0; n < 70; ++n) {
		std::vector<uint8_t> data(n);
		for (auto &b : data)
			b = uint8_t(rng());
		const std::string enc = base64Encode(data.data(), data.size());
		EXPECT_EQ(enc.size() % 4, 0u);
		auto dec = base64Decode(enc);
		ASSERT_TRUE(dec) << n;
		EXPECT_EQ(*dec, data);
	}
	EXPECT_FALSE(base64Decode("abc"));
	EXPECT_FALSE(base64Decode("ab=c"));
	EXPECT_FALSE(base64Decode("a*cd"));
}

TEST(Protocol, EveryCommandIsKnown)
{
	for (const char *c : kCommands) {
		Request req;
		nlohmann::json reply;
		EXPECT_TRUE(parseRequest(encodeLine(makeRequest(c, "x")).substr(0, encodeLine(makeRequest(c, "x")).size() - 1),
					 &req, &reply))
			<< c;
	}
}
