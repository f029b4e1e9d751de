#include "atomic_file.h"

#include <cerrno>
#include <cstring>
#include <dirent.h>
#include <fcntl.h>
#include <string>
#include <sys/stat.h>
#include <unistd.h>

namespace calibd {

namespace {

int fail(std::string *error, const std::string &what, const std::string &path, int err)
{
	if (error)
		*error = what + " '" + path + "': " + std::strerror(err);
	return -err;
}

} // namespace

int writeFileAtomic(const std::string &path, std::string_view data, std::string *error, mode_t mode)
{
	const auto slash = path.rfind('/');
	const std::string dir = slash == std::string::npos ? "." : (slash == 0 ? "/" : path.substr(0, slash));
	std::string tmp = path + ".tmp.XXXXXX";

	int fd = mkostemp(tmp.data(), O_CLOEXEC);
	if (fd < 0)
		return fail(error, "cannot create temporary file for", path, errno);

	size_t done = 0;
	while (done < data.size()) {
		ssize_t n = ::write(fd, data.data() + done, data.size() - done);
		if (n < 0) {
			if (errno == EINTR)
				continue;
			int err = errno;
			::close(fd);
			::unlink(tmp.c_str());
			return fail(error, "cannot write", tmp, err);
		}
		done += static_cast<size_t>(n);
	}
	if (::fchmod(fd, mode) < 0 || ::fsync(fd) < 0) {
		int err = errno;
		::close(fd);
		::unlink(tmp.c_str());
		return fail(error, "cannot sync", tmp, err);
	}
	if (::close(fd) < 0) {
		int err = errno;
		::unlink(tmp.c_str());
		return fail(error, "cannot close", tmp, err);
	}
	if (::rename(tmp.c_str(), path.c_str()) < 0) {
		int err = errno;
		::unlink(tmp.c_str());
		return fail(error, "cannot rename into place", path, err);
	}
	int dfd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
	if (dfd >= 0) {
		::fsync(dfd);
		::close(dfd);
	}
	return 0;
}

int removeStaleTemporaries(const std::string &path)
{
	const auto slash = path.rfind('/');
	const std::string dir = slash == std::string::npos ? "." : (slash == 0 ? "/" : path.substr(0, slash));
	const std::string prefix = (slash == std::string::npos ? path : path.substr(slash + 1)) + ".tmp.";
	DIR *d = ::opendir(dir.c_str());
	if (!d)
		return 0;
	int removed = 0;
	while (const dirent *e = ::readdir(d)) {
		const std::string name = e->d_name;
		// mkostemp's suffix: exactly six characters after the prefix.
		if (name.size() == prefix.size() + 6 && name.compare(0, prefix.size(), prefix) == 0 &&
		    ::unlinkat(::dirfd(d), name.c_str(), 0) == 0)
			removed++;
	}
	::closedir(d);
	return removed;
}

} // namespace calibd
