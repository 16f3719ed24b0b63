#include "appl/policy/recipe.h"

#include <gtest/gtest.h>

#include "appl/testing/expect_throws.h"

namespace appl::policy {
namespace {

TEST(RecipeTest, PresetsMatchTheSeedTables) {
  const Recipe e1 = Recipe::Preset("exp1");
  EXPECT_EQ(e1.n_obs_steps, 2);
  EXPECT_EQ(e1.horizon, 16);
  EXPECT_EQ(e1.n_action_steps, 4);
  EXPECT_EQ(e1.network.down_dims, (std::vector<int>{64, 128, 256}));
  EXPECT_EQ(e1.network.step_embed_dim, 128);
  EXPECT_EQ(e1.updates, 20000);
  EXPECT_EQ(e1.batch_size, 128);
  EXPECT_DOUBLE_EQ(e1.ema_decay, 0.995);
  EXPECT_EQ(e1.sampler, SamplerKind::kDdim);
  EXPECT_EQ(e1.sampling_steps, 16);
  EXPECT_EQ(e1.train_seed, 0u);
  EXPECT_EQ(e1.loader_seed, 100u);
  EXPECT_EQ(e1.diffusion_seed, 200u);
  const Recipe e2 = Recipe::Preset("exp2");
  EXPECT_EQ(e2.n_action_steps, 8);
  EXPECT_EQ(e2.lr_schedule, LrSchedule::kCosine);
  EXPECT_EQ(e2.warmup_updates, 500);
  EXPECT_DOUBLE_EQ(e2.ema_decay, 0.999);
  EXPECT_EQ(e2.sampler, SamplerKind::kDdpm);
  EXPECT_EQ(e2.sampling_steps, 100);
  EXPECT_EQ(e2.updates, 60000);
  EXPECT_EQ(Recipe::Preset("exp2-skill").updates, 20000);
  // exp2-quick: quick's network and budget, the Exp. 2 sampler
  const Recipe q = Recipe::Preset("quick"), q2 = Recipe::Preset("exp2-quick");
  EXPECT_EQ(q.sampler, SamplerKind::kDdim);
  EXPECT_EQ(q2.sampler, SamplerKind::kDdpm);
  EXPECT_EQ(q2.sampling_steps, 100);
  EXPECT_EQ(q2.name, "exp2-quick");
  nlohmann::json a = q.ToJson(), b = q2.ToJson();
  for (const char* k : {"name", "sampler", "sampling_steps"}) a.erase(k), b.erase(k);
  EXPECT_EQ(a, b);
  // exp2-cpu: exp2-quick with the paper's widths and 6,000 updates
  const Recipe c = Recipe::Preset("exp2-cpu");
  EXPECT_EQ(c.network.down_dims, (std::vector<int>{64, 128, 256}));
  EXPECT_EQ(c.updates, 6000);
  a = q2.ToJson(), b = c.ToJson();
  for (const char* k : {"name", "network", "updates"}) a.erase(k), b.erase(k);
  EXPECT_EQ(a, b);
  APPL_EXPECT_THROWS_MESSAGE(Recipe::Preset("fast"), Error,
                             "recipe 'fast' is unknown (known: exp1, exp2, exp2-skill, quick, exp2-quick, exp2-cpu)");
}

TEST(RecipeTest, JsonRoundTripAndOverrides) {
  Recipe r = Recipe::Preset("quick");
  r.Override("updates=123");
  r.Override("network.down_dims=[16,32]");
  r.Override("sampling_steps=100");
  r.Override("sampler=ddpm");
  r.Override("input_min_range=0.05");
  r.Override("action_normalizer=limits");
  EXPECT_DOUBLE_EQ(r.input_min_range, 0.05);
  EXPECT_EQ(r.action_normalizer, "limits");
  EXPECT_EQ(r.updates, 123);
  EXPECT_EQ(r.network.down_dims, (std::vector<int>{16, 32}));
  EXPECT_EQ(r.sampler, SamplerKind::kDdpm);
  const Recipe back = Recipe::FromJson(r.ToJson());
  EXPECT_EQ(back.ToJson(), r.ToJson());
}

TEST(RecipeTest, InvalidValuesNameTheFieldAndRule) {
  Recipe r = Recipe::Preset("exp1");
  APPL_EXPECT_THROWS_MESSAGE(r.Override("horizon=10"), Error,
                             "recipe.horizon = 10 is not divisible by 2^(levels-1) = 4");
  APPL_EXPECT_THROWS_MESSAGE(r.Override("learning_rate=1"), Error, "unknown field 'learning_rate'");
  APPL_EXPECT_THROWS_MESSAGE(r.Override("network.n_groups=7"), Error,
                             "must be a positive multiple of network.n_groups = 7");
  APPL_EXPECT_THROWS_MESSAGE(r.Override("updates"), Error, "expected key=value");
  APPL_EXPECT_THROWS_MESSAGE(r.Override("sampler=euler"), Error,
                             "recipe.sampler = 'euler': expected 'ddim' or 'ddpm'");
  APPL_EXPECT_THROWS_MESSAGE(Recipe::FromJson({{"horizon", "long"}}), Error,
                             "recipe.horizon: value \"long\" has the wrong type");
  APPL_EXPECT_THROWS_MESSAGE(r.Override("input_min_range=0"), Error,
                             "recipe.input_min_range = 0: must be finite and >= 0.0001");
  APPL_EXPECT_THROWS_MESSAGE(r.Override("action_normalizer=minmax"), Error,
                             "recipe.action_normalizer = 'minmax': expected 'symmetric', 'limits' or 'gaussian'");
  EXPECT_EQ(r.horizon, 16);  // a failed override leaves the recipe unchanged
  EXPECT_DOUBLE_EQ(r.input_min_range, 0.01);
  EXPECT_EQ(r.action_normalizer, "symmetric");
}

TEST(RecipeTest, ChoicesAreReadOnceAndWrittenAsTheirSpelling) {
  const Recipe e2 = Recipe::Preset("exp2");
  const nlohmann::json j = e2.ToJson();
  EXPECT_EQ(j.at("lr_schedule"), "cosine");
  EXPECT_EQ(j.at("ema"), "fixed");
  EXPECT_EQ(j.at("sampler"), "ddpm");
  EXPECT_EQ(Recipe::Preset("exp1").ToJson().at("lr_schedule"), "constant");
  Recipe r = Recipe::Preset("quick");
  r.Override("ema=power");
  EXPECT_EQ(r.ema, EmaSchedule::kPower);
  EXPECT_EQ(r.ToJson().at("ema"), "power");
  r.Override("lr_schedule=cosine");
  EXPECT_EQ(r.lr_schedule, LrSchedule::kCosine);
  EXPECT_EQ(Recipe::FromJson({{"sampler", "ddim"}}).sampler, SamplerKind::kDdim);
  EXPECT_STREQ(Name(SamplerKind::kDdpm), "ddpm");
  APPL_EXPECT_THROWS_MESSAGE(r.Override("lr_schedule=step"), Error,
                             "recipe.lr_schedule = 'step': expected 'constant' or 'cosine'");
  APPL_EXPECT_THROWS_MESSAGE(r.Override("ema=ramp"), Error, "recipe.ema = 'ramp': expected 'fixed' or 'power'");
  APPL_EXPECT_THROWS_MESSAGE(Recipe::FromJson({{"sampler", 3}}), Error,
                             "recipe.sampler: value 3 has the wrong type");
  // Validation that depends on a choice still runs.
  APPL_EXPECT_THROWS_MESSAGE(Recipe::FromJson({{"sampler", "ddpm"}}), Error,
                             "recipe.sampling_steps = 16: the ddpm sampler runs every training step (100)");
}

}  // namespace
}  // namespace appl::policy
