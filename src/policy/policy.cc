#include "appl/policy/policy.h"

#include "appl/core/atomic_file.h"
#include "appl/core/error.h"
#include "appl/core/hash.h"
#include "appl/core/rng.h"
#include "appl/policy/network.h"
#include "appl/policy/normalizer.h"
#include "appl/policy/scheduler.h"
#include "appl/policy/serialize.h"

namespace appl::policy {
namespace fs = std::filesystem;

struct Policy::Impl {
  Manifest manifest;
  Normalizer obs_norm, act_norm;
  StateHistoryNetwork net{nullptr};
  std::unique_ptr<NoiseSchedule> schedule;
  std::unique_ptr<Sampler> sampler;
};

Policy::Policy() : impl_(std::make_unique<Impl>()) {}
Policy::~Policy() = default;
Policy::Policy(Policy&&) noexcept = default;
Policy& Policy::operator=(Policy&&) noexcept = default;

const Manifest& Policy::manifest() const { return impl_->manifest; }

Policy Policy::Load(const fs::path& dir) {
  Policy p;
  Impl& s = *p.impl_;
  s.manifest = ReadManifest(dir);
  const Manifest& m = s.manifest;
  APPL_CHECK(m.network_kind == "state-history", "'", dir.string(), "': network kind '",
             m.network_kind, "' is not supported by this build");
  nlohmann::json norm;
  try {
    norm = nlohmann::json::parse(ReadFile(dir / "normalizer.json"));
  } catch (const nlohmann::json::exception& e) {
    throw Error("'" + (dir / "normalizer.json").string() + "' is not valid JSON: " + e.what());
  }
  APPL_CHECK(norm.contains("obs") && norm.contains("action"), "'", (dir / "normalizer.json").string(),
             "': expected 'obs' and 'action' normalizers");
  s.obs_norm = Normalizer::FromJson(norm["obs"], "normalizer.json: obs");
  s.act_norm = Normalizer::FromJson(norm["action"], "normalizer.json: action");
  APPL_CHECK(s.obs_norm.dim() == m.obs_dim && s.act_norm.dim() == m.action_dim, "'", dir.string(),
             "': normalizer dimensions (", s.obs_norm.dim(), ", ", s.act_norm.dim(),
             ") differ from the manifest's (", m.obs_dim, ", ", m.action_dim, ")");
  const fs::path weights = dir / "weights.pt";
  APPL_CHECK(fs::exists(weights), "'", dir.string(), "': weights.pt is missing");
  APPL_CHECK(Sha256Hex(ReadFile(weights)) == m.weights_sha256, "'", weights.string(),
             "' does not match the manifest's weights_sha256 (modified or corrupt)");
  s.net = StateHistoryNetwork(m.obs_dim, m.action_dim, m.recipe.n_obs_steps, m.recipe.network);
  try {
    torch::serialize::InputArchive archive;
    archive.load_from(weights.string());
    LoadChecked(*s.net, archive, "'" + weights.string() + "'");
  } catch (const c10::Error& e) {
    throw Error("'" + weights.string() + "' does not fit the network in the manifest: " +
                e.what_without_backtrace());
  }
  s.net->eval();
  s.schedule = std::make_unique<NoiseSchedule>(m.recipe.train_diffusion_steps, m.recipe.beta_schedule);
  s.sampler = std::make_unique<Sampler>(*s.schedule, m.recipe.sampler, m.recipe.sampling_steps,
                                        m.recipe.clip_sample);
  return p;
}

std::vector<double> Policy::PredictChunk(const std::vector<double>& histories,
                                         const std::vector<Rng*>& rngs) const {
  const int batch = static_cast<int>(rngs.size());
  const Impl& s = *impl_;
  const Recipe& r = s.manifest.recipe;
  const int to = r.n_obs_steps, d = s.manifest.obs_dim, a = s.manifest.action_dim;
  APPL_CHECK(batch >= 1 && histories.size() == static_cast<size_t>(batch) * to * d,
             "policy: expected ", batch, " histories of ", to, " x ", d, " values, got ",
             histories.size(), " values");
  torch::InferenceMode guard;
  std::vector<float> obs(histories.begin(), histories.end());
  s.obs_norm.Normalize(obs.data(), static_cast<size_t>(batch) * to);
  auto obs_t = torch::from_blob(obs.data(), {batch, to, d}, torch::kFloat32);
  auto& net = const_cast<StateHistoryNetwork&>(s.net);
  auto cond = net->Encode(obs_t);
  auto& unet = net->unet();
  const PreparedCondition prepared = unet->PrepareCondition(cond);
  auto x = NormalTensor({batch, r.horizon, a}, rngs);
  for (int64_t t : s.sampler->timesteps()) {
    auto eps = unet->Denoise(x, t, prepared);
    x = s.sampler->Step(eps, t, x, rngs);
  }
  auto slice = x.narrow(1, to - 1, r.n_action_steps).contiguous();
  std::vector<float> act(slice.data_ptr<float>(), slice.data_ptr<float>() + slice.numel());
  s.act_norm.Unnormalize(act.data(), static_cast<size_t>(batch) * r.n_action_steps);
  return std::vector<double>(act.begin(), act.end());
}

}  // namespace appl::policy
