// appl train — train a diffusion policy on demonstrations.
#include <cstdio>
#include <optional>

#include "appl/core/error.h"
#include "appl/core/strings.h"
#include "appl/data/demos.h"
#include "appl/core/atomic_file.h"
#include "appl/library/skill_data.h"
#include "appl/policy/trainer.h"
#include "common.h"

namespace appl::cli {
namespace {

int Run(const Args& args) {
  policy::Recipe recipe = policy::Recipe::Preset(args.Get("recipe"));
  for (const auto& o : args.GetAll("set")) recipe.Override(o);
  if (args.Has("updates")) recipe.Override("updates=" + args.Get("updates"));
  APPL_CHECK(!(args.Has("skill") && args.Has("standin")),
             "appl train: --skill and --standin exclude each other (one skill's segments, or every skill's)");
  APPL_CHECK(!(args.Has("prior") && args.Has("standin")),
             "appl train: --standin brings its own prior program (the state history and the instruction); drop --prior");
  APPL_CHECK(args.Has("segmentation") == (args.Has("skill") || args.Has("standin")),
             "appl train: --segmentation goes with --skill (a skill's segments of the demonstrations) or --standin "
             "(every skill's)");
  policy::TrainingSet set;
  std::optional<prior::Program> program;
  if (args.Has("standin")) {
    // The language-conditioned multi-task stand-in: every skill's segments, each bound to
    // its skill's instruction (docs/exp2.md).
    const nlohmann::json seg = library::ReadCheckedSegmentation(args.Get("data"), args.Get("segmentation"));
    library::SkillDataOptions so;
    so.context_rows = recipe.n_obs_steps - 1;
    so.n_demos = args.Has("demos") ? static_cast<int>(args.GetInt("demos")) : -1;
    set = library::AllSkillsTrainingSet(data::DemoReader(args.Get("data")), seg, so);
    program = prior::Program::Compile(library::StandInProgram(set.task, seg, recipe.n_obs_steps), set.schema,
                                      set.action_schema, "standin");
  } else if (args.Has("skill")) {
    // The skill's segments, each led by the n_obs_steps - 1 rows a policy called there
    // remembers (docs/library.md).
    library::SkillDataOptions so;
    so.context_rows = recipe.n_obs_steps - 1;
    so.n_demos = args.Has("demos") ? static_cast<int>(args.GetInt("demos")) : -1;
    set = library::LoadSkillTrainingSet(args.Get("data"), args.Get("segmentation"), args.Get("skill"), so);
  } else {
    int n_demos = 0;
    {
      data::DemoReader reader(args.Get("data"));
      n_demos = args.Has("demos") ? static_cast<int>(args.GetInt("demos")) : reader.info().num_demos;
    }
    set = policy::LoadTrainingSet(args.Get("data"), n_demos);
  }
  // The prior program, unless --standin brought its own: a file, or B0 (the plain state history).
  if (!program && args.Has("prior")) {
    nlohmann::json j;
    try {
      j = nlohmann::json::parse(ReadFile(args.Get("prior")));
    } catch (const std::exception& e) {
      throw Error("--prior '" + args.Get("prior") + "': not a readable JSON file: " + e.what());
    }
    program = prior::Program::Compile(j, set.schema, set.action_schema, args.Get("prior"));
  } else if (!program) {
    program = policy::StateHistoryPrior(set, recipe.n_obs_steps);
  }
  policy::TrainOptions opt;
  opt.out_dir = args.Get("out");
  opt.threads = args.Get("threads") == "auto" ? 0 : ThreadsFlag(args);
  opt.force = args.Has("force");
  opt.progress = !args.Has("quiet");
  opt.created_by = "appl train --data " + args.Get("data") + " --recipe " + recipe.name +
                   (args.Has("prior") ? " --prior " + args.Get("prior") : "") +
                   (args.Has("skill") ? " --segmentation " + args.Get("segmentation") + " --skill " + args.Get("skill") : "") +
                   (args.Has("standin") ? " --segmentation " + args.Get("segmentation") + " --standin" : "");
  const policy::TrainSummary s = policy::Train(set, *program, recipe, opt);
  std::printf("trained %s: %d updates%s, final loss %s, %.1f s (%.1f updates/s)\n",
              opt.out_dir.string().c_str(), s.updates,
              s.resumed_from > 0 ? (" (resumed from " + std::to_string(s.resumed_from) + ")").c_str() : "",
              FormatFixed(s.final_loss, 5).c_str(), s.seconds,
              (s.updates - s.resumed_from) / std::max(s.seconds, 1e-9));
  return 0;
}

}  // namespace

Command MakeTrainCommand() {
  Command c;
  c.name = "train";
  c.summary = "train a diffusion policy through a prior program on demonstrations";
  c.description =
      "Trains a conditional 1-D U-Net diffusion policy on the first --demos episodes of a "
      "demonstration file (the nested set D_N) with a named recipe (exp1: the seed's Table 7; "
      "exp2 / exp2-skill: Table 8; quick: a small network for CPU runs; exp2-quick: quick sampled like exp2; exp2-cpu: exp2-quick with the paper's widths, 6,000 updates), any field of which can "
      "be overridden with --set.  The policy's inputs, action coordinates, encoders, auxiliary losses and "
      "augmentations come from the prior program given by --prior (docs/prior-language.md); without it, B0 "
      "(the standardized observation history, native actions).  Writes a policy package to --out (see "
      "docs/formats.md).  With --segmentation and --skill, trains a skill policy on that skill's supervised "
      "ranges of every demonstration (a segmentation.json from appl library segment, checked against the file "
      "first), each led by the n_obs_steps - 1 rows before it.  With --segmentation and --standin, trains the "
      "language-conditioned multi-task stand-in of Exp. 2 on every skill's segments: the state history and an "
      "instruction argument (the skill's name in words, a bag of words; docs/exp2.md).  An "
      "interrupted run resumes from its latest checkpoint when started again with the same "
      "arguments, and ends with bitwise the same weights.";
  c.examples = {"appl train --data runs/demos/drawer-open.h5 --demos 5 --recipe quick --out runs/policies/drawer-q5",
                "appl train --data runs/demos/drawer-open.h5 --demos 5 --prior priors/drawer-open/B1.json --out p/",
                "appl train --data runs/demos/drawer-exchange.h5 --segmentation runs/library/drawer-exchange/segmentation.json --skill red_to_pad --out p/",
                "appl train --data runs/demos/drawer-exchange.h5 --segmentation runs/library/drawer-exchange/segmentation.json --standin --recipe exp2-cpu --out p/",
                "appl train --data d.h5 --recipe exp1 --set batch_size=64 --set network.down_dims=[32,64,128] --out p/"};
  c.flags = {{"data", "FILE", "demonstration file written by appl demos", "", true},
             {"out", "DIR", "policy package directory", "", true},
             {"recipe", "NAME", "exp1, exp2, exp2-skill, quick, exp2-quick or exp2-cpu", "quick", false},
             {"prior", "FILE", "prior program (default: B0, the plain state history)", "", false},
             {"demos", "N", "train on the first N demonstrations (default: all)", "", false},
             {"segmentation", "FILE", "with --skill: the segmentation.json of --data", "", false},
             {"skill", "NAME", "train on this skill's segments (needs --segmentation)", "", false},
             {"standin", "", "train the multi-task stand-in on every skill's segments (needs --segmentation)", "", false},
             {"set", "KEY=VALUE", "override a recipe field, e.g. lr=3e-4 or network.down_dims=[32,64,128]", "", false, true},
             {"updates", "N", "shorthand for --set updates=N", "", false},
             {"threads", "N", "intra-op threads (auto: one per hardware thread)", DefaultThreads(), false},
             {"force", "", "retrain even if --out already holds a trained policy", "", false}};
  c.run = Run;
  return c;
}

}  // namespace appl::cli
