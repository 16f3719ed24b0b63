#include "appl/sim/model.h"

#include <atomic>
#include <cstring>
#include <mutex>

#include "appl/core/error.h"
#include "appl/core/log.h"
#include "appl/core/strings.h"

namespace appl::sim {
namespace {

std::atomic<int> g_global_warnings{0};

void OnMujocoError(const char* msg) {
  throw InternalError(std::string("MuJoCo error: ") + msg);
}

void OnMujocoWarning(const char* msg) {
  g_global_warnings.fetch_add(1);
  LogWarn("MuJoCo: ", msg);
}

const char* WarningName(int i) {
  switch (i) {
    case mjWARN_INERTIA: return "inertia too small";
    case mjWARN_CONTACTFULL: return "contact buffer full";
    case mjWARN_CNSTRFULL: return "constraint buffer full";
    case mjWARN_VGEOMFULL: return "visual geom buffer full";
    case mjWARN_BADQPOS: return "bad qpos";
    case mjWARN_BADQVEL: return "bad qvel";
    case mjWARN_BADQACC: return "bad qacc";
    case mjWARN_BADCTRL: return "bad ctrl";
    default: return "unknown";
  }
}

}  // namespace

void InstallMujocoHandlers() {
  static std::once_flag once;
  std::call_once(once, [] {
    mju_user_error = OnMujocoError;
    mju_user_warning = OnMujocoWarning;
  });
}

int GlobalWarningCount() { return g_global_warnings.load(); }

Model Model::FromXmlString(const std::string& xml, std::string_view name) {
  InstallMujocoHandlers();
  // MuJoCo 2.2.2 compiles from a virtual file system; the VFS is large, so heap-allocate.
  auto vfs = std::make_unique<mjVFS>();
  mj_defaultVFS(vfs.get());
  const std::string fname(name);
  const int rc = mj_makeEmptyFileVFS(vfs.get(), fname.c_str(), static_cast<int>(xml.size()));
  APPL_DEMAND(rc == 0, "mj_makeEmptyFileVFS failed with code ", rc);
  const int idx = mj_findFileVFS(vfs.get(), fname.c_str());
  APPL_DEMAND(idx >= 0);
  std::memcpy(vfs->filedata[idx], xml.data(), xml.size());
  char error[1024] = {0};
  // MuJoCo's XML loader keeps process-wide state (the "last loaded" document), so
  // compilation is serialized; stepping compiled models in parallel is safe.
  static std::mutex load_mutex;
  mjModel* m = nullptr;
  {
    std::lock_guard<std::mutex> lock(load_mutex);
    m = mj_loadXML(fname.c_str(), vfs.get(), error, sizeof(error));
  }
  mj_deleteVFS(vfs.get());
  APPL_CHECK(m != nullptr, "MJCF '", fname, "' does not compile: ", error);
  if (error[0] != '\0') LogWarn("MJCF '", fname, "': ", error);
  return Model(m);
}

int Model::Id(int type, std::string_view name, const char* kind) const {
  const std::string n(name);
  const int id = mj_name2id(m_.get(), type, n.c_str());
  APPL_CHECK(id >= 0, "model has no ", kind, " named '", n, "'");
  return id;
}

int Model::BodyId(std::string_view name) const { return Id(mjOBJ_BODY, name, "body"); }
int Model::SiteId(std::string_view name) const { return Id(mjOBJ_SITE, name, "site"); }
int Model::GeomId(std::string_view name) const { return Id(mjOBJ_GEOM, name, "geom"); }
int Model::JointId(std::string_view name) const { return Id(mjOBJ_JOINT, name, "joint"); }
int Model::ActuatorId(std::string_view name) const {
  return Id(mjOBJ_ACTUATOR, name, "actuator");
}
int Model::CameraId(std::string_view name) const { return Id(mjOBJ_CAMERA, name, "camera"); }
int Model::JointQposAdr(std::string_view name) const { return m_->jnt_qposadr[JointId(name)]; }
int Model::JointDofAdr(std::string_view name) const { return m_->jnt_dofadr[JointId(name)]; }

int Model::MocapId(std::string_view body) const {
  const int id = m_->body_mocapid[BodyId(body)];
  APPL_CHECK(id >= 0, "body '", body, "' is not a mocap body");
  return id;
}

std::vector<std::string> Model::CameraNames() const {
  std::vector<std::string> names;
  for (int i = 0; i < m_->ncam; ++i) {
    const char* n = mj_id2name(m_.get(), mjOBJ_CAMERA, i);
    names.emplace_back(n ? n : "");
  }
  return names;
}

Data::Data(const Model& model) : d_(mj_makeData(model.get())) {
  APPL_DEMAND(d_ != nullptr, "mj_makeData failed (out of memory?)");
}

std::vector<WarningCount> DataWarnings(const mjData* d) {
  std::vector<WarningCount> out;
  for (int i = 0; i < mjNWARNING; ++i) {
    if (d->warning[i].number > 0) out.push_back({WarningName(i), d->warning[i].number});
  }
  return out;
}

int TotalWarnings(const mjData* d) {
  int n = 0;
  for (int i = 0; i < mjNWARNING; ++i) n += d->warning[i].number;
  return n;
}

std::string FormatWarnings(const std::vector<WarningCount>& warnings) {
  if (warnings.empty()) return "none";
  std::vector<std::string> parts;
  for (const auto& w : warnings) parts.push_back(w.name + " x" + std::to_string(w.count));
  return Join(parts, ", ");
}

}  // namespace appl::sim
