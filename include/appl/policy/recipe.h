// Training and sampling recipes of the diffusion policy: one aggregate config with
// in-class defaults, validated once, serialized to/from JSON, and named presets for the
// paper's recipes (`exp1`: seed Table 7, `exp2`: seed Table 8) and a `quick` CPU recipe.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace appl::policy {

// Named choices of a recipe, parsed once when a recipe is read (FromJson, Override).
// Name() gives the recipe's spelling, which is what ToJson and to_json write.
enum class LrSchedule { kConstant, kCosine };  ///< kCosine: cosine decay after a linear warm-up
enum class EmaSchedule { kFixed, kPower };     ///< kFixed: ema_decay; kPower: the reference's schedule
enum class SamplerKind { kDdim, kDdpm };       ///< kDdim: deterministic (eta 0)

/// "constant", "cosine"; "fixed", "power"; "ddim", "ddpm".
const char* Name(LrSchedule v);
const char* Name(EmaSchedule v);
const char* Name(SamplerKind v);
inline void to_json(nlohmann::json& j, LrSchedule v) { j = Name(v); }
inline void to_json(nlohmann::json& j, EmaSchedule v) { j = Name(v); }
inline void to_json(nlohmann::json& j, SamplerKind v) { j = Name(v); }

/// Shape of the conditional 1-D U-Net.
struct NetworkConfig {
  std::vector<int> down_dims = {64, 128, 256};  ///< channels per level (levels = size)
  int step_embed_dim = 128;                     ///< diffusion-step embedding width
  int kernel_size = 5;                          ///< conv kernel (odd)
  int n_groups = 8;                             ///< GroupNorm groups (divides every width)
  bool cond_predict_scale = true;               ///< FiLM with scale and bias (else bias only)
};

/// Everything that determines a trained policy besides its data.
struct Recipe {
  std::string name = "custom";
  // Windows and execution.
  int n_obs_steps = 2;     ///< To: observations in the history
  int horizon = 16;        ///< H: predicted actions per chunk
  int n_action_steps = 4;  ///< Ta: actions executed per chunk, starting at index To-1
  NetworkConfig network;
  // Optimizer.
  double lr = 1e-4;
  double beta1 = 0.9;
  double beta2 = 0.999;
  double weight_decay = 1e-6;
  double adam_eps = 1e-8;
  LrSchedule lr_schedule = LrSchedule::kConstant;
  int warmup_updates = 0;
  int updates = 20000;
  int batch_size = 128;
  double grad_clip = 1.0;  ///< max gradient norm; 0 disables clipping
  // Exponential moving average of the weights; the final EMA is the exported model.
  EmaSchedule ema = EmaSchedule::kFixed;
  double ema_decay = 0.995;
  double ema_inv_gamma = 1.0;
  double ema_power = 0.75;
  double ema_max_decay = 0.9999;
  // Diffusion.
  int train_diffusion_steps = 100;
  std::string beta_schedule = "squaredcos_cap_v2";
  bool clip_sample = true;  ///< clip the predicted x0 to [-1, 1]
  SamplerKind sampler = SamplerKind::kDdim;
  int sampling_steps = 16;
  std::string normalizer = "limits";  ///< inputs phi: "limits" (to [-1, 1]) or "gaussian"
  /// Floor on the spread the input normalizer divides by (phi's raw units: metres,
  /// quaternion components, radians), so no input is amplified more than 2 / input_min_range.
  /// 0.01 lies between the contact jitter of resting objects in the demonstrations (ranges
  /// of at most 6e-3) and the smallest layout factor a task varies (about 1.1e-2).
  double input_min_range = 0.01;
  /// action coordinates z: "symmetric" (zero stays zero), "limits" or "gaussian"
  std::string action_normalizer = "symmetric";
  // Seeds: network initialization, window sampling, diffusion noise and timesteps.
  uint64_t train_seed = 0;
  uint64_t loader_seed = 100;
  uint64_t diffusion_seed = 200;
  // Bookkeeping.
  int checkpoint_every = 1000;  ///< updates between checkpoints
  int log_every = 100;          ///< updates between log rows

  /// Throws appl::Error naming the field, the value and the rule.
  void Validate() const;
  nlohmann::json ToJson() const;
  /// Unknown keys are errors (they would otherwise be silently ignored).
  static Recipe FromJson(const nlohmann::json& j);
  /// "exp1", "exp2", "exp2-skill" or "quick"; throws appl::Error listing the presets.
  static Recipe Preset(const std::string& name);
  static std::vector<std::string> PresetNames();
  /// Applies "key=value" (value parsed as JSON, else taken as a string); nested keys with
  /// dots, e.g. "network.down_dims=[32,64,128]".  Validates the result.
  void Override(const std::string& assignment);
};

}  // namespace appl::policy
