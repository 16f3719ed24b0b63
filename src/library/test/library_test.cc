// The library build end to end on three planner demonstrations of drawer-exchange with a
// tiny recipe: every skill gets a frozen policy with its interface files and a catalogue
// entry; a rerun does nothing; a build that lost its catalogue finishes from what is on
// disk; a modified file or a build from other inputs is refused, naming the file.
#include <gtest/gtest.h>

#include <unistd.h>

#include <fstream>
#include <functional>

#include "appl/core/atomic_file.h"
#include "appl/core/error.h"
#include "appl/data/replay.h"
#include "appl/library/library.h"
#include "appl/library/segmentation.h"
#include "recorded.h"

namespace appl::library {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

LibraryBuildOptions Options(const fs::path& out) {
  LibraryBuildOptions o;
  o.task = "drawer-exchange";
  o.demos = testing::RecordedDemos("drawer-exchange", 3);
  o.out = out;
  o.recipe_overrides = {"network.down_dims=[16,32]", "network.step_embed_dim=16", "updates=10", "batch_size=8",
                        "checkpoint_every=10", "log_every=5", "sampler=ddim", "sampling_steps=4"};
  o.priors = {"B0"};  // the designer's programs are tested in prior_design_test.cc
  o.progress = false;
  return o;
}

std::string Message(const std::function<void()>& f) {
  try {
    f();
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

TEST(LibraryBuildTest, BuildsFreezesReusesAndRefusesChanges) {
  const fs::path out = fs::temp_directory_path() / ("appl_library_build_" + std::to_string(::getpid()));
  fs::remove_all(out);
  const LibraryBuildSummary first = BuildLibrary(Options(out));
  EXPECT_EQ(first.policies, 3);
  EXPECT_EQ(first.trained, 3);
  EXPECT_EQ(first.verified, 3);
  EXPECT_FALSE(first.up_to_date);

  const Library lib = LoadLibrary(out);
  ASSERT_EQ(lib.policies.size(), 3u);
  EXPECT_EQ(lib.policies[0].name, "drawer_open.B0");
  EXPECT_EQ(lib.policies[1].skill, "red_to_pad");
  for (const auto& p : lib.policies) {
    EXPECT_EQ(p.verified_runs, 3);
    for (const char* f : {"PRIOR.md", "HANDOFF.json", "SUPPORT.json", "VERIFICATION.json", "USAGE.md",
                          "args.schema.json", "manifest.json"})
      EXPECT_TRUE(fs::exists(p.dir / f)) << p.dir / f;
    const json h = json::parse(ReadFile(p.dir / "HANDOFF.json"));
    EXPECT_EQ(h["skill"], p.skill);
    EXPECT_FALSE(h["criterion"].empty());
    const json v = json::parse(ReadFile(p.dir / "VERIFICATION.json"));
    EXPECT_EQ(v["package_sha256"], PackageIdentity(p.dir));
    EXPECT_TRUE(json::parse(ReadFile(p.dir / "manifest.json"))["frozen"].get<bool>());
  }
  EXPECT_EQ(lib.policies[1].dir.filename(), "red_to_pad.B0");
  const exec::PolicySet callables = lib.Callables();
  EXPECT_EQ(callables.Names(), (std::vector<std::string>{"blue_to_drawer.B0", "drawer_open.B0", "red_to_pad.B0"}));
  EXPECT_NE(lib.Table().find("red_to_pad.B0"), std::string::npos);

  // A package policy's applicability check: inside at a state of its skill's training
  // segment (the core's entry), outside at the episode's start (the drawer still closed).
  {
    const data::DemoReader reader(Options(out).demos);
    const json seg = json::parse(ReadFile(out / "segmentation.json"));
    const json& range = seg["demos"][0]["ranges"][1];
    ASSERT_EQ(range["skill"], "red_to_pad");
    const exec::CallablePolicy* red = callables.Find("red_to_pad.B0");
    ASSERT_NE(red, nullptr);
    const data::DemoEpisode demo = reader.Read(0);
    const json entry = red->Applicability(*data::ReplayToStep(reader.task(), demo, range["core"][0].get<int>()));
    EXPECT_TRUE(entry.at("inside").get<bool>()) << entry.dump();
    const json early = red->Applicability(*data::ReplayToStep(reader.task(), demo, 0));
    EXPECT_FALSE(early.at("inside").get<bool>()) << early.dump();
    EXPECT_FALSE(early.at("outside").empty()) << early.dump();
  }

  // A rerun with the same inputs does nothing.
  const LibraryBuildSummary again = BuildLibrary(Options(out));
  EXPECT_TRUE(again.up_to_date);
  EXPECT_EQ(again.trained, 0);

  // Without its catalogue (a build stopped at the end) the build finishes from the disk:
  // nothing is trained or verified again, and the catalogue comes back the same.
  const std::string catalogue = ReadFile(out / "catalogue.json");
  fs::remove(out / "catalogue.json");
  const LibraryBuildSummary resumed = BuildLibrary(Options(out));
  EXPECT_EQ(resumed.trained, 0);
  EXPECT_EQ(resumed.verified, 0);
  EXPECT_EQ(ReadFile(out / "catalogue.json"), catalogue);

  // Other inputs into a finished library are refused.
  LibraryBuildOptions other = Options(out);
  other.recipe_overrides.push_back("updates=12");
  EXPECT_NE(Message([&] { BuildLibrary(other); }).find("built from other inputs"), std::string::npos);

  // A file changed after freezing is named when the library is loaded.
  const fs::path usage = out / "policies" / "red_to_pad.B0" / "USAGE.md";
  fs::permissions(usage, fs::perms::owner_write, fs::perm_options::add);
  { std::ofstream(usage, std::ios::app) << "edited\n"; }
  const std::string msg = Message([&] { LoadLibrary(out); });
  EXPECT_NE(msg.find("red_to_pad.B0/USAGE.md"), std::string::npos) << msg;
  EXPECT_NE(msg.find("modified after it was frozen"), std::string::npos) << msg;
  EXPECT_NE(Message([&] { LoadLibrary(out / "nothing"); }).find("no catalogue.json"), std::string::npos);

  // Removing the frozen packages' write protection lets the directory go.
  for (const auto& e : fs::recursive_directory_iterator(out))
    fs::permissions(e.path(), fs::perms::owner_all, fs::perm_options::add);
  fs::remove_all(out);
}

}  // namespace
}  // namespace appl::library
