#include <gtest/gtest.h>

#include "uri_query.h"

using namespace calibd;

TEST(UriQuery, SplitsDecodesAndSkipsEmptyItems)
{
	std::vector<std::pair<std::string, std::string>> items;
	std::string err;
	ASSERT_TRUE(parseUriQuery("width=1280&&format=YUYV&name=a%20b", &items, &err)) << err;
	ASSERT_EQ(items.size(), 3u);
	EXPECT_EQ(items[0], std::make_pair(std::string("width"), std::string("1280")));
	EXPECT_EQ(items[1].second, "YUYV");
	EXPECT_EQ(items[2].second, "a b");
	ASSERT_TRUE(parseUriQuery("", &items, &err));
	EXPECT_TRUE(items.empty());
}

TEST(UriQuery, RefusesItemsThatAreNotKeyValue)
{
	std::vector<std::pair<std::string, std::string>> items;
	std::string err;
	EXPECT_FALSE(parseUriQuery("width=1&loop", &items, &err));
	EXPECT_NE(err.find("'loop'"), std::string::npos) << err;
	EXPECT_FALSE(parseUriQuery("=5", &items, &err));
	EXPECT_EQ(percentDecode("100%"), "100%");
}
