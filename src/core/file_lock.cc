// flock-based exclusive locks (see file_lock.h).
#include "appl/core/file_lock.h"

#include <fcntl.h>
#include <sys/file.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

#include "appl/core/error.h"

namespace appl {
namespace fs = std::filesystem;

namespace {
int OpenLockFile(const fs::path& path) {
  std::error_code ec;
  if (path.has_parent_path()) fs::create_directories(path.parent_path(), ec);
  const int fd = ::open(path.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
  APPL_CHECK(fd >= 0, "lock file '", path.string(), "': cannot be opened (", std::strerror(errno), ")");
  return fd;
}
}  // namespace

FileLock::FileLock(fs::path path) : path_(std::move(path)) {
  fd_ = OpenLockFile(path_);
  int rc;
  do {
    rc = ::flock(fd_, LOCK_EX);
  } while (rc != 0 && errno == EINTR);
  if (rc != 0) {
    const int err = errno;
    ::close(fd_);
    fd_ = -1;
    throw Error("lock file '" + path_.string() + "': flock failed (" + std::strerror(err) + ")");
  }
}

FileLock::FileLock(fs::path path, NoWait) : path_(std::move(path)) { fd_ = OpenLockFile(path_); }

std::unique_ptr<FileLock> FileLock::TryAcquire(fs::path path) {
  std::unique_ptr<FileLock> lock(new FileLock(std::move(path), NoWait{}));
  if (::flock(lock->fd_, LOCK_EX | LOCK_NB) != 0) return nullptr;
  return lock;
}

FileLock::~FileLock() {
  if (fd_ >= 0) {
    ::flock(fd_, LOCK_UN);
    ::close(fd_);
  }
}

}  // namespace appl
