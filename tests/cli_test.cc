// End-to-end tests of the `appl` CLI: results, error messages for bad input, and that a
// failed command leaves no output behind.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <cstdlib>
#include <algorithm>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "appl/test_config.h"

namespace {
namespace fs = std::filesystem;

struct Result {
  int code = -1;
  std::string out;
  std::string err;
};

fs::path Scratch() {
  static const fs::path dir = [] {
    fs::path d = fs::temp_directory_path() / ("appl_cli_test_" + std::to_string(::getpid()));
    fs::create_directories(d);
    return d;
  }();
  return dir;
}

std::string Slurp(const fs::path& p) {
  std::ifstream f(p);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

Result Cli(const std::string& args) {
  const fs::path out = Scratch() / "stdout.txt", err = Scratch() / "stderr.txt";
  const std::string cmd = std::string(APPL_CLI_PATH) + " " + args + " >" + out.string() + " 2>" +
                          err.string();
  const int status = std::system(cmd.c_str());
  Result r;
  r.code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  r.out = Slurp(out);
  r.err = Slurp(err);
  return r;
}

int Lines(const std::string& s) {
  int n = 0;
  for (char c : s) n += c == '\n';
  return n;
}

// A one-line error on stderr, non-zero exit, containing `what`.
void ExpectError(const Result& r, const std::string& what, int code = 1) {
  EXPECT_EQ(r.code, code) << r.err;
  EXPECT_EQ(Lines(r.err), 1) << r.err;
  EXPECT_EQ(r.err.rfind("error: ", 0), 0u) << r.err;
  EXPECT_NE(r.err.find(what), std::string::npos) << "stderr: " << r.err << "\nwanted: " << what;
}

TEST(CliTest, HelpAndDocsReferenceAgree) {
  const Result r = Cli("help --markdown");
  ASSERT_EQ(r.code, 0);
  EXPECT_EQ(r.out, Slurp(fs::path(APPL_SOURCE_DIR) / "docs" / "cli.md"))
      << "docs/cli.md is stale: regenerate with `appl help --markdown > docs/cli.md`";
  const Result h = Cli("demos --help");
  EXPECT_EQ(h.code, 0);
  EXPECT_NE(h.out.find("usage: appl demos --task NAME --out FILE"), std::string::npos) << h.out;
}

TEST(CliTest, LayoutsPrintsTheSplit) {
  const Result r = Cli("layouts --task pick-place-wall --split dev");
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_EQ(Lines(r.out), 51);  // header + 50 layouts
  EXPECT_NE(r.out.find("dev/ELH/35"), std::string::npos);
}

TEST(CliTest, ExpertReportsOneLinePerSplitGroup) {
  const Result r = Cli("expert --task pick-place-wall --split dev --cell LL,LH,EHH --limit 6 --quiet");
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.out.find("iid   100.0%"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("c     100.0%"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("failed states: none"), std::string::npos) << r.out;
}

TEST(CliTest, BadNamesAndFlags) {
  ExpectError(Cli("expert --task pick-place"), "task 'pick-place' is unknown (known: pick-place-wall");
  ExpectError(Cli("expert --task pick-place-wall --split train"), "split 'train' is unknown");
  ExpectError(Cli("expert --task pick-place-wall --cell XY"), "cell 'XY' is unknown");
  ExpectError(Cli("expert --task pick-place-wall --frobnicate 1"), "unknown flag --frobnicate", 2);
  ExpectError(Cli("demos --task pick-place-wall"), "--out FILE is required", 2);
  ExpectError(Cli("demos --task pick-place-wall --n zero --out x.h5"),
              "--n: expected an integer, got 'zero'");
  ExpectError(Cli("nosuchcommand"), "unknown command 'nosuchcommand'", 2);
}

TEST(CliTest, FactorOutsideItsIntervalIsRejected) {
  ExpectError(Cli("expert --task pick-place-wall --layout '{\"cell\":\"LH\",\"factors\":[-0.02,0.5]}'"),
              "factor goal_x = 0.5 m is outside cell LH's interval [0.015, 0.03]");
  const Result ok =
      Cli("expert --task pick-place-wall --quiet --layout '{\"cell\":\"LH\",\"factors\":[-0.02,0.02]}'");
  EXPECT_EQ(ok.code, 0) << ok.err;
  EXPECT_NE(ok.out.find("c     100.0%  (1/1)"), std::string::npos) << ok.out;
}

TEST(CliTest, DemosReplayInspectRenderRoundTrip) {
  const fs::path h5 = Scratch() / "ppw.h5";
  Result r = Cli("demos --task pick-place-wall --n 2 --out " + h5.string() + " --quiet");
  ASSERT_EQ(r.code, 0) << r.err;
  r = Cli("replay --demos " + h5.string() + " --quiet");
  EXPECT_EQ(r.code, 0) << r.out;
  EXPECT_NE(r.out.find("max state deviation 0, 0 not exact"), std::string::npos) << r.out;
  r = Cli("inspect --demos " + h5.string());
  EXPECT_EQ(r.code, 0);
  EXPECT_NE(r.out.find("demos     2"), std::string::npos) << r.out;
  const fs::path dir = Scratch() / "render";
  r = Cli("render --demos " + h5.string() + " --episode 1 --frames 3 --width 160 --height 120 --out " +
          dir.string() + " --quiet");
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_TRUE(fs::exists(dir / "filmstrip.png"));
  EXPECT_TRUE(fs::exists(dir / "render.json"));
  EXPECT_TRUE(fs::exists(dir / "frames" / "front_0000.png"));
  // a second render into the same directory replaces it
  r = Cli("render --demos " + h5.string() + " --episode 0 --frames 2 --width 160 --height 120 --out " +
          dir.string() + " --quiet");
  EXPECT_EQ(r.code, 0) << r.err;
  // but a directory that is not a render is never overwritten
  const fs::path user_dir = Scratch() / "precious";
  fs::create_directories(user_dir);
  ExpectError(Cli("render --demos " + h5.string() + " --out " + user_dir.string()),
              "is not an appl render directory");
}

TEST(CliTest, BadDemonstrationFilesLeaveNoOutput) {
  ExpectError(Cli("replay --demos " + (Scratch() / "missing.h5").string()), "does not exist");
  const fs::path text = Scratch() / "text.h5";
  std::ofstream(text) << "not hdf5";
  ExpectError(Cli("inspect --demos " + text.string()), "is not an HDF5 file");
  // truncated: half of a valid file
  const fs::path h5 = Scratch() / "full.h5";
  ASSERT_EQ(Cli("demos --task pick-place-wall --n 2 --out " + h5.string() + " --quiet").code, 0);
  const fs::path cut = Scratch() / "cut.h5";
  fs::copy_file(h5, cut, fs::copy_options::overwrite_existing);
  fs::resize_file(cut, fs::file_size(h5) / 2);
  const fs::path dir = Scratch() / "render_of_cut";
  const Result r = Cli("render --demos " + cut.string() + " --out " + dir.string());
  EXPECT_EQ(r.code, 1);
  EXPECT_EQ(Lines(r.err), 1) << r.err;
  EXPECT_FALSE(fs::exists(dir));
  for (const auto& e : fs::directory_iterator(Scratch()))
    EXPECT_EQ(e.path().filename().string().find(".tmp-"), std::string::npos) << e.path();
}

TEST(CliTest, TrainPolicyInfoAndRollout) {
  const fs::path h5 = Scratch() / "train.h5";
  ASSERT_EQ(Cli("demos --task pick-place-wall --n 2 --out " + h5.string() + " --quiet").code, 0);
  const fs::path dir = Scratch() / "policy";
  const std::string tiny =
      " --recipe quick --updates 12 --set network.down_dims=[16,32] --set network.step_embed_dim=16"
      " --set batch_size=8 --set log_every=4 --set checkpoint_every=6 --set sampling_steps=4 --threads 1";
  Result r = Cli("train --data " + h5.string() + " --out " + dir.string() + tiny + " --quiet");
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.out.find("trained " + dir.string() + ": 12 updates"), std::string::npos) << r.out;
  r = Cli("policy info " + dir.string());
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.out.find("task        pick-place-wall"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("seeds       train 0, loader 100, diffusion 200"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("down dims [16, 32]"), std::string::npos) << r.out;
  const fs::path traces = Scratch() / "traces";
  r = Cli("rollout --policy " + dir.string() + " --split dev --cell LL --limit 2 --threads 1 --quiet --trace " +
          traces.string());
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.out.find("iid "), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("/2)"), std::string::npos) << r.out;  // two layouts ran
  {
    // One trace per episode: a header, then one row per control step; the first row
    // starts a chunk and holds the layout's first observation.
    std::istringstream trace(Slurp(traces / "trace-dev_LL_00.csv"));
    std::string header, first, line;
    std::getline(trace, header);
    std::getline(trace, first);
    int rows = 1;
    while (std::getline(trace, line)) ++rows;
    EXPECT_EQ(header.rfind("step,new_chunk,act_", 0), 0u) << header;
    EXPECT_NE(header.find(",hand_pos_2,"), std::string::npos) << header;
    EXPECT_EQ(first.rfind("0,1,", 0), 0u) << first;
    EXPECT_GE(rows, 2);
    EXPECT_EQ(std::count(header.begin(), header.end(), ','), std::count(first.begin(), first.end(), ','));
    EXPECT_TRUE(fs::exists(traces / "trace-dev_LL_01.csv"));
  }
  r = Cli("policy fit " + dir.string() + " --data " + h5.string() + " --every 20 --quiet");
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.out.find("open-loop fit of " + dir.string()), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("\nmove "), std::string::npos) << r.out;  // one row per action field
  EXPECT_NE(r.out.find("\ngrip "), std::string::npos) << r.out;
  ExpectError(Cli("policy fit " + dir.string()), "appl policy fit: --data FILE is required");
  ExpectError(Cli("policy info " + dir.string() + " --data " + h5.string()),
              "--data, --segmentation and --skill belong to appl policy fit");
  ExpectError(Cli("policy fit " + dir.string() + " --data " + h5.string() + " --skill grasp"),
              "--segmentation and --skill go together");
  // bad input
  ExpectError(Cli("train --data " + h5.string() + " --out " + dir.string() + tiny), "already holds a trained policy");
  ExpectError(Cli("train --data " + h5.string() + " --out " + (Scratch() / "p2").string() + " --set horizon=10"),
              "recipe.horizon = 10 is not divisible by 2^(levels-1) = 4");
  ExpectError(Cli("train --data " + h5.string() + " --out " + (Scratch() / "p3").string() + " --demos 3"),
              "holds 2 demonstrations");
  ExpectError(Cli("train --data " + h5.string() + " --out " + (Scratch() / "p4").string() + " --standin"),
              "--segmentation goes with --skill");
  ExpectError(Cli("train --data " + h5.string() + " --out " + (Scratch() / "p4").string() +
                  " --standin --skill grasp --segmentation s.json"),
              "--skill and --standin exclude each other");
  ExpectError(Cli("train --data " + h5.string() + " --out " + (Scratch() / "p4").string() +
                  " --standin --prior p.json --segmentation s.json"),
              "--standin brings its own prior program");
  ExpectError(Cli("rollout --policy " + dir.string() + " --task drawer-open"),
              "policy was trained on task 'pick-place-wall'");
  ExpectError(Cli("policy info " + (Scratch() / "nothing").string()), "is not a complete policy package");
  ExpectError(Cli("policy frob " + dir.string()), "unknown action 'frob' (known: info, freeze, fit)");
  ExpectError(Cli("policy info"), "missing DIR", 2);
}

// appl compose with the reference planner skills of a committed segmentation (no training):
// a case reached, its transcript and summary written; a case file read by --cases; bad flags
// refused before anything is written.
TEST(CliTest, ComposeReachesACaseAndRefusesBadFlags) {
  const std::string seg = std::string(APPL_SOURCE_DIR) + "/docs/results/exp2/drawer-exchange/segmentation.json";
  const fs::path out = Scratch() / "compose";
  Result r = Cli("compose --segmentation " + seg + " --case task/open-drawer --out " + out.string() + " --quiet");
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.out.find("task/open-drawer"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("drawer_open.planner"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("goal reached in 1 of 1 cases (reference planner skills)"), std::string::npos) << r.out;
  EXPECT_NE(Slurp(out / "summary.json").find("\"goal_reached\": true"), std::string::npos);
  EXPECT_NE(Slurp(out / "task_open-drawer.transcript.jsonl").find("call_policy"), std::string::npos);
  // --cases reads a case file: the task's cases written by appl cases.
  const fs::path cases = Scratch() / "cases.json";
  ASSERT_EQ(Cli("cases --task drawer-exchange --write " + cases.string() + " --quiet").code, 0);
  r = Cli("compose --segmentation " + seg + " --cases " + cases.string() + " --case task/open-drawer --quiet");
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.out.find("goal reached in 1 of 1 cases"), std::string::npos) << r.out;

  const fs::path never = Scratch() / "compose-never";
  const std::string tail = " --out " + never.string() + " --quiet";
  ExpectError(Cli("compose --case task/open-drawer" + tail), "give exactly one of --library DIR");
  ExpectError(Cli("compose --segmentation " + seg + " --case task/open-drawer --llm-model m" + tail),
              "--llm-model: only with --agent llm (the embedded composer asks no model)");
  ExpectError(Cli("compose --segmentation " + seg + " --case task/open-drawer --agent llm --llm-model m --quiet"),
              "appl compose --agent llm: --out DIR is required");
  ExpectError(Cli("compose --segmentation " + seg + " --library x --case task/open-drawer" + tail),
              "give exactly one of --library DIR");
  ExpectError(Cli("compose --segmentation " + seg + tail), "no cases (give --case ID or --suite NAME)");
  ExpectError(Cli("compose --segmentation " + seg + " --suite frob" + tail), "--suite frob: must be motion");
  ExpectError(Cli("compose --segmentation " + seg + " --case task/nothing" + tail),
              "--case task/nothing: no case of that id for drawer-exchange");
  ExpectError(Cli("compose --segmentation " + seg + " --task buffer-exchange --case task/open-drawer" + tail),
              "--task buffer-exchange: the segmentation is of drawer-exchange");
  ExpectError(Cli("compose --segmentation " + (Scratch() / "none.json").string() + " --case task/open-drawer" + tail),
              "--segmentation " + (Scratch() / "none.json").string());
  ExpectError(Cli("compose --library " + (Scratch() / "nolib").string() + " --case task/open-drawer" + tail),
              "nolib");
  EXPECT_FALSE(fs::exists(never));
}

// appl exp2's flags are refused before any episode runs or any file is written.
TEST(CliTest, Exp2RefusesBadFlagsWithoutWriting) {
  const std::string seg = std::string(APPL_SOURCE_DIR) + "/docs/results/exp2/drawer-exchange/segmentation.json";
  const fs::path out = Scratch() / "exp2-never";
  const std::string tail = " --out " + out.string() + " --quiet";
  ExpectError(Cli("exp2 --segmentation " + seg + " --library x" + tail), "give --library DIR (repeatable");
  ExpectError(Cli("exp2" + tail), "give --library DIR (repeatable");
  ExpectError(Cli("exp2 --segmentation " + seg + " --methods appl,vla" + tail),
              "Exp. 2 method 'vla': unknown (known: appl, no-hl, no-interface, no-prior, no-verification, appl-llm, dp, "
              "single-prior, standin)");
  // The LLM runtime agent's flags belong to appl-llm, which needs a model or a replay.
  ExpectError(Cli("exp2 --segmentation " + seg + " --llm-model m" + tail),
              "--llm-model: only when --methods includes appl-llm (the other methods ask no model)");
  ExpectError(Cli("exp2 --segmentation " + seg + " --methods appl-llm" + tail),
              "--llm-model: required when --methods includes appl-llm");
  ExpectError(Cli("exp2 --segmentation " + seg + " --methods appl-llm --replay " + (Scratch() / "none").string() + tail),
              "does not exist or is not a directory (expected the --out directory of an earlier run)");
  ExpectError(Cli("exp2 --segmentation " + seg + " --methods appl,appl" + tail), "'appl' is given twice");
  ExpectError(Cli("exp2 --segmentation " + seg + " --dp " + Scratch().string() + tail),
              "--dp: only when --methods includes dp");
  ExpectError(Cli("exp2 --segmentation " + seg + " --methods dp" + tail),
              "method dp needs its package (a policy trained on the complete demonstrations");
  ExpectError(Cli("exp2 --segmentation " + seg + " --standin " + Scratch().string() + tail),
              "--standin: only when --methods includes standin");
  ExpectError(Cli("exp2 --segmentation " + seg + " --methods standin" + tail),
              "method standin needs its package (the multi-task stand-in trained on every skill's segments");
  ExpectError(Cli("exp2 --segmentation " + seg + " --methods dp --dp " + (Scratch() / "nopkg").string() + tail),
              "nopkg/manifest.json");
  ExpectError(Cli("exp2 --segmentation " + seg + " --suite x" + tail), "--suite x: must be motion");
  ExpectError(Cli("exp2 --segmentation " + seg + " --case task/nothing" + tail), "--case task/nothing: no case");
  ExpectError(Cli("exp2 --segmentation " + seg + " --quiet"), "--out DIR is required");
  ExpectError(Cli("exp2 frob" + tail), "unknown action 'frob'");
  EXPECT_FALSE(fs::exists(out));
  ExpectError(Cli("exp2 report " + out.string()), "not a directory");
  ExpectError(Cli("exp2 report " + Scratch().string() + " --out x"), "--out belongs to a run");
  ExpectError(Cli("exp2 report " + Scratch().string()), "holds no <task>/results.json");
}

TEST(CliTest, DemosRefusesBadCountWithoutWriting) {
  const fs::path h5 = Scratch() / "never.h5";
  ExpectError(Cli("demos --task pick-place-wall --n 21 --out " + h5.string()),
              "--n: expected an integer in [1, 20]");
  EXPECT_FALSE(fs::exists(h5));
}

}  // namespace

// Bad flags of `appl design` are refused before anything is trained or written (a full
// session trains six models, so none is run here).
TEST(CliTest, DesignRefusesBadFlagsWithoutWriting) {
  const fs::path out = Scratch() / "design";
  const std::string tail = " --out " + out.string() + " --quiet";
  ExpectError(Cli("design --task pick-place --n 2 --demos x.h5" + tail),
              "task 'pick-place' is unknown (known: pick-place-wall");
  ExpectError(Cli("design --task drawer-open --n 3 --demos x.h5" + tail), "--n 3: expected 2, 5, 10 or 20");
  ExpectError(Cli("design --task drawer-open --n 2 --demos " + (Scratch() / "missing.h5").string() + tail),
              "missing.h5': does not exist or is not a file");
  ExpectError(Cli("design --task drawer-open --n 2" + tail), "--demos FILE is required", 2);
  // The designer backend's flags are checked before the demonstrations are opened.
  const std::string d = "design --task drawer-open --n 2 --demos x.h5";
  ExpectError(Cli(d + " --agent oracle" + tail), "--agent 'oracle': expected embedded or llm");
  ExpectError(Cli(d + " --llm-model m" + tail), "--llm-model: only with --agent llm");
  ExpectError(Cli(d + " --agent embedded --replay x.jsonl" + tail), "--replay: replays an llm session");
  ExpectError(Cli(d + " --replay " + (Scratch() / "none.jsonl").string() + tail), "none.jsonl': does not exist");
  ExpectError(Cli(d + " --agent llm --llm-model m --llm-temperature 5" + tail), "--llm-temperature 5: expected a number in [0, 2]");
  ExpectError(Cli(d + " --agent llm --llm-model m --llm-key-file " + (Scratch() / "nokey").string() + tail),
              "nokey': does not exist or is not a file");
  ExpectError(Cli(d + " --agent llm --llm-model m --llm-base-url ftp://x" + tail), "expected an http:// or https:// URL");
  ExpectError(Cli(d + " --agent llm --llm-model m --resume" + tail), "--resume: continues a --replay FILE");
  EXPECT_FALSE(fs::exists(out));
}

TEST(CliTest, Exp1RefusesBadFlagsWithoutWriting) {
  const fs::path out = Scratch() / "exp1";
  const std::string tail = " --out " + out.string() + " --quiet";
  ExpectError(Cli("exp1 --tasks drawer-open,nope --n 2" + tail), "task 'nope' is unknown");
  ExpectError(Cli("exp1 --tasks drawer-open --n 2,3" + tail), "N '3': expected 2, 5, 10 or 20");
  ExpectError(Cli("exp1 --tasks drawer-open --n 2,2" + tail), "N '2' is given twice");
  ExpectError(Cli("exp1 --tasks drawer-open --n 2 --preset fast" + tail), "exp1 preset 'fast': unknown (known: quick, paper)");
  ExpectError(Cli("exp1 --tasks drawer-open --n 2 --set updates=-1" + tail), "updates");
  ExpectError(Cli("exp1 --tasks drawer-open --n 2 --jobs 0" + tail), "--jobs 0: expected an integer in [1, 64]");
  ExpectError(Cli("exp1 --tasks drawer-open --n 2 --priors " + (Scratch() / "none").string() + tail),
              "B0.json is missing");
  ExpectError(Cli("exp1 --n 2" + tail), "--tasks LIST is required");
  ExpectError(Cli("exp1 run --tasks drawer-open" + tail), "unknown action 'run'");
  EXPECT_FALSE(fs::exists(out));
  ExpectError(Cli("exp1 report " + out.string()), "holds no config.json");
  ExpectError(Cli("exp1 report"), "missing DIR");
}
