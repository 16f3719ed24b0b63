#include "appl/policy/network.h"

namespace appl::policy {

StateHistoryNetworkImpl::StateHistoryNetworkImpl(int obs_dim, int action_dim, int n_obs_steps,
                                                 const NetworkConfig& net) {
  unet_ = register_module("unet", ConditionalUnet1D(action_dim, obs_dim * n_obs_steps, net));
  loss_mask_ = torch::ones({action_dim});
}

torch::Tensor StateHistoryNetworkImpl::Encode(const torch::Tensor& obs) {
  return obs.reshape({obs.size(0), -1});
}

}  // namespace appl::policy
