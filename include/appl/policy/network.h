// The network a diffusion policy trains, built from a compiled prior program: the
// program's learned encoders turn the normalized, gated input vector phi into the U-Net's
// global condition (inputs no encoder consumes pass straight through), auxiliary heads
// attach to encoders, and the conditional U-Net denoises the action coordinates z.
// The plain policy (B0) is the program whose inputs are the observation history and
// that has no encoders: its condition is phi itself.
#pragma once

#include <string>
#include <vector>

#include <torch/torch.h>

#include "appl/policy/recipe.h"
#include "appl/policy/unet.h"
#include "appl/prior/program.h"

namespace appl::policy {

/// Linear layers with Mish between them (none after the last).
class MlpImpl : public torch::nn::Module {
 public:
  MlpImpl(int in, const std::vector<int>& hidden, int out);
  torch::Tensor forward(torch::Tensor x);

 private:
  std::vector<torch::nn::Linear> layers_;
};
TORCH_MODULE(Mlp);

/// One learned encoder of a program (mlp or relation).
class EncoderImpl : public torch::nn::Module {
 public:
  /// `columns`: the columns of phi it reads (mlp: in listed order; relation: member after
  /// member, each member's in_dim columns).
  EncoderImpl(const prior::EncoderSpec& spec, const std::vector<int64_t>& columns);
  /// (B, input_dim) -> (B, out).
  torch::Tensor forward(const torch::Tensor& phi);

 private:
  prior::EncoderSpec spec_;
  torch::Tensor columns_;  ///< mlp: (in_dim,) input columns; relation: (M, member dim)
  Mlp mlp_{nullptr};
  torch::nn::Linear key_{nullptr}, value_{nullptr};
  torch::Tensor query_;
};
TORCH_MODULE(Encoder);

/// The outputs of one encoding pass: the global condition and every encoder's output.
struct Encoded {
  torch::Tensor cond;
  std::vector<torch::Tensor> features;
};

class PriorNetworkImpl : public torch::nn::Module {
 public:
  PriorNetworkImpl(const prior::Program& program, int action_dim, const NetworkConfig& net);

  /// (B, input_dim) normalized and gated phi -> condition and encoder outputs.
  Encoded Encode(const torch::Tensor& phi);
  /// Sum over heads of weight · masked mean loss.  `targets` (B, sum of head dims),
  /// normalized for mse / l1 heads; `mask` (B, heads), 1 where the target is valid.
  /// Undefined when the program has no heads.
  torch::Tensor AuxiliaryLoss(const Encoded& enc, const torch::Tensor& targets, const torch::Tensor& mask);
  ConditionalUnet1D& unet() { return unet_; }
  int cond_dim() const { return cond_dim_; }
  /// Parameters of the encoders and auxiliary heads (the U-Net has its own count).
  int64_t PriorParameterCount() const;
  /// Every learned module by name ("unet", "encoder:<name>", "aux:<name>") with its
  /// parameters, for the interface check's gradient test.
  std::vector<std::pair<std::string, std::vector<torch::Tensor>>> LearnedModules();

 private:
  std::vector<prior::AuxSpec> aux_specs_;
  torch::Tensor passthrough_;  ///< columns of phi that enter the condition directly
  std::vector<Encoder> encoders_;
  std::vector<std::string> encoder_names_;
  std::vector<Mlp> heads_;
  ConditionalUnet1D unet_{nullptr};
  int cond_dim_ = 0;
};
TORCH_MODULE(PriorNetwork);

/// Parameter count of the whole network a program would train (U-Net + encoders + heads),
/// without building it.
int64_t NetworkParameterCount(const prior::Program& program, int action_dim, const NetworkConfig& net);

}  // namespace appl::policy
