#include "appl/policy/dataset.h"

#include <algorithm>
#include <cstring>

#include "appl/core/error.h"
#include "appl/core/hash.h"
#include "appl/data/demos.h"

namespace appl::policy {

int64_t TrainingSet::total_steps() const {
  int64_t n = 0;
  for (const auto& e : episodes) n += e.length;
  return n;
}

void HashTrainingSet(TrainingSet& set) {
  std::string bytes;
  for (const auto& e : set.episodes) {
    bytes.append(reinterpret_cast<const char*>(e.obs.data()), e.obs.size() * sizeof(float));
    bytes.append(reinterpret_cast<const char*>(e.actions.data()), e.actions.size() * sizeof(float));
    // Context rows change the windows; sets without them keep the hash they always had.
    if (e.context != 0) bytes += "context=" + std::to_string(e.context) + ";";
  }
  set.data_sha256 = Sha256Hex(bytes);
}

std::vector<prior::Trajectory> ToTrajectories(const TrainingSet& set, const prior::Program& program) {
  std::vector<prior::Trajectory> out;
  for (const Episode& e : set.episodes) {
    prior::Trajectory t;
    t.length = e.length;
    t.obs.assign(e.obs.begin(), e.obs.end());
    t.actions.assign(e.actions.begin(), e.actions.end());
    if (!program.args().empty()) t.args = program.Bind(program.TrainingArgs(e.roles));
    out.push_back(std::move(t));
  }
  return out;
}

TrainingSet LoadTrainingSet(const std::filesystem::path& demos, int n_demos) {
  data::DemoReader reader(demos);
  const auto& info = reader.info();
  APPL_CHECK(n_demos >= 1 && n_demos <= info.num_demos, "--demos ", n_demos, ": '", info.path,
             "' holds ", info.num_demos, " demonstrations; expected a count in [1, ", info.num_demos, "]");
  TrainingSet set;
  set.task = info.task;
  set.schema = info.schema;
  set.obs_dim = info.schema.dim();
  set.action_schema = *reader.task().spec().action_schema;
  set.source = info.path;
  for (int k = 0; k < n_demos; ++k) {
    const data::DemoEpisode e = reader.Read(k);
    if (k == 0) set.action_dim = static_cast<int>(e.actions.cols);
    APPL_CHECK(e.actions.cols == set.action_dim, "'", info.path, "': demo_", k, " has ",
               e.actions.cols, "-dim actions; demo_0 has ", set.action_dim);
    Episode ep;
    ep.length = e.steps();
    ep.obs.assign(e.obs.values.begin(), e.obs.values.end());
    ep.actions.assign(e.actions.values.begin(), e.actions.values.end());
    set.episodes.push_back(std::move(ep));
    set.demo_indices.push_back(k);
  }
  APPL_CHECK(set.action_dim == set.action_schema.dim(), "'", info.path, "': actions have ", set.action_dim,
             " columns; the ", info.suite, " action layout has ", set.action_schema.dim());
  HashTrainingSet(set);
  return set;
}

WindowSampler::WindowSampler(const TrainingSet& set, int n_obs_steps, int horizon, int n_action_steps)
    : set_(set), n_obs_(n_obs_steps), horizon_(horizon) {
  APPL_CHECK(!set.episodes.empty(), "training set is empty: no episodes");
  const int pad_before = n_obs_steps - 1, pad_after = n_action_steps - 1;
  for (size_t e = 0; e < set.episodes.size(); ++e) {
    const int len = set.episodes[e].length;
    APPL_CHECK(len > 0, "training set: episode ", e, " is empty");
    APPL_CHECK(set.episodes[e].obs.size() == static_cast<size_t>(len) * set.obs_dim &&
                   set.episodes[e].actions.size() == static_cast<size_t>(len) * set.action_dim,
               "training set: episode ", e, " has inconsistent sizes");
    APPL_CHECK(set.episodes[e].context >= 0 && set.episodes[e].context < len, "training set: episode ", e,
               " has context = ", set.episodes[e].context, " rows; must lie in [0, ", len, ")");
    const int first = set.episodes[e].context - pad_before;
    for (int s = first; s <= len - horizon + pad_after; ++s)
      windows_.push_back({static_cast<int>(e), s});
  }
  APPL_CHECK(!windows_.empty(), "training set: no window of horizon ", horizon,
             " fits (every episode is shorter than horizon - n_action_steps + 1 = ",
             horizon - n_action_steps + 1, " steps)");
}

void WindowSampler::Fill(size_t w, float* obs, float* actions) const {
  const Window& win = windows_[w];
  const Episode& e = set_.episodes[win.episode];
  const int d = set_.obs_dim, a = set_.action_dim;
  for (int k = 0; k < horizon_; ++k) {
    const int t = std::clamp(win.start + k, 0, e.length - 1);
    std::memcpy(actions + static_cast<size_t>(k) * a, &e.actions[static_cast<size_t>(t) * a], sizeof(float) * a);
    if (k < n_obs_) std::memcpy(obs + static_cast<size_t>(k) * d, &e.obs[static_cast<size_t>(t) * d], sizeof(float) * d);
  }
}

}  // namespace appl::policy
