// An advisory, exclusive lock on a file (flock), held for the lifetime of the object.
// Processes that share a cache directory take the lock of an entry before they create
// it, so two runs never train or evaluate the same entry at once; the second waits and
// then finds the finished entry.  The lock disappears with the process (the kernel
// releases it), so a killed run never leaves a stale lock behind; the lock file itself
// stays and is harmless.
#pragma once

#include <filesystem>
#include <memory>

namespace appl {

class FileLock {
 public:
  /// Creates missing parent directories and the lock file, then blocks until the lock
  /// is held.  Throws appl::Error naming the path when the file cannot be opened.
  explicit FileLock(std::filesystem::path path);
  ~FileLock();
  FileLock(const FileLock&) = delete;
  FileLock& operator=(const FileLock&) = delete;

  /// Does not block: nullptr when another holder has the lock.
  static std::unique_ptr<FileLock> TryAcquire(std::filesystem::path path);

  const std::filesystem::path& path() const { return path_; }

 private:
  struct NoWait {};
  FileLock(std::filesystem::path path, NoWait);
  std::filesystem::path path_;
  int fd_ = -1;
};

}  // namespace appl
