#include "appl/data/demos.h"

#include "appl/core/atomic_file.h"
#include "appl/core/error.h"
#include "appl/sim/state.h"
#include "appl/tasks/env.h"
#include "appl/tasks/panda/env.h"
#include "appl/tasks/panda/registry.h"
#include "appl/tasks/registry.h"

namespace appl::data {
namespace {

nlohmann::json StateLayoutJson(const mjModel* m) {
  nlohmann::json j = nlohmann::json::array();
  for (const auto& seg : sim::StateLayout(m))
    j.push_back({{"name", seg.name}, {"offset", seg.offset}, {"size", seg.size}});
  return j;
}

std::vector<double> Flatten(const std::vector<std::vector<double>>& rows, size_t cols) {
  std::vector<double> out;
  out.reserve(rows.size() * cols);
  for (const auto& r : rows) {
    APPL_DEMAND(r.size() == cols);
    out.insert(out.end(), r.begin(), r.end());
  }
  return out;
}

// One episode as both suites store it.
struct EpisodeRows {
  nlohmann::json layout;
  std::string layout_id;
  uint64_t seed = 0;
  std::map<std::string, std::string> string_attrs;  // suite-specific
  std::map<std::string, int64_t> int_attrs;
  std::map<std::string, std::vector<double>> double_attrs;
  std::string scene_sha256;
  int success_step = -1;
  const std::vector<std::vector<double>>* obs = nullptr;
  std::vector<double> actions;  // N × action_dim
  int action_dim = 0;
  const std::vector<std::vector<double>>* states = nullptr;
  const std::vector<double>* final_state = nullptr;
  const std::vector<std::vector<double>>* metrics = nullptr;
  std::map<std::string, std::pair<std::vector<double>, int>> extra;  // name -> (values, cols)
  int steps = 0;
};

// What the file as a whole records.
struct FileMeta {
  std::string suite, task;
  const ObservationSchema* schema = nullptr;
  std::vector<std::string> metric_names, action_names;
  nlohmann::json env_kwargs, state_layout;
};

void WriteFile(const std::filesystem::path& path, const FileMeta& meta,
               const std::vector<EpisodeRows>& episodes, const std::string& created_by) {
  AtomicOutput out(path);
  {
    h5::File file = h5::File::Create(out.temp_path());
    const h5::Group data = file.root().CreateGroup("data");
    int64_t total = 0;
    for (size_t k = 0; k < episodes.size(); ++k) {
      const EpisodeRows& e = episodes[k];
      const int n = e.steps;
      const h5::Group g = data.CreateGroup("demo_" + std::to_string(k));
      g.SetAttr("num_samples", static_cast<int64_t>(n));
      g.SetAttr("layout", e.layout.dump());
      g.SetAttr("layout_id", e.layout_id);
      g.SetAttr("seed", std::to_string(e.seed));  // uint64 as text: exact everywhere
      for (const auto& [key, v] : e.string_attrs) g.SetAttr(key, v);
      for (const auto& [key, v] : e.int_attrs) g.SetAttr(key, v);
      for (const auto& [key, v] : e.double_attrs) g.SetAttr(key, v);
      g.SetAttr("success_step", static_cast<int64_t>(e.success_step));
      g.SetAttr("scene_sha256", e.scene_sha256);

      const h5::Group obs = g.CreateGroup("obs");
      for (const auto& f : meta.schema->fields()) {
        const int off = meta.schema->OffsetOf(f.name);
        std::vector<double> col;
        col.reserve(static_cast<size_t>(n) * f.dim);
        for (const auto& row : *e.obs) col.insert(col.end(), row.begin() + off, row.begin() + off + f.dim);
        obs.WriteMatrix(f.name, col.data(), n, f.dim);
      }
      g.WriteMatrix("actions", e.actions.data(), n, e.action_dim);
      for (const auto& [name, values] : e.extra) g.WriteMatrix(name, values.first.data(), n, values.second);
      const size_t s = e.final_state->size();
      const std::vector<double> states = Flatten(*e.states, s);
      g.WriteMatrix("states", states.data(), n, static_cast<int64_t>(s));
      g.WriteVector("final_state", *e.final_state);
      const std::vector<double> metrics = Flatten(*e.metrics, meta.metric_names.size());
      g.WriteMatrix("metrics", metrics.data(), n, static_cast<int64_t>(meta.metric_names.size()));
      std::vector<double> rewards(n, 0.0), dones(n, 0.0);
      rewards[e.success_step - 1] = 1.0;
      dones[n - 1] = 1.0;
      g.WriteVector("rewards", rewards);
      g.WriteVector("dones", dones);
      total += n;
    }
    const nlohmann::json env_args = {{"env_name", meta.task}, {"type", 2}, {"env_kwargs", meta.env_kwargs}};
    data.SetAttr("total", total);
    data.SetAttr("env_args", env_args.dump());
    data.SetAttr("appl_format", kDemoFormat);
    data.SetAttr("appl_version", static_cast<int64_t>(kDemoFormatVersion));
    data.SetAttr("suite", meta.suite);
    data.SetAttr("task", meta.task);
    data.SetAttr("schema", meta.schema->ToJson().dump());
    data.SetAttr("state_layout", meta.state_layout.dump());
    data.SetAttr("metric_names", nlohmann::json(meta.metric_names).dump());
    data.SetAttr("action_names", nlohmann::json(meta.action_names).dump());
    data.SetAttr("created_by", created_by);

    // robomimic filter keys for the nested demonstration sets D_N.
    const h5::Group mask = file.root().CreateGroup("mask");
    for (int nested : {2, 5, 10, 20}) {
      if (static_cast<size_t>(nested) > episodes.size()) break;
      std::vector<std::string> names;
      for (int k = 0; k < nested; ++k) names.push_back("demo_" + std::to_string(k));
      mask.WriteFixedStrings("D" + std::to_string(nested), names);
    }
    file.Close();
  }
  out.Commit();
}

void CheckRecorded(size_t k, const std::string& id, bool success, int steps, size_t obs, size_t states,
                   size_t metrics, bool has_final) {
  APPL_CHECK(success, "episode ", k, " (layout ", id, ") is unsuccessful; refusing to store it as a demonstration");
  APPL_CHECK(steps > 0 && obs == static_cast<size_t>(steps) && states == obs && metrics == obs && has_final,
             "episode ", k, " (layout ", id, ") was run without recording per-step rows and states");
}

}  // namespace

void WriteDemos(const std::filesystem::path& path, const tasks::Task& task,
                const std::vector<tasks::EpisodeRecord>& episodes, const std::string& created_by) {
  APPL_CHECK(!episodes.empty(), "no episodes to write to '", path.string(), "'");
  const auto& info = task.info();
  std::vector<EpisodeRows> rows;
  for (size_t k = 0; k < episodes.size(); ++k) {
    const auto& e = episodes[k];
    APPL_CHECK(e.layout.task == task.name(), "episode ", k, " belongs to task '", e.layout.task,
               "', not '", task.name(), "'");
    CheckRecorded(k, e.layout.Id(), e.success, e.steps, e.obs.size(), e.states.size(), e.metrics.size(),
                  !e.final_state.empty());
    APPL_CHECK(e.actions.size() == e.obs.size(), "episode ", k, " has ", e.actions.size(), " actions for ",
               e.obs.size(), " observations");
    EpisodeRows r;
    r.layout = e.layout.ToJson();
    r.layout_id = e.layout.Id();
    r.seed = e.layout.seed;
    r.string_attrs = {{"split", e.layout.split}, {"cell", std::string(tasks::CellName(e.layout.cell))}};
    r.int_attrs = {{"index", e.layout.index}};
    r.double_attrs = {{"factors", {e.layout.factors[0], e.layout.factors[1]}}};
    r.scene_sha256 = e.scene_hash;
    r.success_step = e.success_step;
    r.obs = &e.obs;
    r.action_dim = 4;
    for (const auto& a : e.actions) r.actions.insert(r.actions.end(), a.begin(), a.end());
    r.states = &e.states;
    r.final_state = &e.final_state;
    r.metrics = &e.metrics;
    r.steps = e.steps;
    rows.push_back(std::move(r));
  }
  FileMeta meta;
  meta.suite = kSingleSkillSuite;
  meta.task = task.name();
  meta.schema = &info.schema;
  for (const auto& m : info.metrics) meta.metric_names.push_back(m.name);
  meta.action_names = {"dx", "dy", "dz", "g"};
  meta.env_kwargs = {{"task", task.name()}, {"suite", kSingleSkillSuite}, {"native_id", info.native_id},
                     {"control_hz", 80}, {"frame_skip", 5}, {"max_steps", info.max_steps}};
  const tasks::Env env(task, episodes[0].layout);  // the state layout depends on model sizes only
  meta.state_layout = StateLayoutJson(env.m());
  WriteFile(path, meta, rows, created_by);
}

void WritePandaDemos(const std::filesystem::path& path, const tasks::panda::LongHorizonTask& task,
                     const std::vector<tasks::panda::PandaEpisodeRecord>& episodes,
                     const std::string& created_by) {
  using tasks::panda::PandaAction;
  APPL_CHECK(!episodes.empty(), "no episodes to write to '", path.string(), "'");
  const auto& info = task.info();
  std::vector<EpisodeRows> rows;
  for (size_t k = 0; k < episodes.size(); ++k) {
    const auto& e = episodes[k];
    APPL_CHECK(e.layout.task == task.name(), "episode ", k, " belongs to task '", e.layout.task,
               "', not '", task.name(), "'");
    CheckRecorded(k, e.layout.id, e.success, e.steps, e.obs.size(), e.states.size(), e.metrics.size(),
                  !e.final_state.empty());
    EpisodeRows r;
    r.layout = e.layout.ToJson();
    r.layout_id = e.layout.id;
    r.seed = e.layout.seed;
    r.scene_sha256 = e.scene_hash;
    r.success_step = e.success_step;
    r.obs = &e.obs;
    r.action_dim = PandaAction::kDim;
    std::vector<double> targets, joints;
    for (size_t t = 0; t < e.reached.size(); ++t) {
      const auto reached = e.reached[t].ToArray();
      r.actions.insert(r.actions.end(), reached.begin(), reached.end());
      const auto target = e.actions[t].ToArray();
      targets.insert(targets.end(), target.begin(), target.end());
      for (int i = 0; i < 7; ++i) joints.push_back(e.joint_commands[t][i]);
      joints.push_back(e.actions[t].gripper);
    }
    r.extra["tcp_targets"] = {targets, PandaAction::kDim};
    r.extra["joint_commands"] = {joints, 8};
    r.states = &e.states;
    r.final_state = &e.final_state;
    r.metrics = &e.metrics;
    r.steps = e.steps;
    rows.push_back(std::move(r));
  }
  FileMeta meta;
  meta.suite = kLongHorizonSuite;
  meta.task = task.name();
  meta.schema = &info.schema;
  for (const auto& m : info.metrics) meta.metric_names.push_back(m.name);
  meta.action_names = {"tcp_x", "tcp_y", "tcp_z", "r11", "r21", "r31", "r12", "r22", "r32", "gripper"};
  meta.env_kwargs = {{"task", task.name()}, {"suite", kLongHorizonSuite}, {"control_hz", 20},
                     {"max_steps", info.max_steps}};
  const tasks::panda::PandaEnv env(task, episodes[0].layout);
  meta.state_layout = StateLayoutJson(env.m());
  WriteFile(path, meta, rows, created_by);
}

DemoReader::DemoReader(const std::filesystem::path& path) : file_(h5::File::OpenReadOnly(path)) {
  const std::string p = path.string();
  info_.path = p;
  const h5::Group& root = file_.root();
  APPL_CHECK(root.Has("data"), "'", p, "' is not a demonstration file: no /data group");
  const h5::Group data = root.OpenGroup("data");
  APPL_CHECK(data.HasAttr("appl_format") && data.GetStringAttr("appl_format") == kDemoFormat,
             "'", p, "' is not an APPL demonstration file (attribute /data.appl_format is not '",
             kDemoFormat, "')");
  info_.version = static_cast<int>(data.GetIntAttr("appl_version"));
  APPL_CHECK(info_.version == kDemoFormatVersion, "'", p, "': demonstration format version ",
             info_.version, " is not supported (this build reads version ", kDemoFormatVersion,
             "); re-record the demonstrations with this build");
  info_.suite = data.GetStringAttr("suite");
  info_.task = data.GetStringAttr("task");
  const ObservationSchema* expected = nullptr;
  if (info_.suite == kSingleSkillSuite) {
    task_ = &tasks::FindTask(info_.task);
    expected = &task_->info().schema;
  } else if (info_.suite == kLongHorizonSuite) {
    lh_task_ = &tasks::panda::FindLongHorizonTask(info_.task);
    expected = &lh_task_->info().schema;
  } else {
    throw Error("'" + p + "': /data.suite '" + info_.suite + "' is unknown (known: single-skill, long-horizon)");
  }
  nlohmann::json schema_json;
  try {
    schema_json = nlohmann::json::parse(data.GetStringAttr("schema"));
  } catch (const nlohmann::json::exception& e) {
    throw Error("'" + p + "': /data.schema is not valid JSON: " + e.what());
  }
  info_.schema = ObservationSchema::FromJson(schema_json);
  APPL_CHECK(info_.schema == *expected, "'", p, "': the observation schema stored for task '", info_.task,
             "' differs from this build's schema (stored D = ", info_.schema.dim(), ", expected D = ",
             expected->dim(), "); re-record the demonstrations with this build");
  for (const auto& m : nlohmann::json::parse(data.GetStringAttr("metric_names")))
    info_.metric_names.push_back(m.get<std::string>());
  for (const auto& a : nlohmann::json::parse(data.GetStringAttr("action_names")))
    info_.action_names.push_back(a.get<std::string>());
  info_.total_samples = data.GetIntAttr("total");
  info_.created_by = data.HasAttr("created_by") ? data.GetStringAttr("created_by") : "";
  int n = 0;
  while (data.Has("demo_" + std::to_string(n))) ++n;
  APPL_CHECK(n > 0, "'", p, "': /data holds no demo_0 group");
  APPL_CHECK(static_cast<size_t>(n) == data.Children().size(), "'", p,
             "': /data must hold only demo_0 .. demo_", n - 1, " (robomimic layout)");
  info_.num_demos = n;
  if (root.Has("mask")) info_.masks = root.OpenGroup("mask").Children();
}

const tasks::Task& DemoReader::task() const {
  APPL_CHECK(task_ != nullptr, "'", info_.path, "' holds demonstrations of the long-horizon task '",
             info_.task, "'; this needs a single-skill task");
  return *task_;
}

const tasks::panda::LongHorizonTask& DemoReader::long_horizon_task() const {
  APPL_CHECK(lh_task_ != nullptr, "'", info_.path, "' holds demonstrations of the single-skill task '",
             info_.task, "'; this needs a long-horizon task");
  return *lh_task_;
}

DemoEpisode DemoReader::Read(int k) const {
  APPL_CHECK(k >= 0 && k < info_.num_demos, "episode ", k, " is out of range: '", info_.path,
             "' holds ", info_.num_demos, " demonstrations (0..", info_.num_demos - 1, ")");
  const h5::Group g = file_.root().OpenGroup("data").OpenGroup("demo_" + std::to_string(k));
  const std::string where = "'" + info_.path + "': demo_" + std::to_string(k);
  DemoEpisode e;
  e.index = k;
  try {
    e.layout_json = nlohmann::json::parse(g.GetStringAttr("layout"));
  } catch (const nlohmann::json::exception& ex) {
    throw Error(where + ".layout is not valid JSON: " + ex.what());
  }
  e.layout_id = g.GetStringAttr("layout_id");
  if (task_) {
    e.layout = tasks::Layout::FromJson(e.layout_json);
    APPL_CHECK(e.layout.task == info_.task, where, " is a layout of task '", e.layout.task,
               "', the file is for '", info_.task, "'");
    tasks::ValidateLayout(task_->info().factors, e.layout);
  } else {
    e.panda_layout = tasks::panda::PandaLayout::FromJson(e.layout_json);
    lh_task_->ValidateLayout(e.panda_layout);
  }
  e.scene_sha256 = g.GetStringAttr("scene_sha256");
  e.success_step = static_cast<int>(g.GetIntAttr("success_step"));
  const int64_t n = g.GetIntAttr("num_samples");
  e.actions = g.ReadMatrix("actions");
  e.states = g.ReadMatrix("states");
  e.metrics = g.ReadMatrix("metrics");
  e.final_state = g.ReadMatrix("final_state").values;
  const int64_t a = static_cast<int64_t>(info_.action_names.size());
  APPL_CHECK(e.actions.rows == n && e.actions.cols == a, where, "/actions has shape (", e.actions.rows, ", ",
             e.actions.cols, "); expected (", n, ", ", a, ")");
  APPL_CHECK(e.states.rows == n && e.states.cols == static_cast<int64_t>(e.final_state.size()), where,
             "/states has shape (", e.states.rows, ", ", e.states.cols, "); expected (", n, ", ",
             e.final_state.size(), ")");
  if (lh_task_) {
    for (const auto& [name, cols] : {std::pair<const char*, int64_t>{"tcp_targets", 10}, {"joint_commands", 8}}) {
      h5::Matrix m = g.ReadMatrix(name);
      APPL_CHECK(m.rows == n && m.cols == cols, where, "/", name, " has shape (", m.rows, ", ", m.cols,
                 "); expected (", n, ", ", cols, ")");
      e.extra[name] = std::move(m);
    }
  }
  // Observation fields, reassembled in schema order.
  const auto& schema = info_.schema;
  e.obs.rows = n;
  e.obs.cols = schema.dim();
  e.obs.values.assign(static_cast<size_t>(n * schema.dim()), 0.0);
  const h5::Group obs = g.OpenGroup("obs");
  for (const auto& f : schema.fields()) {
    const h5::Matrix m = obs.ReadMatrix(f.name);
    APPL_CHECK(m.rows == n && m.cols == f.dim, where, "/obs/", f.name, " has shape (", m.rows, ", ", m.cols,
               "); expected (", n, ", ", f.dim, ")");
    const int off = schema.OffsetOf(f.name);
    for (int64_t r = 0; r < n; ++r)
      for (int c = 0; c < f.dim; ++c) e.obs.values[r * schema.dim() + off + c] = m.values[r * f.dim + c];
  }
  return e;
}

}  // namespace appl::data
