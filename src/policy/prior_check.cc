#include "appl/policy/prior_check.h"

#include <algorithm>
#include <cmath>
#include <sstream>

#include "appl/core/error.h"
#include "appl/core/rng.h"
#include "appl/core/strings.h"
#include "appl/policy/network.h"
#include "appl/policy/prior_data.h"
#include "appl/policy/scheduler.h"
#include "appl/policy/trainer.h"
#include "appl/prior/support.h"

namespace appl::policy {

bool InterfaceReport::ok() const {
  return std::all_of(items.begin(), items.end(), [](const Item& i) { return i.ok; });
}

nlohmann::json InterfaceReport::ToJson() const {
  nlohmann::json checks = nlohmann::json::array();
  for (const auto& i : items) checks.push_back({{"name", i.name}, {"ok", i.ok}, {"detail", i.detail}});
  return {{"program", program_id},  {"program_sha256", program_sha256}, {"ok", ok()},
          {"input_dim", input_dim}, {"cond_dim", cond_dim},             {"action_dim", action_dim},
          {"states", states},       {"windows", windows},               {"roundtrip_error", roundtrip_error},
          {"parameters", parameters}, {"budget", budget},               {"checks", checks},
          {"notes", notes}};
}

std::string InterfaceReport::ToTable() const {
  std::ostringstream out;
  out << "prior " << program_id << " (sha256 " << program_sha256.substr(0, 16) << "): phi " << input_dim
      << " values -> condition " << cond_dim << ", " << action_dim << " action coordinates; " << states
      << " states, " << windows << " windows\n";
  size_t width = 0;
  for (const auto& i : items) width = std::max(width, i.name.size());
  for (const auto& i : items) {
    out << "  " << (i.ok ? "ok  " : "FAIL") << "  " << i.name << std::string(width - i.name.size() + 2, ' ')
        << i.detail << "\n";
  }
  for (const auto& n : notes) out << "  note  " << n << "\n";
  out << (ok() ? "interface check passed\n" : "interface check FAILED\n");
  return out.str();
}

namespace {

bool AllFinite(const float* x, size_t n) {
  for (size_t i = 0; i < n; ++i)
    if (!std::isfinite(x[i])) return false;
  return true;
}

}  // namespace

InterfaceReport CheckInterface(const prior::Program& program_in, const TrainingSet& data, const Recipe& recipe) {
  recipe.Validate();
  APPL_CHECK(!data.episodes.empty(), "interface check: the training set is empty");
  const std::vector<prior::Trajectory> traj = ToTrajectories(data, program_in);
  prior::Program program = program_in;
  if (program.needs_fit()) program.FitGains(traj);
  InterfaceReport r;
  r.program_id = program.id();
  r.program_sha256 = program.Sha256();
  r.input_dim = program.input_dim();
  r.cond_dim = program.cond_dim();
  r.action_dim = program.action_dim();
  r.states = data.total_steps();
  const int D = data.obs_dim, A = data.action_dim, d = program.input_dim();
  const PriorSampler sampler(data, traj, program, recipe.n_obs_steps, recipe.horizon, recipe.n_action_steps);
  r.windows = static_cast<int64_t>(sampler.size());
  const auto names = prior::ComponentNames(program);

  // Finite values: phi and gates at every row, z and auxiliary targets of every window.
  {
    std::string where;
    std::vector<double> phi(d), gate(d);
    for (size_t e = 0; e < traj.size() && where.empty(); ++e) {
      const prior::Timeline tl = traj[e].timeline(D);
      for (int t = 0; t < traj[e].length && where.empty(); ++t) {
        program.Inputs(tl, t, phi.data(), gate.data());
        for (int j = 0; j < d && where.empty(); ++j)
          if (!std::isfinite(phi[j]) || !std::isfinite(gate[j]))
            where = "input " + names[j] + " = " + FormatDouble(phi[j]) + " at demo " + std::to_string(e) + " row " +
                    std::to_string(t);
      }
    }
    std::vector<float> p(d), g(d), z(static_cast<size_t>(recipe.horizon) * A), aux(sampler.aux_dim()),
        mask(sampler.aux_heads());
    for (size_t w = 0; w < sampler.size() && where.empty(); ++w) {
      sampler.Fill(w, nullptr, p.data(), g.data(), z.data(), aux.data(), mask.data());
      if (!AllFinite(z.data(), z.size())) where = "action coordinates of window " + std::to_string(w);
      if (!AllFinite(aux.data(), aux.size())) where = "auxiliary targets of window " + std::to_string(w);
    }
    r.items.push_back({"finite", where.empty(), where.empty() ? "every input, gate, z and target" : where});
  }

  // Round trip over every (chunk, step) pair the windows use.
  {
    const WindowSampler ws(data, recipe.n_obs_steps, recipe.horizon, recipe.n_action_steps);
    double worst = 0;
    std::string at;
    std::vector<double> z(A), back(A);
    for (size_t w = 0; w < ws.size(); ++w) {
      const auto& win = ws.window(w);
      const prior::Trajectory& tr = traj[win.episode];
      const prior::Timeline tl = tr.timeline(D);
      const int now = win.start + recipe.n_obs_steps - 1;
      for (int k = 0; k < recipe.horizon; ++k) {
        const int row = std::clamp(win.start + k, 0, tr.length - 1);
        const double* a = tr.actions.data() + static_cast<size_t>(row) * A;
        program.Encode(tl, now, row, a, z.data());
        program.Decode(tl, now, row, z.data(), back.data());
        double scale = 1;
        for (int i = 0; i < A; ++i) scale = std::max(scale, std::abs(a[i]));
        for (int i = 0; i < A; ++i) {
          const double err = std::abs(back[i] - a[i]) / scale;
          if (!(err <= worst)) {
            worst = std::isfinite(err) ? err : INFINITY;
            at = "demo " + std::to_string(win.episode) + " row " + std::to_string(row) + " (chunk row " +
                 std::to_string(now) + "), action column " + std::to_string(i);
          }
        }
      }
    }
    r.roundtrip_error = worst;
    r.items.push_back({"round-trip", worst < 1e-5,
                       "max |decode(encode(a)) - a| / max(1, |a|) = " + FormatDouble(worst) +
                           (worst > 0 ? " at " + at : "") + " (limit 1e-5)"});
  }

  // Causality: replace the rows after t by noise; nothing evaluated at t may change.
  {
    std::string where;
    Rng rng(17);
    std::vector<double> p0(d), g0(d), p1(d), g1(d), z0(A), z1(A);
    for (size_t e = 0; e < traj.size() && where.empty(); ++e) {
      const prior::Trajectory& tr = traj[e];
      const int stride = std::max(1, tr.length / 8);
      for (int t = 0; t + 1 < tr.length && where.empty(); t += stride) {
        prior::Trajectory noisy = tr;
        for (size_t i = static_cast<size_t>(t + 1) * D; i < noisy.obs.size(); ++i) noisy.obs[i] = rng.Uniform(-1, 1);
        const prior::Timeline a = tr.timeline(D), b = noisy.timeline(D);
        program.Inputs(a, t, p0.data(), g0.data());
        program.Inputs(b, t, p1.data(), g1.data());
        const double* act = tr.actions.data() + static_cast<size_t>(t) * A;
        program.Encode(a, t, t, act, z0.data());
        program.Encode(b, t, t, act, z1.data());
        if (p0 != p1 || g0 != g1) where = "inputs at demo " + std::to_string(e) + " row " + std::to_string(t);
        else if (z0 != z1) where = "action coordinates at demo " + std::to_string(e) + " row " + std::to_string(t);
      }
    }
    r.items.push_back({"causality", where.empty(),
                       where.empty() ? "inputs, gates and z at row t ignore rows after t"
                                     : where + " read observations after their row"});
  }

  // Parameter budget.
  r.parameters = NetworkParameterCount(program, A, recipe.network);
  r.budget = 3 * NetworkParameterCount(StateHistoryPrior(data, recipe.n_obs_steps), A, recipe.network);
  r.items.push_back({"budget", r.parameters <= r.budget,
                     std::to_string(r.parameters) + " parameters; budget 3 x B0 = " + std::to_string(r.budget)});

  // Gradient reaches every learned module (one loss evaluation, no update).
  {
    const PriorNormalizers norms = PriorNormalizers::Fit(sampler, program, recipe);
    const int batch = static_cast<int>(std::min<size_t>(16, sampler.size()));
    PriorBatcher batcher(sampler, norms, program, batch);
    for (int b = 0; b < batch; ++b) batcher.Set(b, static_cast<size_t>(b) * sampler.size() / batch, nullptr);
    const PriorBatch pb = batcher.Finish();
    torch::manual_seed(recipe.train_seed);
    PriorNetwork net(program, A, recipe.network);
    net->train();
    const NoiseSchedule schedule(recipe.train_diffusion_steps, recipe.beta_schedule);
    Rng noise(recipe.diffusion_seed);
    auto t = torch::randint(0, recipe.train_diffusion_steps, {batch}, torch::kInt64);
    auto eps = NormalTensor({batch, recipe.horizon, A}, noise);
    const Encoded enc = net->Encode(pb.phi);
    auto loss = (net->unet()->forward(schedule.AddNoise(pb.trajectory, eps, t), t, enc.cond) - eps).pow(2).mean();
    if (sampler.aux_heads() > 0) loss = loss + net->AuxiliaryLoss(enc, pb.aux, pb.aux_mask);
    loss.backward();
    for (const auto& [name, params] : net->LearnedModules()) {
      double g = 0;
      int64_t n = 0;
      for (const auto& p : params) {
        n += p.numel();
        if (p.grad().defined()) g += p.grad().abs().sum().item<double>();
      }
      r.items.push_back({"gradient:" + name, g > 0 && std::isfinite(g),
                         std::to_string(n) + " parameters, |grad|_1 = " + FormatFixed(g, 4)});
    }
  }

  // Augmentations preserve labels on the data.
  for (size_t k = 0; k < program.augment().size(); ++k) {
    const auto& aug = program.augment()[k];
    std::vector<double> shift(static_cast<size_t>(D) + A, 0.0);
    AddTranslation(program, aug, aug.range, shift.data());
    double label_change = 0, input_change = 0;
    std::vector<float> p0(d), g0(d), z0(static_cast<size_t>(recipe.horizon) * A), a0(sampler.aux_dim()),
        m0(sampler.aux_heads());
    std::vector<float> p1 = p0, g1 = g0, z1 = z0, a1 = a0, m1 = m0;
    for (size_t w = 0; w < sampler.size(); w += 3) {
      sampler.Fill(w, nullptr, p0.data(), g0.data(), z0.data(), a0.data(), m0.data());
      sampler.Fill(w, shift.data(), p1.data(), g1.data(), z1.data(), a1.data(), m1.data());
      for (size_t i = 0; i < z0.size(); ++i) label_change = std::max(label_change, double(std::abs(z1[i] - z0[i])));
      for (size_t i = 0; i < a0.size(); ++i) label_change = std::max(label_change, double(std::abs(a1[i] - a0[i])));
      for (size_t i = 0; i < p0.size(); ++i) input_change = std::max(input_change, double(std::abs(p1[i] - p0[i])));
    }
    r.items.push_back({"augment:" + std::to_string(k), label_change < 1e-5,
                       "translating " + std::to_string(aug.fields.size()) + " point fields by the full range changes "
                       "z and aux targets by at most " + FormatDouble(label_change)});
    if (input_change == 0)
      r.notes.push_back("augmentation " + std::to_string(k) + " changes no input: it has no effect on training");
  }
  if (program.passthrough_inputs().empty() && program.encoders().empty())
    r.notes.push_back("the condition is empty");
  return r;
}

}  // namespace appl::policy
