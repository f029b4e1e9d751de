#include <filesystem>
#include <fstream>
#include <iterator>
#include <unistd.h>

#include <gtest/gtest.h>

#include "atomic_file.h"

namespace fs = std::filesystem;
using namespace calibd;

namespace {

class AtomicFile : public ::testing::Test {
protected:
	void SetUp() override
	{
		dir_ = fs::temp_directory_path() / ("calibd-atomic-" + std::to_string(::getpid()));
		fs::remove_all(dir_);
		fs::create_directories(dir_);
	}
	void TearDown() override { fs::remove_all(dir_); }

	static std::string read(const fs::path &p)
	{
		std::ifstream in(p);
		return { std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>() };
	}
	size_t entries() const { return static_cast<size_t>(std::distance(fs::directory_iterator(dir_), {})); }

	fs::path dir_;
};

TEST_F(AtomicFile, ReplacesTheFileAndLeavesNoTemporary)
{
	const fs::path p = dir_ / "cam.yaml";
	std::string err;
	ASSERT_EQ(writeFileAtomic(p.string(), "old\n", &err), 0) << err;
	ASSERT_EQ(writeFileAtomic(p.string(), "new contents\n", &err), 0) << err;
	EXPECT_EQ(read(p), "new contents\n");
	EXPECT_EQ(entries(), 1u);
}

TEST_F(AtomicFile, FailureNamesThePathAndWritesNothing)
{
	const fs::path p = dir_ / "missing" / "cam.yaml";
	std::string err;
	EXPECT_LT(writeFileAtomic(p.string(), "x", &err), 0);
	EXPECT_NE(err.find(p.string()), std::string::npos) << err;
	EXPECT_FALSE(fs::exists(dir_ / "missing"));
}

TEST_F(AtomicFile, StaleTemporariesOfThatFileOnlyAreRemoved)
{
	const fs::path p = dir_ / "cam.yaml";
	std::ofstream(p) << "keep";
	std::ofstream(dir_ / "cam.yaml.tmp.Ab12Cd") << "torn";
	std::ofstream(dir_ / "cam.yaml.tmp.xyz") << "not ours: wrong suffix length";
	std::ofstream(dir_ / "other.yaml.tmp.Ab12Cd") << "another file's";
	EXPECT_EQ(removeStaleTemporaries(p.string()), 1);
	EXPECT_FALSE(fs::exists(dir_ / "cam.yaml.tmp.Ab12Cd"));
	EXPECT_TRUE(fs::exists(dir_ / "cam.yaml.tmp.xyz"));
	EXPECT_TRUE(fs::exists(dir_ / "other.yaml.tmp.Ab12Cd"));
	EXPECT_EQ(read(p), "keep");
}

} // namespace
