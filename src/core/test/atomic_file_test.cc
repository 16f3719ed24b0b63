#include "appl/core/atomic_file.h"

#include <gtest/gtest.h>

#include <fstream>

#include "appl/testing/expect_throws.h"

namespace appl {
namespace {
namespace fs = std::filesystem;

fs::path TempDir(const std::string& name) {
  fs::path d = fs::temp_directory_path() / ("appl_atomic_test_" + name);
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

int CountEntries(const fs::path& dir) {
  int n = 0;
  for (auto& e : fs::directory_iterator(dir)) (void)e, ++n;
  return n;
}

TEST(AtomicFileTest, WriteCreatesParentsAndContent) {
  const fs::path dir = TempDir("write");
  const fs::path p = dir / "a" / "b" / "out.txt";
  WriteFileAtomic(p, "hello");
  EXPECT_EQ(ReadFile(p), "hello");
  WriteFileAtomic(p, "replaced");
  EXPECT_EQ(ReadFile(p), "replaced");
  EXPECT_EQ(CountEntries(p.parent_path()), 1);  // no temp files left
}

TEST(AtomicFileTest, UncommittedOutputLeavesNothing) {
  const fs::path dir = TempDir("abort");
  const fs::path p = dir / "out.bin";
  try {
    AtomicOutput out(p);
    std::ofstream(out.temp_path()) << "partial";
    EXPECT_TRUE(fs::exists(out.temp_path()));
    throw std::runtime_error("interrupted");
  } catch (const std::runtime_error&) {
  }
  EXPECT_FALSE(fs::exists(p));
  EXPECT_EQ(CountEntries(dir), 0);
}

TEST(AtomicFileTest, DirectoryAsOutputIsAnError) {
  const fs::path dir = TempDir("dir");
  APPL_EXPECT_THROWS_MESSAGE(WriteFileAtomic(dir, "x"), Error, "is a directory");
}

TEST(AtomicFileTest, MissingFileReadNamesPath) {
  APPL_EXPECT_THROWS_MESSAGE(ReadFile("/nonexistent/appl/file.txt"), Error,
                             "/nonexistent/appl/file.txt");
}

}  // namespace
}  // namespace appl
