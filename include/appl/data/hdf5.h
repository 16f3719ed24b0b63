// Thin RAII wrappers over the HDF5 C API: files, groups, 1-D/2-D double datasets,
// fixed-length string datasets, and scalar/array/string attributes.  Every failure becomes an appl::Error
// naming the file and the object path; HDF5's own error printing is silenced.
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include <hdf5.h>

namespace appl::data::h5 {

/// A row-major 2-D array of doubles.
struct Matrix {
  int64_t rows = 0;
  int64_t cols = 0;
  std::vector<double> values;
  const double* Row(int64_t r) const { return values.data() + r * cols; }
};

/// An open group (or the file's root group).  Copyable handle (reference counted by HDF5).
class Group {
 public:
  Group() = default;
  Group(hid_t id, std::string path, std::string file);
  ~Group();
  Group(const Group& other);
  Group& operator=(const Group& other);

  const std::string& path() const { return path_; }

  bool Has(const std::string& name) const;
  Group CreateGroup(const std::string& name) const;
  Group OpenGroup(const std::string& name) const;
  /// Names of the direct children (groups and datasets), in HDF5's name order.
  std::vector<std::string> Children() const;

  void WriteMatrix(const std::string& name, const double* data, int64_t rows, int64_t cols) const;
  void WriteVector(const std::string& name, const std::vector<double>& v) const;
  /// 1-D dataset of fixed-length byte strings (robomimic's filter-key masks).
  void WriteFixedStrings(const std::string& name, const std::vector<std::string>& v) const;

  /// Reads a 1-D or 2-D numeric dataset as doubles (a 1-D dataset gives cols = 1).
  Matrix ReadMatrix(const std::string& name) const;
  std::vector<std::string> ReadFixedStrings(const std::string& name) const;

  void SetAttr(const std::string& name, const std::string& value) const;
  void SetAttr(const std::string& name, const char* value) const {
    SetAttr(name, std::string(value));
  }
  void SetAttr(const std::string& name, int64_t value) const;
  void SetAttr(const std::string& name, double value) const;
  void SetAttr(const std::string& name, const std::vector<double>& value) const;

  bool HasAttr(const std::string& name) const;
  std::string GetStringAttr(const std::string& name) const;
  int64_t GetIntAttr(const std::string& name) const;
  double GetDoubleAttr(const std::string& name) const;
  std::vector<double> GetDoublesAttr(const std::string& name) const;

 private:
  std::string Where(const std::string& name) const;
  hid_t id_ = -1;
  std::string path_;
  std::string file_;
};

/// An open HDF5 file.  Created files use the latest file format (readable with SWMR, as
/// robomimic opens them).
class File {
 public:
  /// Creates (truncates) `path` for writing.
  static File Create(const std::filesystem::path& path);
  /// Opens an existing file read-only; throws appl::Error for a missing file or one that
  /// is not valid HDF5 (e.g. truncated).
  static File OpenReadOnly(const std::filesystem::path& path);

  File(File&& other) noexcept;
  File& operator=(File&& other) noexcept;
  File(const File&) = delete;
  File& operator=(const File&) = delete;
  ~File();

  const Group& root() const { return root_; }
  /// Flushes and closes; errors surface here rather than in the destructor.
  void Close();

 private:
  File(hid_t id, std::string name);
  hid_t id_ = -1;
  std::string name_;
  Group root_;
};

}  // namespace appl::data::h5
