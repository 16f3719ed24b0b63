// appl policy info|freeze DIR — what a policy package holds; make it read-only.
#include <cstdio>

#include "appl/core/error.h"
#include "appl/core/strings.h"
#include "appl/policy/package.h"
#include "common.h"

namespace appl::cli {
namespace {

int Run(const Args& args) {
  const std::string action = args.Get("ACTION");
  APPL_CHECK(action == "info" || action == "freeze", "appl policy: unknown action '", action,
             "' (known: info, freeze)");
  if (action == "freeze") {
    policy::FreezePackage(args.Get("DIR"));
    std::printf("froze %s: every file verified against manifest.json and made read-only\n", args.Get("DIR").c_str());
    return 0;
  }
  const policy::Manifest m = policy::ReadManifest(args.Get("DIR"));
  if (args.Has("json")) {
    std::printf("%s\n", m.ToJson().dump(2).c_str());
    return 0;
  }
  const policy::Recipe& r = m.recipe;
  std::vector<std::string> dims;
  for (int d : r.network.down_dims) dims.push_back(std::to_string(d));
  std::printf("policy      %s\ntask        %s\nnetwork     %s: conditional 1-D U-Net, down dims [%s], "
              "step embedding %d, kernel %d, %d groups, FiLM %s\n",
              args.Get("DIR").c_str(), m.task.c_str(), m.network_kind.c_str(), Join(dims, ", ").c_str(),
              r.network.step_embed_dim, r.network.kernel_size, r.network.n_groups,
              r.network.cond_predict_scale ? "scale+bias" : "bias");
  std::printf("parameters  %lld (U-Net %lld, prior encoders and heads %lld)\nMACs        %.2f M per sample per "
              "denoiser pass (horizon %d)\n",
              static_cast<long long>(m.parameters), static_cast<long long>(m.unet_parameters),
              static_cast<long long>(m.parameters - m.unet_parameters), m.macs_per_sample / 1e6, r.horizon);
  std::printf("prior       %s (sha256 %s): phi %d values -> condition %d; observations D = %d (schema '%s'), "
              "actions %d\n",
              m.prior_id.c_str(), m.prior_sha256.substr(0, 16).c_str(), m.input_dim, m.cond_dim, m.obs_dim,
              m.schema.name().c_str(), m.action_dim);
  std::printf("chunks      horizon %d, execute %d from index %d; sampler %s, %d steps (of %d, %s)\n",
              r.horizon, r.n_action_steps, r.n_obs_steps - 1, policy::Name(r.sampler), r.sampling_steps,
              r.train_diffusion_steps, r.beta_schedule.c_str());
  std::printf("recipe      %s: %d updates, batch %d, AdamW lr %g (%s), wd %g, clip %g, EMA %s %g\n",
              r.name.c_str(), r.updates, r.batch_size, r.lr, policy::Name(r.lr_schedule), r.weight_decay,
              r.grad_clip, policy::Name(r.ema), r.ema_decay);
  std::printf("seeds       train %llu, loader %llu, diffusion %llu\n",
              static_cast<unsigned long long>(r.train_seed), static_cast<unsigned long long>(r.loader_seed),
              static_cast<unsigned long long>(r.diffusion_seed));
  std::printf("data        %s, demos %zu (%lld steps), sha256 %s\n", m.data_source.c_str(),
              m.demo_indices.size(), static_cast<long long>(m.data_steps), m.data_sha256.c_str());
  std::printf("training    %d updates, final loss %s, %.1f s on %d thread(s)\nweights     sha256 %s\n",
              m.updates, FormatFixed(m.final_loss, 5).c_str(), m.train_seconds, m.train_threads,
              m.files.at("weights.pt").c_str());
  std::printf("package     %s; description in PRIOR.md, support in SUPPORT.json\n",
              m.frozen ? "frozen (read-only)" : "not frozen");
  return 0;
}

}  // namespace

Command MakePolicyCommand() {
  Command c;
  c.name = "policy";
  c.summary = "inspect or freeze a policy package (appl policy info|freeze DIR)";
  c.positionals = {{"ACTION", "info: print architecture, prior, parameter count, recipe, seeds and data hash; "
                              "freeze: verify every file's hash and make the package read-only"},
                   {"DIR", "policy package directory written by appl train"}};
  c.examples = {"appl policy info runs/policies/drawer-q5", "appl policy freeze runs/policies/drawer-q5"};
  c.flags = {{"json", "", "print the manifest as JSON", "", false}};
  c.run = Run;
  return c;
}

}  // namespace appl::cli
