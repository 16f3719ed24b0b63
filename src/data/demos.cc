#include "appl/data/demos.h"

#include "appl/core/atomic_file.h"
#include "appl/core/error.h"
#include "appl/sim/state.h"
#include "appl/tasks/env.h"
#include "appl/tasks/registry.h"

namespace appl::data {
namespace {

nlohmann::json StateLayoutJson(const tasks::Task& task, const tasks::Layout& layout) {
  // The state layout depends only on the model's sizes, which are fixed per task.
  tasks::Env env(task, layout);
  nlohmann::json j = nlohmann::json::array();
  for (const auto& seg : sim::StateLayout(env.m()))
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

}  // namespace

void WriteDemos(const std::filesystem::path& path, const tasks::Task& task,
                const std::vector<tasks::EpisodeRecord>& episodes, const std::string& created_by) {
  APPL_CHECK(!episodes.empty(), "no episodes to write to '", path.string(), "'");
  const auto& info = task.info();
  for (size_t k = 0; k < episodes.size(); ++k) {
    const auto& e = episodes[k];
    APPL_CHECK(e.layout.task == task.name(), "episode ", k, " belongs to task '", e.layout.task,
               "', not '", task.name(), "'");
    APPL_CHECK(e.success, "episode ", k, " (layout ", e.layout.Id(),
               ") is unsuccessful; refusing to store it as a demonstration");
    APPL_CHECK(e.steps > 0 && static_cast<int>(e.actions.size()) == e.steps &&
                   e.obs.size() == e.actions.size() && e.states.size() == e.actions.size() &&
                   !e.final_state.empty(),
               "episode ", k, " was run without recording per-step rows");
  }

  AtomicOutput out(path);
  {
    h5::File file = h5::File::Create(out.temp_path());
    const h5::Group data = file.root().CreateGroup("data");
    int64_t total = 0;
    for (size_t k = 0; k < episodes.size(); ++k) {
      const auto& e = episodes[k];
      const int n = e.steps;
      const h5::Group g = data.CreateGroup("demo_" + std::to_string(k));
      g.SetAttr("num_samples", static_cast<int64_t>(n));
      g.SetAttr("layout", e.layout.ToJson().dump());
      g.SetAttr("split", e.layout.split);
      g.SetAttr("cell", std::string(tasks::CellName(e.layout.cell)));
      g.SetAttr("index", static_cast<int64_t>(e.layout.index));
      g.SetAttr("seed", std::to_string(e.layout.seed));  // uint64 as text: exact everywhere
      g.SetAttr("factors", std::vector<double>{e.layout.factors[0], e.layout.factors[1]});
      g.SetAttr("success_step", static_cast<int64_t>(e.success_step));
      g.SetAttr("scene_sha256", e.scene_hash);

      const h5::Group obs = g.CreateGroup("obs");
      for (const auto& f : info.schema.fields()) {
        const int off = info.schema.OffsetOf(f.name);
        std::vector<double> col;
        col.reserve(static_cast<size_t>(n) * f.dim);
        for (const auto& row : e.obs) col.insert(col.end(), row.begin() + off, row.begin() + off + f.dim);
        obs.WriteMatrix(f.name, col.data(), n, f.dim);
      }
      std::vector<double> actions;
      for (const auto& a : e.actions) actions.insert(actions.end(), a.begin(), a.end());
      g.WriteMatrix("actions", actions.data(), n, 4);
      const size_t s = e.final_state.size();
      const std::vector<double> states = Flatten(e.states, s);
      g.WriteMatrix("states", states.data(), n, static_cast<int64_t>(s));
      g.WriteVector("final_state", e.final_state);
      const std::vector<double> metrics = Flatten(e.metrics, info.metrics.size());
      g.WriteMatrix("metrics", metrics.data(), n, static_cast<int64_t>(info.metrics.size()));
      std::vector<double> rewards(n, 0.0), dones(n, 0.0);
      rewards[e.success_step - 1] = 1.0;
      dones[n - 1] = 1.0;
      g.WriteVector("rewards", rewards);
      g.WriteVector("dones", dones);
      total += n;
    }
    nlohmann::json metric_names = nlohmann::json::array();
    for (const auto& m : info.metrics) metric_names.push_back(m.name);
    const nlohmann::json env_args = {
        {"env_name", task.name()},
        {"type", 2},
        {"env_kwargs",
         {{"task", task.name()}, {"native_id", info.native_id}, {"control_hz", 80},
          {"frame_skip", 5}, {"max_steps", info.max_steps}}}};
    data.SetAttr("total", total);
    data.SetAttr("env_args", env_args.dump());
    data.SetAttr("appl_format", kDemoFormat);
    data.SetAttr("appl_version", static_cast<int64_t>(kDemoFormatVersion));
    data.SetAttr("task", task.name());
    data.SetAttr("schema", info.schema.ToJson().dump());
    data.SetAttr("state_layout", StateLayoutJson(task, episodes[0].layout).dump());
    data.SetAttr("metric_names", metric_names.dump());
    data.SetAttr("action_names", nlohmann::json({"dx", "dy", "dz", "g"}).dump());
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

DemoReader::DemoReader(const std::filesystem::path& path)
    : file_(h5::File::OpenReadOnly(path)) {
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
             ")");
  info_.task = data.GetStringAttr("task");
  task_ = &tasks::FindTask(info_.task);
  nlohmann::json schema_json;
  try {
    schema_json = nlohmann::json::parse(data.GetStringAttr("schema"));
  } catch (const nlohmann::json::exception& e) {
    throw Error("'" + p + "': /data.schema is not valid JSON: " + e.what());
  }
  info_.schema = ObservationSchema::FromJson(schema_json);
  APPL_CHECK(info_.schema == task_->info().schema, "'", p, "': the observation schema stored for task '",
             info_.task, "' differs from this build's schema (stored D = ", info_.schema.dim(),
             ", expected D = ", task_->info().schema.dim(),
             "); re-record the demonstrations with this build");
  for (const auto& m : nlohmann::json::parse(data.GetStringAttr("metric_names")))
    info_.metric_names.push_back(m.get<std::string>());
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

DemoEpisode DemoReader::Read(int k) const {
  APPL_CHECK(k >= 0 && k < info_.num_demos, "episode ", k, " is out of range: '", info_.path,
             "' holds ", info_.num_demos, " demonstrations (0..", info_.num_demos - 1, ")");
  const h5::Group g = file_.root().OpenGroup("data").OpenGroup("demo_" + std::to_string(k));
  DemoEpisode e;
  e.index = k;
  try {
    e.layout = tasks::Layout::FromJson(nlohmann::json::parse(g.GetStringAttr("layout")));
  } catch (const nlohmann::json::exception& ex) {
    throw Error("'" + info_.path + "': demo_" + std::to_string(k) +
                ".layout is not valid JSON: " + ex.what());
  }
  APPL_CHECK(e.layout.task == info_.task, "'", info_.path, "': demo_", k, " is a layout of task '",
             e.layout.task, "', the file is for '", info_.task, "'");
  tasks::ValidateLayout(task_->info().factors, e.layout);
  e.scene_sha256 = g.GetStringAttr("scene_sha256");
  e.success_step = static_cast<int>(g.GetIntAttr("success_step"));
  const int64_t n = g.GetIntAttr("num_samples");
  e.actions = g.ReadMatrix("actions");
  e.states = g.ReadMatrix("states");
  e.metrics = g.ReadMatrix("metrics");
  const h5::Matrix fs = g.ReadMatrix("final_state");
  e.final_state = fs.values;
  APPL_CHECK(e.actions.rows == n && e.actions.cols == 4, "'", info_.path, "': demo_", k,
             "/actions has shape (", e.actions.rows, ", ", e.actions.cols, "); expected (", n, ", 4)");
  APPL_CHECK(e.states.rows == n && e.states.cols == static_cast<int64_t>(e.final_state.size()),
             "'", info_.path, "': demo_", k, "/states has shape (", e.states.rows, ", ",
             e.states.cols, "); expected (", n, ", ", e.final_state.size(), ")");
  // Observation fields, reassembled in schema order.
  const auto& schema = info_.schema;
  e.obs.rows = n;
  e.obs.cols = schema.dim();
  e.obs.values.assign(static_cast<size_t>(n * schema.dim()), 0.0);
  const h5::Group obs = g.OpenGroup("obs");
  for (const auto& f : schema.fields()) {
    const h5::Matrix m = obs.ReadMatrix(f.name);
    APPL_CHECK(m.rows == n && m.cols == f.dim, "'", info_.path, "': demo_", k, "/obs/", f.name,
               " has shape (", m.rows, ", ", m.cols, "); expected (", n, ", ", f.dim, ")");
    const int off = schema.OffsetOf(f.name);
    for (int64_t r = 0; r < n; ++r)
      for (int c = 0; c < f.dim; ++c) e.obs.values[r * schema.dim() + off + c] = m.values[r * f.dim + c];
  }
  return e;
}

}  // namespace appl::data
