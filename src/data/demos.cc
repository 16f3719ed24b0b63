#include "appl/data/demos.h"

#include "appl/core/atomic_file.h"
#include "appl/core/error.h"
#include "appl/sim/state.h"
#include <cmath>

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

// One episode as stored.
struct EpisodeRows {
  const tasks::EpisodeRecord* rec = nullptr;
  std::map<std::string, std::string> string_attrs;  // from the layout's JSON
  std::map<std::string, int64_t> int_attrs;
  std::map<std::string, std::vector<double>> double_attrs;
  std::vector<double> actions;  // N × action_dim
  int action_dim = 0;
  std::map<std::string, std::pair<std::vector<double>, int>> extra;  // name -> (values, cols)
};

// What the file as a whole records.
struct FileMeta {
  std::string suite, task;
  const ObservationSchema* schema = nullptr;
  std::vector<std::string> metric_names, predicate_names, action_names;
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
      const tasks::EpisodeRecord& rec = *e.rec;
      const int n = rec.steps;
      const h5::Group g = data.CreateGroup("demo_" + std::to_string(k));
      g.SetAttr("num_samples", static_cast<int64_t>(n));
      g.SetAttr("layout", rec.layout.dump());
      g.SetAttr("layout_id", rec.layout_id);
      // uint64 as text: exact everywhere
      g.SetAttr("seed", std::to_string(rec.layout.value("seed", uint64_t{0})));
      for (const auto& [key, v] : e.string_attrs) g.SetAttr(key, v);
      for (const auto& [key, v] : e.int_attrs) g.SetAttr(key, v);
      for (const auto& [key, v] : e.double_attrs) g.SetAttr(key, v);
      g.SetAttr("success_step", static_cast<int64_t>(rec.success_step));
      g.SetAttr("scene_sha256", rec.scene_hash);

      const h5::Group obs = g.CreateGroup("obs");
      for (const auto& f : meta.schema->fields()) {
        const int off = meta.schema->OffsetOf(f.name);
        std::vector<double> col;
        col.reserve(static_cast<size_t>(n) * f.dim);
        for (const auto& row : rec.obs) col.insert(col.end(), row.begin() + off, row.begin() + off + f.dim);
        obs.WriteMatrix(f.name, col.data(), n, f.dim);
      }
      g.WriteMatrix("actions", e.actions.data(), n, e.action_dim);
      for (const auto& [name, values] : e.extra) g.WriteMatrix(name, values.first.data(), n, values.second);
      const size_t s = rec.final_state.size();
      const std::vector<double> states = Flatten(rec.states, s);
      g.WriteMatrix("states", states.data(), n, static_cast<int64_t>(s));
      g.WriteVector("final_state", rec.final_state);
      const std::vector<double> metrics = Flatten(rec.metrics, meta.metric_names.size());
      g.WriteMatrix("metrics", metrics.data(), n, static_cast<int64_t>(meta.metric_names.size()));
      const size_t p = meta.predicate_names.size();
      std::vector<double> predicates;
      predicates.reserve(static_cast<size_t>(n) * p);
      for (const auto& row : rec.predicates) {
        APPL_DEMAND(row.size() == p);
        predicates.insert(predicates.end(), row.begin(), row.end());
      }
      g.WriteMatrix("predicates", predicates.data(), n, static_cast<int64_t>(p));
      std::vector<double> rewards(n, 0.0), dones(n, 0.0);
      rewards[rec.success_step - 1] = 1.0;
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
    data.SetAttr("predicate_names", nlohmann::json(meta.predicate_names).dump());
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

void CheckRecorded(size_t k, const tasks::EpisodeRecord& e, const tasks::Task& task) {
  const std::string task_name = e.layout.value("task", std::string());
  APPL_CHECK(task_name == task.name(), "episode ", k, " belongs to task '", task_name, "', not '",
             task.name(), "'");
  APPL_CHECK(e.success, "episode ", k, " (layout ", e.layout_id,
             ") is unsuccessful; refusing to store it as a demonstration");
  const size_t n = e.obs.size();
  APPL_CHECK(e.steps > 0 && n == static_cast<size_t>(e.steps) && e.states.size() == n &&
                 e.metrics.size() == n && e.predicates.size() == n && !e.final_state.empty(),
             "episode ", k, " (layout ", e.layout_id, ") was run without recording per-step rows and states");
  APPL_CHECK(e.actions.size() == n && e.commands.size() == n && e.realized.size() == n, "episode ", k,
             " has ", e.actions.size(), " actions for ", n, " observations");
}

std::vector<double> FlattenRows(const std::vector<std::vector<double>>& rows, const ObservationSchema& schema) {
  return Flatten(rows, static_cast<size_t>(schema.dim()));
}

}  // namespace

void WriteDemos(const std::filesystem::path& path, const tasks::Task& task,
                const std::vector<tasks::EpisodeRecord>& episodes, const std::string& created_by) {
  APPL_CHECK(!episodes.empty(), "no episodes to write to '", path.string(), "'");
  const tasks::TaskSpec& spec = task.spec();
  std::vector<EpisodeRows> rows;
  for (size_t k = 0; k < episodes.size(); ++k) {
    const auto& e = episodes[k];
    CheckRecorded(k, e, task);
    EpisodeRows r;
    r.rec = &e;
    // The layout's own fields as attributes too (single-skill: split, cell, index, factors).
    for (const auto& [key, v] : e.layout.items()) {
      if (key == "task" || key == "seed" || key == "id") continue;
      if (v.is_string()) r.string_attrs[key] = v.get<std::string>();
      else if (v.is_number_integer()) r.int_attrs[key] = v.get<int64_t>();
      else if (v.is_array()) r.double_attrs[key] = v.get<std::vector<double>>();
    }
    r.action_dim = spec.action_schema->dim();
    // Where actions are commands the commands are stored (what a replay applies); else
    // the actions the commands realized.
    r.actions = FlattenRows(spec.actions_are_commands() ? e.commands : e.realized, *spec.action_schema);
    if (!spec.actions_are_commands()) {
      r.extra[kTargetsDataset] = {FlattenRows(e.actions, *spec.action_schema), spec.action_schema->dim()};
      r.extra[kCommandsDataset] = {FlattenRows(e.commands, *spec.command_schema), spec.command_schema->dim()};
    }
    rows.push_back(std::move(r));
  }
  FileMeta meta;
  meta.suite = std::string(tasks::SuiteName(spec.suite));
  meta.task = task.name();
  meta.schema = &spec.schema;
  for (const auto& m : spec.metrics) meta.metric_names.push_back(m.name);
  for (const auto& p : spec.predicates) meta.predicate_names.push_back(p.name);
  meta.action_names = spec.action_names;
  meta.env_kwargs = task.SimulatorSettings();
  meta.env_kwargs["task"] = task.name();
  meta.env_kwargs["suite"] = meta.suite;
  meta.env_kwargs["control_hz"] = static_cast<int>(std::lround(spec.control_hz));
  meta.env_kwargs["max_steps"] = spec.max_steps;
  // The state layout depends on model sizes only.
  meta.state_layout = StateLayoutJson(task.MakeEnv(episodes[0].layout)->m());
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
  tasks::Suite suite;
  try {
    suite = tasks::ParseSuite(info_.suite);
  } catch (const Error& e) {
    throw Error("'" + p + "': /data." + e.what());
  }
  task_ = suite == tasks::Suite::kSingleSkill
              ? static_cast<const tasks::Task*>(&tasks::FindSingleSkillTask(info_.task))
              : &tasks::panda::FindLongHorizonTask(info_.task);
  const ObservationSchema* expected = &task_->spec().schema;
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
  if (data.HasAttr("predicate_names")) {
    for (const auto& m : nlohmann::json::parse(data.GetStringAttr("predicate_names")))
      info_.predicate_names.push_back(m.get<std::string>());
  }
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

const tasks::SingleSkillTask& DemoReader::single_skill_task() const {
  APPL_CHECK(!long_horizon(), "'", info_.path, "' holds demonstrations of the long-horizon task '",
             info_.task, "'; this needs a single-skill task");
  return static_cast<const tasks::SingleSkillTask&>(*task_);
}

const tasks::panda::LongHorizonTask& DemoReader::long_horizon_task() const {
  APPL_CHECK(long_horizon(), "'", info_.path, "' holds demonstrations of the single-skill task '",
             info_.task, "'; this needs a long-horizon task");
  return static_cast<const tasks::panda::LongHorizonTask&>(*task_);
}

DemoEpisode DemoReader::Read(int k) const {
  APPL_CHECK(k >= 0 && k < info_.num_demos, "episode ", k, " is out of range: '", info_.path,
             "' holds ", info_.num_demos, " demonstrations (0..", info_.num_demos - 1, ")");
  const h5::Group g = file_.root().OpenGroup("data").OpenGroup("demo_" + std::to_string(k));
  const std::string where = "'" + info_.path + "': demo_" + std::to_string(k);
  DemoEpisode e;
  e.index = k;
  try {
    e.layout = nlohmann::json::parse(g.GetStringAttr("layout"));
  } catch (const nlohmann::json::exception& ex) {
    throw Error(where + ".layout is not valid JSON: " + ex.what());
  }
  e.layout_id = g.GetStringAttr("layout_id");
  const std::string layout_task = e.layout.is_object() ? e.layout.value("task", std::string()) : "";
  APPL_CHECK(layout_task == info_.task, where, " is a layout of task '", layout_task,
             "', the file is for '", info_.task, "'");
  if (long_horizon()) {
    long_horizon_task().ValidateLayout(tasks::panda::PandaLayout::FromJson(e.layout));
  } else {
    tasks::ValidateLayout(single_skill_task().info().factors, tasks::Layout::FromJson(e.layout));
  }
  e.scene_sha256 = g.GetStringAttr("scene_sha256");
  e.success_step = static_cast<int>(g.GetIntAttr("success_step"));
  const int64_t n = g.GetIntAttr("num_samples");
  e.actions = g.ReadMatrix("actions");
  e.states = g.ReadMatrix("states");
  e.metrics = g.ReadMatrix("metrics");
  if (!info_.predicate_names.empty()) {
    e.predicates = g.ReadMatrix("predicates");
    APPL_CHECK(e.predicates.rows == n && e.predicates.cols == static_cast<int64_t>(info_.predicate_names.size()),
               where, "/predicates has shape (", e.predicates.rows, ", ", e.predicates.cols, "); expected (", n,
               ", ", info_.predicate_names.size(), ")");
  }
  e.final_state = g.ReadMatrix("final_state").values;
  const int64_t a = static_cast<int64_t>(info_.action_names.size());
  APPL_CHECK(e.actions.rows == n && e.actions.cols == a, where, "/actions has shape (", e.actions.rows, ", ",
             e.actions.cols, "); expected (", n, ", ", a, ")");
  APPL_CHECK(e.states.rows == n && e.states.cols == static_cast<int64_t>(e.final_state.size()), where,
             "/states has shape (", e.states.rows, ", ", e.states.cols, "); expected (", n, ", ",
             e.final_state.size(), ")");
  const tasks::TaskSpec& spec = task_->spec();
  if (spec.actions_are_commands()) {
    e.commands = e.actions;
  } else {
    for (const auto& [name, cols] : {std::pair<const char*, int64_t>{kTargetsDataset, spec.action_schema->dim()},
                                     {kCommandsDataset, spec.command_schema->dim()}}) {
      h5::Matrix m = g.ReadMatrix(name);
      APPL_CHECK(m.rows == n && m.cols == cols, where, "/", name, " has shape (", m.rows, ", ", m.cols,
                 "); expected (", n, ", ", cols, ")");
      e.extra[name] = std::move(m);
    }
    e.commands = e.extra.at(kCommandsDataset);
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
