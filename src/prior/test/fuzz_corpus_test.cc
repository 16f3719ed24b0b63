// Replays the kept fuzz corpus (fuzz/corpus/prior, grown by scripts/fuzz.sh) and the
// inputs of past findings (fuzz/regressions/prior, one file per fixed bug, never merged
// away) through the same harness the fuzzer runs: every input must end in a diagnostic or a successful
// evaluation, never in another exception or a broken invariant.  Here it runs without
// sanitizers, so it guards against regressions of fixed findings on every CI run.
#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

#include "appl/test_config.h"
#include "prior_harness.h"

namespace {

namespace fs = std::filesystem;

std::vector<fs::path> FilesIn(const std::string& sub) {
  const fs::path dir = fs::path(APPL_SOURCE_DIR) / "fuzz" / sub / "prior";
  std::vector<fs::path> files;
  if (!fs::is_directory(dir)) {
    ADD_FAILURE() << dir << " is missing";
    return files;
  }
  for (const auto& entry : fs::directory_iterator(dir)) {
    if (entry.is_regular_file()) files.push_back(entry.path());
  }
  std::sort(files.begin(), files.end());
  return files;
}

void Replay(const std::vector<fs::path>& files) {
  for (const fs::path& file : files) {
    std::ifstream in(file, std::ios::binary);
    const std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    EXPECT_NO_THROW(appl::fuzz::RunPriorInput(reinterpret_cast<const uint8_t*>(bytes.data()),
                                              bytes.size()))
        << file.filename();
  }
}

TEST(FuzzCorpusTest, EveryKeptInputEndsInADiagnosticOrAResult) {
  const std::vector<fs::path> files = FilesIn("corpus");
  // The corpus starts from hand-written seeds (whole programs and expressions) and only grows.
  ASSERT_GE(files.size(), 10u);
  Replay(files);
}

TEST(FuzzCorpusTest, PastFindingsStayFixed) {
  const std::vector<fs::path> files = FilesIn("regressions");
  ASSERT_GE(files.size(), 1u);
  Replay(files);
}

}  // namespace
