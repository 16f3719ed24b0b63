// The network a diffusion policy trains: an observation encoder producing the U-Net's
// global condition, and the conditional U-Net.  The plain state-history network flattens
// the normalized history time-major (B, To·D); prior programs (a later module) supply
// other encoders, extra trajectory channels and auxiliary losses through this interface.
#pragma once

#include <torch/torch.h>

#include "appl/policy/recipe.h"
#include "appl/policy/unet.h"

namespace appl::policy {

/// A training batch (normalized): observations (B, To, D) and trajectories (B, H, C).
struct TrainBatch {
  torch::Tensor obs;
  torch::Tensor trajectory;
};

class PolicyNetworkImpl : public torch::nn::Module {
 public:
  ~PolicyNetworkImpl() override = default;
  /// (B, To, D) normalized history -> (B, global_cond_dim).
  virtual torch::Tensor Encode(const torch::Tensor& obs) = 0;
  /// An extra loss term for the batch (already weighted), or an undefined tensor.
  virtual torch::Tensor AuxiliaryLoss(const TrainBatch& batch, const torch::Tensor& cond) {
    return {};
  }
  /// Mask over trajectory channels that enter the epsilon loss (C,), 1 = included.
  virtual torch::Tensor LossMask() const = 0;
  virtual ConditionalUnet1D& unet() = 0;
};

/// The plain policy (baseline B0): the whole observation history as the condition, the
/// native actions as the trajectory.
class StateHistoryNetworkImpl : public PolicyNetworkImpl {
 public:
  StateHistoryNetworkImpl(int obs_dim, int action_dim, int n_obs_steps, const NetworkConfig& net);
  torch::Tensor Encode(const torch::Tensor& obs) override;
  torch::Tensor LossMask() const override { return loss_mask_; }
  ConditionalUnet1D& unet() override { return unet_; }

 private:
  ConditionalUnet1D unet_{nullptr};
  torch::Tensor loss_mask_;
};
TORCH_MODULE(StateHistoryNetwork);

}  // namespace appl::policy
