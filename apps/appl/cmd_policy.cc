// appl policy info|freeze|fit DIR — what a policy package holds; make it read-only; how
// closely it reproduces its training actions from the demonstrated observations.
#include <cstdio>
#include <optional>

#include "appl/core/error.h"
#include "appl/core/strings.h"
#include "appl/core/log.h"
#include "appl/library/skill_data.h"
#include "appl/policy/fit.h"
#include "appl/policy/package.h"
#include "common.h"

namespace appl::cli {
namespace {

int Run(const Args& args) {
  const std::string action = args.Get("ACTION");
  APPL_CHECK(action == "info" || action == "freeze" || action == "fit", "appl policy: unknown action '", action,
             "' (known: info, freeze, fit)");
  APPL_CHECK(action == "fit" || (!args.Has("data") && !args.Has("skill") && !args.Has("segmentation")),
             "appl policy ", action, ": --data, --segmentation and --skill belong to appl policy fit");
  if (action == "fit") {
    APPL_CHECK(args.Has("data"), "appl policy fit: --data FILE is required (the demonstrations to fit)");
    APPL_CHECK(args.Has("segmentation") == args.Has("skill"),
               "appl policy fit: --segmentation and --skill go together (a skill's segments)");
    const policy::Policy p = policy::Policy::Load(args.Get("DIR"));
    policy::TrainingSet set;
    if (args.Has("skill")) {
      library::SkillDataOptions so;
      so.context_rows = p.n_obs_steps() - 1;
      set = library::LoadSkillTrainingSet(args.Get("data"), args.Get("segmentation"), args.Get("skill"), so);
    } else {
      set = policy::LoadTrainingSet(args.Get("data"), static_cast<int>(p.manifest().demo_indices.size()));
    }
    policy::FitOptions fo;
    fo.every = static_cast<int>(args.GetInt("every"));
    fo.seed = static_cast<uint64_t>(args.GetInt("seed"));
    std::optional<ProgressBar> bar;
    if (!args.Has("quiet") && !args.Has("json")) bar.emplace("fit", static_cast<int64_t>(set.episodes.size()));
    const policy::FitReport r = policy::OpenLoopFit(p, set, fo, bar ? &*bar : nullptr);
    if (bar) bar->Finish();
    if (args.Has("json")) {
      std::printf("%s\n", r.ToJson().dump(2).c_str());
    } else {
      std::printf("open-loop fit of %s on %s (%d chunks, executed actions vs demonstrated):\n%s",
                  args.Get("DIR").c_str(), set.source.c_str(), r.chunks, r.Table().c_str());
    }
    return 0;
  }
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
  c.summary = "inspect, freeze or check the fit of a policy package (appl policy info|freeze|fit DIR)";
  c.positionals = {{"ACTION", "info: print architecture, prior, parameter count, recipe, seeds and data hash; "
                              "freeze: verify every file's hash and make the package read-only; "
                              "fit: predict chunks from the demonstrated observations of --data and report the "
                              "executed actions' errors per action field (open loop, no simulation)"},
                   {"DIR", "policy package directory written by appl train"}};
  c.examples = {"appl policy info runs/policies/drawer-q5", "appl policy freeze runs/policies/drawer-q5",
                "appl policy fit runs/library/drawer-exchange/policies/drawer_open.B0 --data runs/demos/drawer-exchange.h5 "
                "--segmentation runs/library/drawer-exchange/segmentation.json --skill drawer_open"};
  c.flags = {{"json", "", "print the manifest (fit: the report) as JSON", "", false},
             {"data", "FILE", "fit: the demonstrations (the policy's first demos, or a skill's segments)", "", false},
             {"segmentation", "FILE", "fit, with --skill: the segmentation.json of --data", "", false},
             {"skill", "NAME", "fit: that skill's segments, led by their context rows", "", false},
             {"every", "N", "fit: predict a chunk at every N-th row", "8", false},
             {"seed", "S", "fit: seeds the chunks' noise", "0", false}};
  c.run = Run;
  return c;
}

}  // namespace appl::cli
