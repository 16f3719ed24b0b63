// RAII ownership of MuJoCo's model (immutable description) and data (mutable state), the
// split every part of APPL follows.  MuJoCo 2.2.2 (Debian libmujoco-dev).
#pragma once

#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include <mujoco/mujoco.h>

namespace appl::sim {

/// Installs APPL's MuJoCo error and warning handlers (once per process; idempotent).
/// Fatal MuJoCo errors become appl::InternalError instead of exiting the process, and
/// MuJoCo's printed warnings are counted (see GlobalWarningCount) instead of written to
/// stdout.
void InstallMujocoHandlers();

/// Number of warnings MuJoCo reported through its global handler (e.g. while compiling).
int GlobalWarningCount();

/// An owned, compiled mjModel.
class Model {
 public:
  /// Compiles an MJCF document held in memory.  Throws appl::Error with MuJoCo's message
  /// (and the offending line when MuJoCo names one) when the document does not compile.
  static Model FromXmlString(const std::string& xml, std::string_view name = "scene.xml");

  Model(Model&&) noexcept = default;
  Model& operator=(Model&&) noexcept = default;

  mjModel* get() { return m_.get(); }
  const mjModel* get() const { return m_.get(); }
  const mjModel* operator->() const { return m_.get(); }

  /// Id lookups by name; each throws appl::Error naming the missing object and kind.
  int BodyId(std::string_view name) const;
  int SiteId(std::string_view name) const;
  int GeomId(std::string_view name) const;
  int JointId(std::string_view name) const;
  int ActuatorId(std::string_view name) const;
  int CameraId(std::string_view name) const;
  /// qpos / dof address of a joint.
  int JointQposAdr(std::string_view name) const;
  int JointDofAdr(std::string_view name) const;
  /// Mocap index of a mocap body.
  int MocapId(std::string_view body) const;
  /// Names of all cameras, in model order.
  std::vector<std::string> CameraNames() const;

 private:
  struct Deleter {
    void operator()(mjModel* m) const { mj_deleteModel(m); }
  };
  explicit Model(mjModel* m) : m_(m) {}
  int Id(int type, std::string_view name, const char* kind) const;
  std::unique_ptr<mjModel, Deleter> m_;
};

/// An owned mjData for a given model.
class Data {
 public:
  explicit Data(const Model& model);
  Data(Data&&) noexcept = default;
  Data& operator=(Data&&) noexcept = default;

  mjData* get() { return d_.get(); }
  const mjData* get() const { return d_.get(); }
  mjData* operator->() { return d_.get(); }
  const mjData* operator->() const { return d_.get(); }

 private:
  struct Deleter {
    void operator()(mjData* d) const { mj_deleteData(d); }
  };
  std::unique_ptr<mjData, Deleter> d_;
};

/// One kind of simulator warning and how often it occurred.
struct WarningCount {
  std::string name;  ///< MuJoCo's warning kind, e.g. "contact buffer full"
  int count = 0;
};

/// Warnings recorded in `d` since its last reset (mjData::warning), non-zero kinds only.
std::vector<WarningCount> DataWarnings(const mjData* d);
/// Total number of warnings recorded in `d`.
int TotalWarnings(const mjData* d);
/// "contact buffer full x3, bad qacc x1" or "none".
std::string FormatWarnings(const std::vector<WarningCount>& warnings);

}  // namespace appl::sim
