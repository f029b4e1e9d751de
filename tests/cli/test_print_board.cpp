// calibd --print-board end to end: the real binary writes SVG and PNG boards,
// refuses bad patterns and papers, and refuses ChArUco boards for calibration.
#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <regex>
#include <string>
#include <sys/wait.h>
#include <unistd.h>

#include <gtest/gtest.h>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

namespace fs = std::filesystem;

namespace {

struct RunResult {
	int exitCode = -1;
	std::string err;
};

std::string readFile(const fs::path &p)
{
	std::ifstream in(p, std::ios::binary);
	return { std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>() };
}

class PrintBoardCli : public ::testing::Test {
protected:
	void SetUp() override
	{
		tmp_ = fs::temp_directory_path() /
		       ("calibd-print-" + std::to_string(::getpid()) + "-" +
			::testing::UnitTest::GetInstance()->current_test_info()->name());
		fs::remove_all(tmp_);
		fs::create_directories(tmp_);
	}
	void TearDown() override { fs::remove_all(tmp_); }

	RunResult calibd(const std::string &args)
	{
		const fs::path err = tmp_ / "stderr";
		const std::string cmd = std::string(CALIBD_BINARY) + " " + args + " >/dev/null 2>" + err.string();
		const int status = std::system(cmd.c_str());
		RunResult r;
		r.exitCode = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
		r.err = readFile(err);
		return r;
	}

	fs::path tmp_;
};

// The width (mm) of the first <rect class="square" ...> of an SVG page, or -1.
double firstSquareWidth(const std::string &svg)
{
	std::smatch m;
	static const std::regex square("<rect class=\"square\"[^>]* width=\"([0-9.]+)\"");
	return std::regex_search(svg, m, square) ? std::stod(m[1]) : -1.0;
}

void expectSvgBoard(const fs::path &file, const std::string &pattern, double squareMm)
{
	ASSERT_TRUE(fs::exists(file));
	const std::string svg = readFile(file);
	EXPECT_EQ(svg.rfind("<?xml", 0), 0u);
	EXPECT_NE(svg.find("<svg"), std::string::npos);
	EXPECT_NEAR(firstSquareWidth(svg), squareMm, 1e-3) << svg.substr(0, 600);
	EXPECT_NE(svg.find(pattern), std::string::npos) << "caption missing";
}

void expectPngPage(const fs::path &file, int dpi)
{
	ASSERT_TRUE(fs::exists(file));
	const cv::Mat img = cv::imread(file.string(), cv::IMREAD_GRAYSCALE);
	ASSERT_FALSE(img.empty());
	// An A4 page (210 x 297 mm), portrait or landscape, at `dpi`.
	const double shortPx = 210.0 / 25.4 * dpi, longPx = 297.0 / 25.4 * dpi;
	EXPECT_NEAR(std::min(img.cols, img.rows), shortPx, 2.0);
	EXPECT_NEAR(std::max(img.cols, img.rows), longPx, 2.0);
	double lo = 0, hi = 0;
	cv::minMaxLoc(img, &lo, &hi);
	EXPECT_EQ(lo, 0.0); // the board's black squares
	EXPECT_EQ(hi, 255.0);
}

} // namespace

TEST_F(PrintBoardCli, ChessboardSvgAndPng)
{
	const std::string pattern = "chessboard:9x6:0.025";
	const fs::path svg = tmp_ / "chess.svg", png = tmp_ / "chess.png";
	RunResult r = calibd("--print-board " + pattern + " --output " + svg.string());
	ASSERT_EQ(r.exitCode, 0) << r.err;
	expectSvgBoard(svg, pattern, 25.0);
	r = calibd("--print-board " + pattern + " --output " + png.string() + " --dpi 100");
	ASSERT_EQ(r.exitCode, 0) << r.err;
	expectPngPage(png, 100);
}

TEST_F(PrintBoardCli, CharucoSvgAndPng)
{
	const std::string pattern = "charuco:5x7:0.03:0.022:DICT_4X4_50";
	const fs::path svg = tmp_ / "charuco.svg", png = tmp_ / "charuco.png";
	RunResult r = calibd("--print-board " + pattern + " --output " + svg.string() + " --paper a4");
	ASSERT_EQ(r.exitCode, 0) << r.err;
	expectSvgBoard(svg, pattern, 30.0);
	EXPECT_NE(readFile(svg).find("class=\"cell\""), std::string::npos) << "no marker cells";
	r = calibd("--print-board " + pattern + " --output " + png.string() + " --dpi 150");
	ASSERT_EQ(r.exitCode, 0) << r.err;
	expectPngPage(png, 150);
}

TEST_F(PrintBoardCli, BadInputIsAUsageErrorWithAReason)
{
	const std::string out = (tmp_ / "board.svg").string();
	struct Case {
		std::string args, reason;
	};
	const Case cases[] = {
		{ "--print-board chessboard:nope --output " + out, "chessboard" },
		{ "--print-board chessboard:9x6:0.025 --output " + out + " --paper a9", "paper" },
		{ "--print-board chessboard:9x6:0.025 --output " + (tmp_ / "b.pdf").string(), ".svg or .png" },
		{ "--print-board chessboard:9x6:0.025 --output " + (tmp_ / "b.png").string() + " --dpi 10", "dpi" },
		{ "--print-board chessboard:9x6:0.5 --output " + out, "does not fit" },
		{ "--print-board chessboard:9x6:0.025", "--output" },
	};
	for (const Case &c : cases) {
		const RunResult r = calibd(c.args);
		EXPECT_EQ(r.exitCode, 2) << c.args << "\n" << r.err;
		EXPECT_NE(r.err.find(c.reason), std::string::npos) << c.args << "\n" << r.err;
		EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
	}
	EXPECT_FALSE(fs::exists(out));
}

TEST_F(PrintBoardCli, UnwritableOutputIsAFailure)
{
	const fs::path out = tmp_ / "no-such-dir" / "board.svg";
	const RunResult r = calibd("--print-board chessboard:9x6:0.025 --output " + out.string());
	EXPECT_EQ(r.exitCode, 1) << r.err;
	EXPECT_FALSE(r.err.empty());
	EXPECT_FALSE(fs::exists(out));
}

TEST_F(PrintBoardCli, CharucoIsAcceptedForCalibration)
{
	const std::string charuco = "charuco:5x7:0.03:0.022:DICT_4X4_50";
	fs::create_directories(tmp_ / "images");
	const RunResult r =
		calibd("--check-config --source replay:" + (tmp_ / "images").string() + " --pattern " + charuco);
	EXPECT_EQ(r.exitCode, 0) << r.err;
}
