#include "appl/policy/policy.h"

#include <optional>

#include "appl/core/atomic_file.h"
#include "appl/core/error.h"
#include "appl/core/rng.h"
#include "appl/policy/network.h"
#include "appl/policy/normalizer.h"
#include "appl/policy/scheduler.h"
#include "appl/policy/serialize.h"

namespace appl::policy {
namespace fs = std::filesystem;

struct Policy::Impl {
  Manifest manifest;
  std::optional<prior::Program> program;
  prior::Support support;
  Normalizer in_norm, act_norm;
  PriorNetwork net{nullptr};
  std::unique_ptr<NoiseSchedule> schedule;
  std::unique_ptr<Sampler> sampler;
};

Policy::Policy() : impl_(std::make_unique<Impl>()) {}
Policy::~Policy() = default;
Policy::Policy(Policy&&) noexcept = default;
Policy& Policy::operator=(Policy&&) noexcept = default;

const Manifest& Policy::manifest() const { return impl_->manifest; }
const prior::Program& Policy::program() const { return *impl_->program; }
const prior::Support& Policy::support() const { return impl_->support; }

namespace {
nlohmann::json ReadJson(const fs::path& path) {
  try {
    return nlohmann::json::parse(ReadFile(path));
  } catch (const nlohmann::json::exception& e) {
    throw Error("'" + path.string() + "' is not valid JSON: " + e.what());
  }
}
}  // namespace

Policy Policy::Load(const fs::path& dir) {
  Policy p;
  Impl& s = *p.impl_;
  s.manifest = ReadManifest(dir);
  const Manifest& m = s.manifest;
  APPL_CHECK(m.network_kind == "prior", "'", dir.string(), "': network kind '", m.network_kind,
             "' is not supported by this build");
  VerifyPackage(dir, m);
  s.program = prior::Program::Compile(ReadJson(dir / "prior.json"), m.schema, m.action_schema, "prior.json");
  APPL_CHECK(s.program->Sha256() == m.prior_sha256 && !s.program->needs_fit(), "'", dir.string(),
             "': prior.json is not the program the manifest records (", m.prior_id, ")");
  APPL_CHECK(s.program->input_dim() == m.input_dim && s.program->cond_dim() == m.cond_dim, "'", dir.string(),
             "': prior.json gives input/condition widths (", s.program->input_dim(), ", ", s.program->cond_dim(),
             "); the manifest records (", m.input_dim, ", ", m.cond_dim, ")");
  s.support = prior::Support::FromJson(ReadJson(dir / "SUPPORT.json"));
  const nlohmann::json norm = ReadJson(dir / "normalizer.json");
  APPL_CHECK(norm.contains("input") && norm.contains("action"), "'", (dir / "normalizer.json").string(),
             "': expected 'input' and 'action' normalizers");
  s.in_norm = Normalizer::FromJson(norm["input"], "normalizer.json: input");
  s.act_norm = Normalizer::FromJson(norm["action"], "normalizer.json: action");
  APPL_CHECK(s.in_norm.dim() == m.input_dim && s.act_norm.dim() == m.action_dim, "'", dir.string(),
             "': normalizer dimensions (", s.in_norm.dim(), ", ", s.act_norm.dim(),
             ") differ from the manifest's (", m.input_dim, ", ", m.action_dim, ")");
  const fs::path weights = dir / "weights.pt";
  s.net = PriorNetwork(*s.program, m.action_dim, m.recipe.network);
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

std::vector<double> Policy::PredictChunk(const std::vector<prior::Timeline>& timelines,
                                         const std::vector<Rng*>& rngs) const {
  const int batch = static_cast<int>(rngs.size());
  const Impl& s = *impl_;
  const Recipe& r = s.manifest.recipe;
  const int to = r.n_obs_steps, d = s.manifest.input_dim, a = s.manifest.action_dim;
  APPL_CHECK(batch >= 1 && timelines.size() == rngs.size(), "policy: ", timelines.size(), " timelines for ",
             rngs.size(), " noise streams");
  torch::InferenceMode guard;
  std::vector<float> phi(static_cast<size_t>(batch) * d), gate(phi.size());
  std::vector<double> p(d), g(d);
  for (int b = 0; b < batch; ++b) {
    const prior::Timeline& tl = timelines[b];
    s.program->Inputs(tl, tl.length - 1, p.data(), g.data());
    for (int j = 0; j < d; ++j) {
      phi[static_cast<size_t>(b) * d + j] = static_cast<float>(p[j]);
      gate[static_cast<size_t>(b) * d + j] = static_cast<float>(g[j]);
    }
  }
  s.in_norm.Normalize(phi.data(), static_cast<size_t>(batch));
  for (size_t i = 0; i < phi.size(); ++i) phi[i] *= gate[i];
  auto& net = const_cast<PriorNetwork&>(s.net);
  const Encoded enc = net->Encode(torch::from_blob(phi.data(), {batch, d}, torch::kFloat32));
  auto& unet = net->unet();
  const PreparedCondition prepared = unet->PrepareCondition(enc.cond);
  auto x = NormalTensor({batch, r.horizon, a}, rngs);
  for (int64_t t : s.sampler->timesteps()) {
    auto eps = unet->Denoise(x, t, prepared);
    x = s.sampler->Step(eps, t, x, rngs);
  }
  auto slice = x.narrow(1, to - 1, r.n_action_steps).contiguous();
  std::vector<float> z(slice.data_ptr<float>(), slice.data_ptr<float>() + slice.numel());
  s.act_norm.Unnormalize(z.data(), static_cast<size_t>(batch) * r.n_action_steps);
  return std::vector<double>(z.begin(), z.end());
}

void Policy::Decode(const prior::Timeline& tl, int chunk_t, int step_t, const double* z, double* action) const {
  impl_->program->Decode(tl, chunk_t, step_t, z, action);
}

}  // namespace appl::policy
