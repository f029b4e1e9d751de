// Runs a fuzz target over files and directories of inputs (the seed corpus and the
// inputs that once crashed), without libFuzzer: a regression test in the normal build.
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <vector>

extern "C" int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

int main(int argc, char **argv)
{
	namespace fs = std::filesystem;
	size_t inputs = 0;
	for (int i = 1; i < argc; ++i) {
		std::vector<fs::path> files;
		std::error_code ec;
		if (fs::is_directory(argv[i], ec)) {
			for (const auto &e : fs::recursive_directory_iterator(argv[i]))
				if (e.is_regular_file() && e.path().filename() != "README.md")
					files.push_back(e.path());
		} else if (fs::exists(argv[i], ec)) {
			files.emplace_back(argv[i]);
		}
		for (const auto &f : files) {
			std::ifstream in(f, std::ios::binary);
			std::vector<uint8_t> data{ std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>() };
			LLVMFuzzerTestOneInput(data.data(), data.size());
			inputs++;
		}
	}
	printf("%zu inputs replayed without a crash\n", inputs);
	// A regression run over nothing proves nothing.
	return inputs > 0 ? 0 : 1;
}
