#include "appl/policy/recipe.h"

#include <cmath>

#include "appl/core/error.h"
#include "appl/core/strings.h"
#include "appl/policy/normalizer.h"

namespace appl::policy {
namespace {

nlohmann::json NetworkJson(const NetworkConfig& n) {
  return {{"down_dims", n.down_dims},
          {"step_embed_dim", n.step_embed_dim},
          {"kernel_size", n.kernel_size},
          {"n_groups", n.n_groups},
          {"cond_predict_scale", n.cond_predict_scale}};
}

template <typename T>
void Read(const nlohmann::json& j, const char* key, T* out, const std::string& where) {
  if (!j.contains(key)) return;
  try {
    *out = j.at(key).get<T>();
  } catch (const nlohmann::json::exception&) {
    throw Error(internal::Concat(where, key, ": value ", j.at(key).dump(),
                                 " has the wrong type (see the preset's value in appl policy recipe)"));
  }
}

// The spellings of a choice with two values, in the order the error message lists them.
template <typename E>
constexpr E kChoices[2] = {E(0), E(1)};

// Reads the choice `key` (absent: `*out` stays); a string naming neither value is refused
// with both spellings.
template <typename E>
void ReadChoice(const nlohmann::json& j, const char* key, E* out, const std::string& where) {
  std::string text = Name(*out);
  Read(j, key, &text, where);
  for (E v : kChoices<E>) {
    if (text == Name(v)) {
      *out = v;
      return;
    }
  }
  throw Error(internal::Concat(where, key, " = '", text, "': expected '", Name(kChoices<E>[0]), "' or '",
                               Name(kChoices<E>[1]), "'"));
}

void CheckKeys(const nlohmann::json& j, const nlohmann::json& known, const std::string& where) {
  APPL_CHECK(j.is_object(), where, ": expected a JSON object, got ", j.dump());
  for (const auto& [key, value] : j.items()) {
    if (known.contains(key)) continue;
    std::vector<std::string> names;
    for (const auto& [k, v] : known.items()) names.push_back(k);
    throw Error(internal::Concat(where, ": unknown field '", key, "' (known: ", Join(names, ", "),
                                 ")"));
  }
}

}  // namespace

const char* Name(LrSchedule v) { return v == LrSchedule::kCosine ? "cosine" : "constant"; }
const char* Name(EmaSchedule v) { return v == EmaSchedule::kPower ? "power" : "fixed"; }
const char* Name(SamplerKind v) { return v == SamplerKind::kDdpm ? "ddpm" : "ddim"; }

void Recipe::Validate() const {
  auto positive = [&](const char* field, double v) {
    APPL_CHECK(v > 0, "recipe.", field, " = ", v, ": must be positive");
  };
  positive("n_obs_steps", n_obs_steps);
  positive("horizon", horizon);
  positive("n_action_steps", n_action_steps);
  positive("lr", lr);
  positive("updates", updates);
  positive("batch_size", batch_size);
  positive("train_diffusion_steps", train_diffusion_steps);
  positive("sampling_steps", sampling_steps);
  positive("checkpoint_every", checkpoint_every);
  positive("log_every", log_every);
  positive("network.step_embed_dim", network.step_embed_dim);
  APPL_CHECK(network.step_embed_dim % 2 == 0, "recipe.network.step_embed_dim = ",
             network.step_embed_dim, ": must be even (sin and cos halves)");
  APPL_CHECK(!network.down_dims.empty(), "recipe.network.down_dims: needs at least one level");
  for (int d : network.down_dims) {
    APPL_CHECK(d > 0 && d % network.n_groups == 0, "recipe.network.down_dims contains ", d,
               ": every width must be a positive multiple of network.n_groups = ",
               network.n_groups);
  }
  positive("network.n_groups", network.n_groups);
  APPL_CHECK(network.kernel_size > 0 && network.kernel_size % 2 == 1,
             "recipe.network.kernel_size = ", network.kernel_size, ": must be a positive odd number");
  const int levels = static_cast<int>(network.down_dims.size());
  const int div = 1 << (levels - 1);
  APPL_CHECK(horizon % div == 0, "recipe.horizon = ", horizon, " is not divisible by 2^(levels-1) = ",
             div, " (network.down_dims has ", levels, " levels)");
  APPL_CHECK(n_obs_steps - 1 + n_action_steps <= horizon, "recipe.n_action_steps = ",
             n_action_steps, ": the executed slice [n_obs_steps-1, n_obs_steps-1+n_action_steps) = [",
             n_obs_steps - 1, ", ", n_obs_steps - 1 + n_action_steps, ") must fit in horizon = ",
             horizon);
  APPL_CHECK(beta1 >= 0 && beta1 < 1 && beta2 >= 0 && beta2 < 1, "recipe.beta1/beta2 = ", beta1,
             "/", beta2, ": must lie in [0, 1)");
  APPL_CHECK(weight_decay >= 0, "recipe.weight_decay = ", weight_decay, ": must be >= 0");
  APPL_CHECK(grad_clip >= 0, "recipe.grad_clip = ", grad_clip, ": must be >= 0 (0 disables)");
  APPL_CHECK(warmup_updates >= 0 && warmup_updates < updates, "recipe.warmup_updates = ",
             warmup_updates, ": must lie in [0, updates = ", updates, ")");
  APPL_CHECK(ema_decay >= 0 && ema_decay < 1, "recipe.ema_decay = ", ema_decay,
             ": must lie in [0, 1)");
  APPL_CHECK(beta_schedule == "squaredcos_cap_v2" || beta_schedule == "linear",
             "recipe.beta_schedule = '", beta_schedule,
             "': expected 'squaredcos_cap_v2' or 'linear'");
  APPL_CHECK(sampling_steps <= train_diffusion_steps, "recipe.sampling_steps = ", sampling_steps,
             ": must not exceed train_diffusion_steps = ", train_diffusion_steps);
  APPL_CHECK(sampler != SamplerKind::kDdpm || sampling_steps == train_diffusion_steps,
             "recipe.sampling_steps = ", sampling_steps,
             ": the ddpm sampler runs every training step (", train_diffusion_steps, ")");
  APPL_CHECK(normalizer == "limits" || normalizer == "gaussian", "recipe.normalizer = '",
             normalizer, "': expected 'limits' or 'gaussian'");
  APPL_CHECK(std::isfinite(input_min_range) && input_min_range >= Normalizer::kRangeEps,
             "recipe.input_min_range = ", input_min_range, ": must be finite and >= ",
             Normalizer::kRangeEps);
  APPL_CHECK(action_normalizer == "symmetric" || action_normalizer == "limits" || action_normalizer == "gaussian",
             "recipe.action_normalizer = '", action_normalizer, "': expected 'symmetric', 'limits' or 'gaussian'");
}

nlohmann::json Recipe::ToJson() const {
  return {{"name", name},
          {"n_obs_steps", n_obs_steps},
          {"horizon", horizon},
          {"n_action_steps", n_action_steps},
          {"network", NetworkJson(network)},
          {"lr", lr},
          {"beta1", beta1},
          {"beta2", beta2},
          {"weight_decay", weight_decay},
          {"adam_eps", adam_eps},
          {"lr_schedule", Name(lr_schedule)},
          {"warmup_updates", warmup_updates},
          {"updates", updates},
          {"batch_size", batch_size},
          {"grad_clip", grad_clip},
          {"ema", Name(ema)},
          {"ema_decay", ema_decay},
          {"ema_inv_gamma", ema_inv_gamma},
          {"ema_power", ema_power},
          {"ema_max_decay", ema_max_decay},
          {"train_diffusion_steps", train_diffusion_steps},
          {"beta_schedule", beta_schedule},
          {"clip_sample", clip_sample},
          {"sampler", Name(sampler)},
          {"sampling_steps", sampling_steps},
          {"normalizer", normalizer},
          {"input_min_range", input_min_range},
          {"action_normalizer", action_normalizer},
          {"train_seed", train_seed},
          {"loader_seed", loader_seed},
          {"diffusion_seed", diffusion_seed},
          {"checkpoint_every", checkpoint_every},
          {"log_every", log_every}};
}

Recipe Recipe::FromJson(const nlohmann::json& j) {
  Recipe r;
  CheckKeys(j, r.ToJson(), "recipe");
  const std::string w = "recipe.";
  Read(j, "name", &r.name, w);
  Read(j, "n_obs_steps", &r.n_obs_steps, w);
  Read(j, "horizon", &r.horizon, w);
  Read(j, "n_action_steps", &r.n_action_steps, w);
  if (j.contains("network")) {
    const auto& n = j.at("network");
    CheckKeys(n, NetworkJson(r.network), "recipe.network");
    const std::string wn = "recipe.network.";
    Read(n, "down_dims", &r.network.down_dims, wn);
    Read(n, "step_embed_dim", &r.network.step_embed_dim, wn);
    Read(n, "kernel_size", &r.network.kernel_size, wn);
    Read(n, "n_groups", &r.network.n_groups, wn);
    Read(n, "cond_predict_scale", &r.network.cond_predict_scale, wn);
  }
  Read(j, "lr", &r.lr, w);
  Read(j, "beta1", &r.beta1, w);
  Read(j, "beta2", &r.beta2, w);
  Read(j, "weight_decay", &r.weight_decay, w);
  Read(j, "adam_eps", &r.adam_eps, w);
  ReadChoice(j, "lr_schedule", &r.lr_schedule, w);
  Read(j, "warmup_updates", &r.warmup_updates, w);
  Read(j, "updates", &r.updates, w);
  Read(j, "batch_size", &r.batch_size, w);
  Read(j, "grad_clip", &r.grad_clip, w);
  ReadChoice(j, "ema", &r.ema, w);
  Read(j, "ema_decay", &r.ema_decay, w);
  Read(j, "ema_inv_gamma", &r.ema_inv_gamma, w);
  Read(j, "ema_power", &r.ema_power, w);
  Read(j, "ema_max_decay", &r.ema_max_decay, w);
  Read(j, "train_diffusion_steps", &r.train_diffusion_steps, w);
  Read(j, "beta_schedule", &r.beta_schedule, w);
  Read(j, "clip_sample", &r.clip_sample, w);
  ReadChoice(j, "sampler", &r.sampler, w);
  Read(j, "sampling_steps", &r.sampling_steps, w);
  Read(j, "normalizer", &r.normalizer, w);
  Read(j, "input_min_range", &r.input_min_range, w);
  Read(j, "action_normalizer", &r.action_normalizer, w);
  Read(j, "train_seed", &r.train_seed, w);
  Read(j, "loader_seed", &r.loader_seed, w);
  Read(j, "diffusion_seed", &r.diffusion_seed, w);
  Read(j, "checkpoint_every", &r.checkpoint_every, w);
  Read(j, "log_every", &r.log_every, w);
  r.Validate();
  return r;
}

std::vector<std::string> Recipe::PresetNames() {
  return {"exp1", "exp2", "exp2-skill", "quick", "exp2-quick", "exp2-cpu"};
}

Recipe Recipe::Preset(const std::string& name) {
  Recipe r;  // the defaults are the seed's Table 7 (Exp. 1)
  if (name == "exp1") {
    r.name = "exp1";
  } else if (name == "exp2" || name == "exp2-skill") {
    // Seed Table 8: execute 8, cosine schedule with 500 warm-up updates, EMA 0.999,
    // 100 DDPM steps for training and sampling; 60k updates per full-task policy, 20k
    // per skill policy.
    r.name = name;
    r.n_action_steps = 8;
    r.lr_schedule = LrSchedule::kCosine;
    r.warmup_updates = 500;
    r.ema_decay = 0.999;
    r.sampler = SamplerKind::kDdpm;
    r.sampling_steps = 100;
    r.updates = name == "exp2" ? 60000 : 20000;
  } else if (name == "quick") {
    // A small network and budget for CPU smoke runs and tests.
    r.name = "quick";
    r.network.down_dims = {32, 64, 128};
    r.network.step_embed_dim = 64;
    r.updates = 3000;
    r.batch_size = 64;
    r.lr = 3e-4;
    r.ema_decay = 0.99;
    r.sampling_steps = 8;
    r.checkpoint_every = 500;
  } else if (name == "exp2-quick") {
    // quick's network and budget with the Exp. 2 recipes' sampler (seed Table 8: DDPM,
    // all 100 steps).  At this budget the deterministic 8-step sampler scatters the TCP
    // targets of a Panda skill: open-loop error 1.8 cm mean against 0.5 cm for DDPM
    // (appl policy fit, docs/policy.md), enough to miss a handle.
    r = Preset("quick");
    r.name = "exp2-quick";
    r.sampler = SamplerKind::kDdpm;
    r.sampling_steps = r.train_diffusion_steps;
  } else if (name == "exp2-cpu") {
    // exp2-quick with the paper's U-Net widths and twice the updates: the smallest recipe
    // measured to solve drawer-exchange's pick-and-place skill (red_to_pad, TCP-relative
    // prior: 0/12 at exp2-quick, 2/4 with quick's widths at 12,000 updates, 4/4 here;
    // docs/library.md).  Closed-loop grasping needs the capacity the open-loop error hides.
    r = Preset("exp2-quick");
    r.name = "exp2-cpu";
    r.network.down_dims = {64, 128, 256};
    r.updates = 6000;
  } else {
    throw Error("recipe '" + name + "' is unknown (known: " + Join(PresetNames(), ", ") + ")");
  }
  r.Validate();
  return r;
}

void Recipe::Override(const std::string& assignment) {
  const auto eq = assignment.find('=');
  APPL_CHECK(eq != std::string::npos && eq > 0, "recipe override '", assignment,
             "': expected key=value, e.g. updates=500 or network.down_dims=[32,64,128]");
  const std::string key = assignment.substr(0, eq);
  const std::string text = assignment.substr(eq + 1);
  nlohmann::json value;
  try {
    value = nlohmann::json::parse(text);
  } catch (const nlohmann::json::exception&) {
    value = text;  // bare strings, e.g. sampler=ddpm
  }
  nlohmann::json j = ToJson();
  const auto parts = Split(key, '.');
  nlohmann::json* node = &j;
  for (size_t i = 0; i + 1 < parts.size(); ++i) {
    APPL_CHECK(node->contains(parts[i]) && (*node)[parts[i]].is_object(), "recipe override '",
               assignment, "': '", parts[i], "' is not a group of the recipe");
    node = &(*node)[parts[i]];
  }
  APPL_CHECK(node->contains(parts.back()), "recipe override '", assignment, "': unknown field '",
             key, "'");
  (*node)[parts.back()] = value;
  *this = FromJson(j);
}

}  // namespace appl::policy
