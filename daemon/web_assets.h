#pragma once

#include <cstddef>
#include <string_view>

namespace calibd {

// One file of the web page (web/ in the source tree), compiled into calibd by
// cmake/EmbedFiles.cmake: nothing is read from disk or fetched at run time.
struct WebAsset {
	const char *path;          // "/index.html"
	const char *type;          // its Content-Type
	const unsigned char *data;
	size_t size;
};

// The asset served at `path`; nullptr when there is none.
const WebAsset *findWebAsset(std::string_view path);

} // namespace calibd
