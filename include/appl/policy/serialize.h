// Loading module weights with shape checks.  LibTorch's Module::load replaces a
// parameter whose stored shape differs instead of failing, which would silently change
// the network; these helpers refuse.
#pragma once

#include <torch/torch.h>

#include <string>

namespace appl::policy {

/// Loads `module`'s parameters and buffers from `archive`; throws appl::Error naming the
/// first missing or differently shaped tensor (`what` names the file).
void LoadChecked(torch::nn::Module& module, torch::serialize::InputArchive& archive,
                 const std::string& what);

}  // namespace appl::policy
