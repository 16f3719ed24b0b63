#include "appl/data/hdf5.h"

#include <mutex>

#include "appl/core/error.h"

namespace appl::data::h5 {
namespace {

void SilenceHdf5() {
  static std::once_flag once;
  std::call_once(once, [] { H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr); });
}

// Closes an HDF5 handle of any kind at scope exit.
struct Handle {
  hid_t id;
  herr_t (*close)(hid_t);
  ~Handle() {
    if (id >= 0) close(id);
  }
};

// An object-creation property list of `cls` without modification times, so a file
// written twice from the same episodes is the same bytes (its SHA-256 names it in
// segmentations and libraries).
hid_t UntimedCreation(hid_t cls) {
  const hid_t plist = H5Pcreate(cls);
  APPL_CHECK(plist >= 0 && H5Pset_obj_track_times(plist, 0) >= 0, "HDF5: cannot create a property list");
  return plist;
}

}  // namespace

Group::Group(hid_t id, std::string path, std::string file)
    : id_(id), path_(std::move(path)), file_(std::move(file)) {}

Group::~Group() {
  if (id_ >= 0) H5Oclose(id_);
}

Group::Group(const Group& other) : id_(other.id_), path_(other.path_), file_(other.file_) {
  if (id_ >= 0) H5Iinc_ref(id_);
}

Group& Group::operator=(const Group& other) {
  if (this != &other) {
    if (id_ >= 0) H5Oclose(id_);
    id_ = other.id_;
    path_ = other.path_;
    file_ = other.file_;
    if (id_ >= 0) H5Iinc_ref(id_);
  }
  return *this;
}

std::string Group::Where(const std::string& name) const {
  std::string p = path_ == "/" ? "/" + name : path_ + "/" + name;
  return "'" + file_ + "': " + p;
}

bool Group::Has(const std::string& name) const {
  return H5Lexists(id_, name.c_str(), H5P_DEFAULT) > 0;
}

Group Group::CreateGroup(const std::string& name) const {
  Handle gcpl{UntimedCreation(H5P_GROUP_CREATE), H5Pclose};
  hid_t g = H5Gcreate2(id_, name.c_str(), H5P_DEFAULT, gcpl.id, H5P_DEFAULT);
  APPL_CHECK(g >= 0, "HDF5 ", Where(name), ": cannot create group");
  return Group(g, path_ == "/" ? "/" + name : path_ + "/" + name, file_);
}

Group Group::OpenGroup(const std::string& name) const {
  APPL_CHECK(Has(name), "HDF5 ", Where(name), ": group is missing");
  hid_t g = H5Gopen2(id_, name.c_str(), H5P_DEFAULT);
  APPL_CHECK(g >= 0, "HDF5 ", Where(name), ": cannot open group (file truncated or corrupt?)");
  return Group(g, path_ == "/" ? "/" + name : path_ + "/" + name, file_);
}

std::vector<std::string> Group::Children() const {
  std::vector<std::string> names;
  H5G_info_t info;
  APPL_CHECK(H5Gget_info(id_, &info) >= 0, "HDF5 '", file_, "': ", path_,
             ": cannot list group (file truncated or corrupt?)");
  for (hsize_t i = 0; i < info.nlinks; ++i) {
    const ssize_t len = H5Lget_name_by_idx(id_, ".", H5_INDEX_NAME, H5_ITER_INC, i, nullptr, 0,
                                           H5P_DEFAULT);
    APPL_CHECK(len >= 0, "HDF5 '", file_, "': ", path_, ": cannot read member names");
    std::string n(static_cast<size_t>(len), '\0');
    H5Lget_name_by_idx(id_, ".", H5_INDEX_NAME, H5_ITER_INC, i, n.data(), n.size() + 1,
                       H5P_DEFAULT);
    names.push_back(n);
  }
  return names;
}

namespace {
// Creates dataset `name` in `group` with the given shape and writes `data` (may be null
// when the shape is empty).
void WriteDataset(hid_t group, const std::string& name, const std::string& where, int rank,
                  const hsize_t* dims, hid_t file_type, hid_t mem_type, const void* data) {
  Handle space{H5Screate_simple(rank, dims, nullptr), H5Sclose};
  Handle dcpl{UntimedCreation(H5P_DATASET_CREATE), H5Pclose};
  Handle ds{H5Dcreate2(group, name.c_str(), file_type, space.id, H5P_DEFAULT, dcpl.id,
                       H5P_DEFAULT),
            H5Dclose};
  APPL_CHECK(ds.id >= 0, "HDF5 ", where, ": cannot create dataset");
  hsize_t n = 1;
  for (int i = 0; i < rank; ++i) n *= dims[i];
  if (n > 0) {
    APPL_CHECK(H5Dwrite(ds.id, mem_type, H5S_ALL, H5S_ALL, H5P_DEFAULT, data) >= 0, "HDF5 ",
               where, ": write failed (disk full?)");
  }
}
}  // namespace

void Group::WriteMatrix(const std::string& name, const double* data, int64_t rows,
                        int64_t cols) const {
  const hsize_t dims[2] = {static_cast<hsize_t>(rows), static_cast<hsize_t>(cols)};
  WriteDataset(id_, name, Where(name), 2, dims, H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, data);
}

void Group::WriteVector(const std::string& name, const std::vector<double>& v) const {
  const hsize_t dims[1] = {v.size()};
  WriteDataset(id_, name, Where(name), 1, dims, H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, v.data());
}

void Group::WriteFixedStrings(const std::string& name, const std::vector<std::string>& v) const {
  size_t width = 1;
  for (const auto& s : v) width = std::max(width, s.size());
  std::vector<char> buf(width * v.size(), '\0');
  for (size_t i = 0; i < v.size(); ++i) std::copy(v[i].begin(), v[i].end(), &buf[i * width]);
  Handle type{H5Tcopy(H5T_C_S1), H5Tclose};
  H5Tset_size(type.id, width);
  H5Tset_strpad(type.id, H5T_STR_NULLPAD);
  hsize_t dims[1] = {v.size()};
  Handle space{H5Screate_simple(1, dims, nullptr), H5Sclose};
  Handle dcpl{UntimedCreation(H5P_DATASET_CREATE), H5Pclose};
  Handle ds{H5Dcreate2(id_, name.c_str(), type.id, space.id, H5P_DEFAULT, dcpl.id,
                       H5P_DEFAULT),
            H5Dclose};
  APPL_CHECK(ds.id >= 0, "HDF5 ", Where(name), ": cannot create dataset");
  if (!v.empty()) {
    APPL_CHECK(H5Dwrite(ds.id, type.id, H5S_ALL, H5S_ALL, H5P_DEFAULT, buf.data()) >= 0, "HDF5 ",
               Where(name), ": write failed");
  }
}

Matrix Group::ReadMatrix(const std::string& name) const {
  APPL_CHECK(Has(name), "HDF5 ", Where(name), ": dataset is missing");
  Handle ds{H5Dopen2(id_, name.c_str(), H5P_DEFAULT), H5Dclose};
  APPL_CHECK(ds.id >= 0, "HDF5 ", Where(name), ": cannot open dataset (file truncated or corrupt?)");
  Handle space{H5Dget_space(ds.id), H5Sclose};
  const int rank = H5Sget_simple_extent_ndims(space.id);
  APPL_CHECK(rank == 1 || rank == 2, "HDF5 ", Where(name), ": expected a 1-D or 2-D dataset, got rank ",
             rank);
  hsize_t dims[2] = {0, 1};
  H5Sget_simple_extent_dims(space.id, dims, nullptr);
  Matrix m;
  m.rows = static_cast<int64_t>(dims[0]);
  m.cols = rank == 2 ? static_cast<int64_t>(dims[1]) : 1;
  m.values.resize(static_cast<size_t>(m.rows * m.cols));
  if (!m.values.empty()) {
    APPL_CHECK(H5Dread(ds.id, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, m.values.data()) >= 0,
               "HDF5 ", Where(name), ": read failed (file truncated or corrupt?)");
  }
  return m;
}

std::vector<std::string> Group::ReadFixedStrings(const std::string& name) const {
  APPL_CHECK(Has(name), "HDF5 ", Where(name), ": dataset is missing");
  Handle ds{H5Dopen2(id_, name.c_str(), H5P_DEFAULT), H5Dclose};
  APPL_CHECK(ds.id >= 0, "HDF5 ", Where(name), ": cannot open dataset");
  Handle type{H5Dget_type(ds.id), H5Tclose};
  APPL_CHECK(H5Tget_class(type.id) == H5T_STRING && !H5Tis_variable_str(type.id), "HDF5 ",
             Where(name), ": expected fixed-length strings");
  const size_t width = H5Tget_size(type.id);
  Handle space{H5Dget_space(ds.id), H5Sclose};
  hsize_t n = 0;
  H5Sget_simple_extent_dims(space.id, &n, nullptr);
  std::vector<char> buf(width * n);
  if (n > 0) {
    APPL_CHECK(H5Dread(ds.id, type.id, H5S_ALL, H5S_ALL, H5P_DEFAULT, buf.data()) >= 0, "HDF5 ",
               Where(name), ": read failed");
  }
  std::vector<std::string> out;
  for (hsize_t i = 0; i < n; ++i) {
    std::string s(&buf[i * width], width);
    s.erase(s.find_last_not_of('\0') + 1);
    out.push_back(s);
  }
  return out;
}

void Group::SetAttr(const std::string& name, const std::string& value) const {
  if (HasAttr(name)) H5Adelete(id_, name.c_str());
  Handle type{H5Tcopy(H5T_C_S1), H5Tclose};
  H5Tset_size(type.id, std::max<size_t>(1, value.size()));
  H5Tset_strpad(type.id, H5T_STR_NULLPAD);
  Handle space{H5Screate(H5S_SCALAR), H5Sclose};
  Handle attr{H5Acreate2(id_, name.c_str(), type.id, space.id, H5P_DEFAULT, H5P_DEFAULT), H5Aclose};
  APPL_CHECK(attr.id >= 0, "HDF5 ", Where(name), ": cannot create attribute");
  std::string padded = value.empty() ? std::string(1, '\0') : value;
  APPL_CHECK(H5Awrite(attr.id, type.id, padded.data()) >= 0, "HDF5 ", Where(name),
             ": cannot write attribute");
}

void Group::SetAttr(const std::string& name, int64_t value) const {
  if (HasAttr(name)) H5Adelete(id_, name.c_str());
  Handle space{H5Screate(H5S_SCALAR), H5Sclose};
  Handle attr{H5Acreate2(id_, name.c_str(), H5T_STD_I64LE, space.id, H5P_DEFAULT, H5P_DEFAULT),
              H5Aclose};
  APPL_CHECK(attr.id >= 0 && H5Awrite(attr.id, H5T_NATIVE_INT64, &value) >= 0, "HDF5 ",
             Where(name), ": cannot write attribute");
}

void Group::SetAttr(const std::string& name, double value) const {
  SetAttr(name, std::vector<double>{value});
}

void Group::SetAttr(const std::string& name, const std::vector<double>& value) const {
  if (HasAttr(name)) H5Adelete(id_, name.c_str());
  hsize_t dims[1] = {value.size()};
  Handle space{value.size() == 1 ? H5Screate(H5S_SCALAR) : H5Screate_simple(1, dims, nullptr),
               H5Sclose};
  Handle attr{H5Acreate2(id_, name.c_str(), H5T_IEEE_F64LE, space.id, H5P_DEFAULT, H5P_DEFAULT),
              H5Aclose};
  APPL_CHECK(attr.id >= 0 && H5Awrite(attr.id, H5T_NATIVE_DOUBLE, value.data()) >= 0, "HDF5 ",
             Where(name), ": cannot write attribute");
}

bool Group::HasAttr(const std::string& name) const { return H5Aexists(id_, name.c_str()) > 0; }

std::string Group::GetStringAttr(const std::string& name) const {
  APPL_CHECK(HasAttr(name), "HDF5 ", Where(name), ": attribute is missing");
  Handle attr{H5Aopen(id_, name.c_str(), H5P_DEFAULT), H5Aclose};
  Handle type{H5Aget_type(attr.id), H5Tclose};
  APPL_CHECK(H5Tget_class(type.id) == H5T_STRING, "HDF5 ", Where(name),
             ": attribute is not a string");
  if (H5Tis_variable_str(type.id) > 0) {
    char* s = nullptr;
    Handle mem{H5Tcopy(H5T_C_S1), H5Tclose};
    H5Tset_size(mem.id, H5T_VARIABLE);
    APPL_CHECK(H5Aread(attr.id, mem.id, &s) >= 0, "HDF5 ", Where(name), ": cannot read");
    std::string out = s ? s : "";
    H5free_memory(s);
    return out;
  }
  const size_t size = H5Tget_size(type.id);
  std::string out(size, '\0');
  APPL_CHECK(H5Aread(attr.id, type.id, out.data()) >= 0, "HDF5 ", Where(name), ": cannot read");
  out.erase(out.find_last_not_of('\0') + 1);
  return out;
}

int64_t Group::GetIntAttr(const std::string& name) const {
  APPL_CHECK(HasAttr(name), "HDF5 ", Where(name), ": attribute is missing");
  Handle attr{H5Aopen(id_, name.c_str(), H5P_DEFAULT), H5Aclose};
  Handle type{H5Aget_type(attr.id), H5Tclose};
  APPL_CHECK(H5Tget_class(type.id) == H5T_INTEGER, "HDF5 ", Where(name),
             ": attribute is not an integer");
  int64_t v = 0;
  APPL_CHECK(H5Aread(attr.id, H5T_NATIVE_INT64, &v) >= 0, "HDF5 ", Where(name), ": cannot read");
  return v;
}

double Group::GetDoubleAttr(const std::string& name) const {
  const auto v = GetDoublesAttr(name);
  APPL_CHECK(v.size() == 1, "HDF5 ", Where(name), ": expected one number, got ", v.size());
  return v[0];
}

std::vector<double> Group::GetDoublesAttr(const std::string& name) const {
  APPL_CHECK(HasAttr(name), "HDF5 ", Where(name), ": attribute is missing");
  Handle attr{H5Aopen(id_, name.c_str(), H5P_DEFAULT), H5Aclose};
  Handle type{H5Aget_type(attr.id), H5Tclose};
  const H5T_class_t cls = H5Tget_class(type.id);
  APPL_CHECK(cls == H5T_FLOAT || cls == H5T_INTEGER, "HDF5 ", Where(name),
             ": attribute is not numeric");
  Handle space{H5Aget_space(attr.id), H5Sclose};
  const hssize_t n = H5Sget_simple_extent_npoints(space.id);
  std::vector<double> v(static_cast<size_t>(std::max<hssize_t>(n, 0)));
  if (!v.empty()) {
    APPL_CHECK(H5Aread(attr.id, H5T_NATIVE_DOUBLE, v.data()) >= 0, "HDF5 ", Where(name),
               ": cannot read");
  }
  return v;
}

File::File(hid_t id, std::string name)
    : id_(id), name_(std::move(name)), root_(H5Gopen2(id, "/", H5P_DEFAULT), "/", name_) {}

File File::Create(const std::filesystem::path& path) {
  SilenceHdf5();
  Handle fapl{H5Pcreate(H5P_FILE_ACCESS), H5Pclose};
  H5Pset_libver_bounds(fapl.id, H5F_LIBVER_LATEST, H5F_LIBVER_LATEST);
  Handle fcpl{UntimedCreation(H5P_FILE_CREATE), H5Pclose};
  hid_t id = H5Fcreate(path.c_str(), H5F_ACC_TRUNC, fcpl.id, fapl.id);
  APPL_CHECK(id >= 0, "cannot create HDF5 file '", path.string(), "'");
  return File(id, path.string());
}

File File::OpenReadOnly(const std::filesystem::path& path) {
  SilenceHdf5();
  std::error_code ec;
  APPL_CHECK(std::filesystem::exists(path, ec), "'", path.string(), "' does not exist");
  APPL_CHECK(std::filesystem::is_regular_file(path, ec), "'", path.string(),
             "' is not a regular file");
  APPL_CHECK(H5Fis_hdf5(path.c_str()) > 0, "'", path.string(),
             "' is not an HDF5 file (wrong format, or truncated)");
  hid_t id = H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
  APPL_CHECK(id >= 0, "'", path.string(), "' cannot be opened as HDF5 (truncated or corrupt?)");
  return File(id, path.string());
}

File::File(File&& other) noexcept
    : id_(other.id_), name_(std::move(other.name_)), root_(std::move(other.root_)) {
  other.id_ = -1;
}

File& File::operator=(File&& other) noexcept {
  if (this != &other) {
    if (id_ >= 0) {
      root_ = Group();
      H5Fclose(id_);
    }
    id_ = other.id_;
    name_ = std::move(other.name_);
    root_ = std::move(other.root_);
    other.id_ = -1;
  }
  return *this;
}

File::~File() {
  if (id_ >= 0) {
    root_ = Group();
    H5Fclose(id_);
  }
}

void File::Close() {
  if (id_ < 0) return;
  root_ = Group();
  const herr_t rc = H5Fclose(id_);
  id_ = -1;
  APPL_CHECK(rc >= 0, "closing HDF5 file '", name_, "' failed (disk full?)");
}

}  // namespace appl::data::h5
