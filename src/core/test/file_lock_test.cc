// FileLock: exclusive between holders, released on destruction and on process exit.
#include "appl/core/file_lock.h"

#include <sys/wait.h>
#include <unistd.h>

#include <filesystem>

#include <gtest/gtest.h>

#include "appl/core/error.h"

namespace appl {
namespace {
namespace fs = std::filesystem;

fs::path TempDir() {
  const fs::path d = fs::temp_directory_path() / ("appl-lock-" + std::to_string(::getpid()));
  fs::create_directories(d);
  return d;
}

TEST(FileLockTest, SecondHolderIsRefusedUntilTheFirstReleases) {
  const fs::path p = TempDir() / "sub" / "entry.lock";
  {
    FileLock a(p);
    EXPECT_TRUE(fs::exists(p));
    // flock locks belong to the open file description: a second open in the same
    // process conflicts just as another process would.
    EXPECT_EQ(FileLock::TryAcquire(p), nullptr);
  }
  EXPECT_NE(FileLock::TryAcquire(p), nullptr);
  fs::remove_all(TempDir());
}

TEST(FileLockTest, AnotherProcessWaitsForTheLock) {
  const fs::path p = TempDir() / "x.lock";
  auto held = std::make_unique<FileLock>(p);
  int ready[2];
  ASSERT_EQ(::pipe(ready), 0);
  const pid_t child = ::fork();
  ASSERT_GE(child, 0);
  if (child == 0) {
    // Refused while the parent holds it, then acquired after the parent lets go.
    const bool refused = FileLock::TryAcquire(p) == nullptr;
    const char byte = 1;
    if (::write(ready[1], &byte, 1) != 1) ::_exit(2);
    FileLock wait(p);
    ::_exit(refused ? 0 : 1);
  }
  char byte = 0;
  ASSERT_EQ(::read(ready[0], &byte, 1), 1);  // the child has tried once
  held.reset();
  int status = 0;
  ASSERT_EQ(::waitpid(child, &status, 0), child);
  ASSERT_TRUE(WIFEXITED(status));
  EXPECT_EQ(WEXITSTATUS(status), 0);
  fs::remove_all(TempDir());
}

TEST(FileLockTest, UnopenablePathIsAnError) {
  EXPECT_THROW(FileLock("/proc/appl-no-such-dir/x.lock"), Error);
}

}  // namespace
}  // namespace appl
