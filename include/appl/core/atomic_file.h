// Atomic file output: every artifact is written to a temporary file next to its final
// path and renamed into place only when complete, so a half-written artifact never
// appears under its final name (an interrupted run leaves at most a `.tmp-*` file).
#pragma once

#include <filesystem>
#include <string>
#include <string_view>

namespace appl {

/// Owns a temporary path beside `final_path`.  Write to temp_path() with any writer, then
/// call Commit() to rename it into place.  If Commit() is never reached (an exception, an
/// early return), the destructor deletes the temporary file.
class AtomicOutput {
 public:
  /// Creates missing parent directories of `final_path`.  Throws appl::Error when the
  /// path is empty, is a directory, or its parent cannot be created.
  explicit AtomicOutput(std::filesystem::path final_path);
  ~AtomicOutput();
  AtomicOutput(const AtomicOutput&) = delete;
  AtomicOutput& operator=(const AtomicOutput&) = delete;

  const std::filesystem::path& temp_path() const { return temp_; }
  const std::filesystem::path& final_path() const { return final_; }

  /// Flushes nothing itself: the writer must have closed temp_path() before this call.
  /// Renames temp_path() to final_path(), replacing an existing file.
  void Commit();

 private:
  std::filesystem::path final_;
  std::filesystem::path temp_;
  bool committed_ = false;
};

/// Writes `contents` to `path` atomically (temp file, fsync, rename).
void WriteFileAtomic(const std::filesystem::path& path, std::string_view contents);

/// Reads a whole file; throws appl::Error naming the path when it cannot be read.
std::string ReadFile(const std::filesystem::path& path);

}  // namespace appl
