#pragma once

#include <string>
#include <string_view>
#include <sys/types.h>

namespace calibd {

// Writes `data` to `path` so that readers see either the old or the new complete
// file: a temporary file in the same directory, write, fsync, rename over the
// target, fsync the directory. Returns 0 or -errno; the message (naming the
// path and the step that failed) goes to *error. `mode` is the new file's mode
// (0600 for a secret only its owner may read).
int writeFileAtomic(const std::string &path, std::string_view data, std::string *error, mode_t mode = 0644);

// Removes the temporary files writeFileAtomic() leaves beside `path` when the
// process is killed mid-write (`<name>.tmp.XXXXXX`). Returns how many it removed.
int removeStaleTemporaries(const std::string &path);

} // namespace calibd
