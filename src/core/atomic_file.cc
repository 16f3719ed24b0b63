#include "appl/core/atomic_file.h"

#include <fcntl.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <cstring>
#include <fstream>
#include <sstream>

#include "appl/core/error.h"

namespace appl {
namespace fs = std::filesystem;

namespace {
std::atomic<uint64_t> g_counter{0};
}  // namespace

AtomicOutput::AtomicOutput(fs::path final_path) : final_(std::move(final_path)) {
  APPL_CHECK(!final_.empty(), "output path is empty");
  std::error_code ec;
  APPL_CHECK(!fs::is_directory(final_, ec), "output path '", final_.string(),
             "' is a directory; expected a file path");
  const fs::path parent = final_.has_parent_path() ? final_.parent_path() : fs::path(".");
  fs::create_directories(parent, ec);
  APPL_CHECK(!ec && fs::is_directory(parent), "cannot create the directory '", parent.string(),
             "' for output '", final_.string(), "': ", ec.message());
  temp_ = parent / (final_.filename().string() + ".tmp-" + std::to_string(::getpid()) + "-" +
                    std::to_string(g_counter.fetch_add(1)));
}

AtomicOutput::~AtomicOutput() {
  if (!committed_) {
    std::error_code ec;
    fs::remove(temp_, ec);
  }
}

void AtomicOutput::Commit() {
  APPL_DEMAND(!committed_, "Commit() called twice for ", final_.string());
  // fsync the data so a crash after rename cannot expose an empty file.
  int fd = ::open(temp_.c_str(), O_RDONLY);
  APPL_CHECK(fd >= 0, "cannot open temporary output '", temp_.string(), "': ", std::strerror(errno));
  ::fsync(fd);
  ::close(fd);
  std::error_code ec;
  fs::rename(temp_, final_, ec);
  APPL_CHECK(!ec, "cannot move '", temp_.string(), "' to '", final_.string(), "': ", ec.message());
  committed_ = true;
}

void WriteFileAtomic(const fs::path& path, std::string_view contents) {
  AtomicOutput out(path);
  {
    std::ofstream f(out.temp_path(), std::ios::binary | std::ios::trunc);
    APPL_CHECK(f.good(), "cannot write '", out.temp_path().string(), "'");
    f.write(contents.data(), static_cast<std::streamsize>(contents.size()));
    f.close();
    APPL_CHECK(!f.fail(), "writing '", out.temp_path().string(), "' failed (disk full?)");
  }
  out.Commit();
}

std::string ReadFile(const fs::path& path) {
  std::ifstream f(path, std::ios::binary);
  APPL_CHECK(f.good(), "cannot read '", path.string(), "': ", std::strerror(errno));
  std::ostringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

}  // namespace appl
