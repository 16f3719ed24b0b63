#include "appl/policy/serialize.h"

#include <map>
#include <memory>
#include <vector>

#include "appl/core/error.h"

namespace appl::policy {

void LoadChecked(torch::nn::Module& module, torch::serialize::InputArchive& archive,
                 const std::string& what) {
  std::map<std::string, std::vector<int64_t>> shapes;
  for (const auto& p : module.named_parameters()) shapes[p.key()] = p.value().sizes().vec();
  for (const auto& b : module.named_buffers()) shapes[b.key()] = b.value().sizes().vec();
  // Read every tensor first, so a mismatch leaves the module untouched.  Module::save
  // nests each submodule in its own archive: "a.b.w" lives at archive a -> b -> key w.
  std::map<std::string, torch::Tensor> read;
  for (const auto& [name, shape] : shapes) {
    torch::Tensor t;
    const auto dot = name.rfind('.');
    torch::serialize::InputArchive* node = &archive;
    std::vector<std::unique_ptr<torch::serialize::InputArchive>> path;
    bool found = true;
    size_t start = 0;
    while (dot != std::string::npos && start <= dot) {
      const size_t next = name.find('.', start);
      auto child = std::make_unique<torch::serialize::InputArchive>();
      if (!node->try_read(name.substr(start, next - start), *child)) {
        found = false;
        break;
      }
      path.push_back(std::move(child));
      node = path.back().get();
      start = next + 1;
    }
    const std::string key = dot == std::string::npos ? name : name.substr(dot + 1);
    if (!found || !node->try_read(key, t)) {
      throw Error(what + ": tensor '" + name + "' is missing (the file was written for another network)");
    }
    if (t.sizes().vec() != shape) {
      throw Error(what + ": tensor '" + name + "' has shape " + c10::str(t.sizes()) +
                  "; this network needs " + c10::str(c10::IntArrayRef(shape)));
    }
    read[name] = t;
  }
  torch::NoGradGuard no_grad;
  for (auto& p : module.named_parameters()) p.value().copy_(read[p.key()]);
  for (auto& b : module.named_buffers()) b.value().copy_(read[b.key()]);
}

}  // namespace appl::policy
