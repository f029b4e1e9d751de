// Writes the rendered stereo pair of the rig's tests (tests/cli/rendered_pair.h)
// as two recordings, DIR/left and DIR/right, for the web page's rig test:
//   write_stereo_pair DIR COUNT HOLD   (prints the instants written)
#include <cstdio>
#include <cstdlib>

#include "rendered_pair.h"

int main(int argc, char **argv)
{
	if (argc != 4) {
		std::fprintf(stderr, "usage: write_stereo_pair DIR COUNT HOLD\n");
		return 2;
	}
	const int n = calibd::test::writeStereoPair(argv[1], std::atoi(argv[2]), std::atoi(argv[3]));
	std::printf("%d\n", n);
	return n > 0 ? 0 : 1;
}
