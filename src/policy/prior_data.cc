#include "appl/policy/prior_data.h"

#include <algorithm>

#include "appl/core/error.h"
#include "appl/core/rng.h"

namespace appl::policy {

PriorSampler::PriorSampler(const TrainingSet& set, const std::vector<prior::Trajectory>& trajectories,
                           const prior::Program& program, int n_obs_steps, int horizon, int n_action_steps)
    : program_(program), traj_(trajectories), obs_dim_(set.obs_dim), n_obs_(n_obs_steps), horizon_(horizon) {
  APPL_CHECK(program.obs_schema() == set.schema, "prior '", program.id(), "' was compiled for schema '",
             program.obs_schema().name(), "'; the training data has schema '", set.schema.name(), "'");
  APPL_CHECK(program.action_schema() == set.action_schema, "prior '", program.id(),
             "' was compiled for another action layout than the training data's");
  APPL_DEMAND(trajectories.size() == set.episodes.size(), "trajectories do not match the training set");
  const WindowSampler ws(set, n_obs_steps, horizon, n_action_steps);
  for (size_t w = 0; w < ws.size(); ++w) windows_.push_back(ws.window(w));
  for (const auto& h : program.aux()) aux_dim_ += h.dim;
}

void PriorSampler::Fill(size_t w, const double* shift, float* phi, float* gate, float* z, float* aux,
                        float* aux_mask) const {
  const auto& win = windows_[w];
  const prior::Trajectory& tr = traj_[win.episode];
  prior::Timeline tl = tr.timeline(obs_dim_);
  tl.shift = shift;
  const int now = win.start + n_obs_ - 1;  // >= 0 by the window rule
  const int d = program_.input_dim(), a = program_.action_dim();
  std::vector<double> p(d), g(d), zz(a);
  program_.Inputs(tl, now, p.data(), g.data());
  std::copy(p.begin(), p.end(), phi);
  std::copy(g.begin(), g.end(), gate);
  for (int k = 0; k < horizon_; ++k) {
    const int row = std::clamp(win.start + k, 0, tr.length - 1);
    program_.Encode(tl, now, row, tr.actions.data() + static_cast<size_t>(row) * a, zz.data());
    std::copy(zz.begin(), zz.end(), z + static_cast<size_t>(k) * a);
  }
  int col = 0;
  for (size_t h = 0; h < program_.aux().size(); ++h) {
    std::vector<double> y(program_.aux()[h].dim);
    const bool valid = program_.AuxTarget(tl, now, static_cast<int>(h), y.data());
    for (double v : y) aux[col++] = static_cast<float>(valid ? v : 0.0);
    aux_mask[h] = valid ? 1.0f : 0.0f;
  }
}

bool PriorSampler::DrawShift(Rng& rng, std::vector<double>& shift) const {
  if (program_.augment().empty()) return false;
  shift.assign(obs_dim_, 0.0);
  for (const auto& aug : program_.augment()) {
    double delta[3];
    for (int i = 0; i < 3; ++i) delta[i] = aug.range[i] > 0 ? rng.Uniform(-aug.range[i], aug.range[i]) : 0.0;
    for (const auto& f : aug.fields) {
      const int off = program_.obs_schema().OffsetOf(f);
      for (int i = 0; i < 3; ++i) shift[off + i] += delta[i];
    }
  }
  return true;
}

std::vector<float> PriorSampler::InputRows() const {
  const int d = program_.input_dim();
  std::vector<float> out;
  std::vector<double> p(d), g(d);
  for (const auto& tr : traj_) {
    const prior::Timeline tl = tr.timeline(obs_dim_);
    for (int t = 0; t < tr.length; ++t) {
      program_.Inputs(tl, t, p.data(), g.data());
      out.insert(out.end(), p.begin(), p.end());
    }
  }
  return out;
}

std::vector<float> PriorSampler::ActionRows() const {
  const int d = program_.input_dim(), a = program_.action_dim();
  std::vector<float> out;
  std::vector<float> phi(d), gate(d), z(static_cast<size_t>(horizon_) * a), aux(aux_dim_), mask(aux_heads());
  for (size_t w = 0; w < windows_.size(); ++w) {
    Fill(w, nullptr, phi.data(), gate.data(), z.data(), aux.data(), mask.data());
    out.insert(out.end(), z.begin(), z.end());
  }
  return out;
}

std::vector<std::vector<float>> PriorSampler::AuxRows() const {
  std::vector<std::vector<float>> out(program_.aux().size());
  for (const auto& tr : traj_) {
    const prior::Timeline tl = tr.timeline(obs_dim_);
    for (int t = 0; t < tr.length; ++t) {
      for (size_t h = 0; h < program_.aux().size(); ++h) {
        std::vector<double> y(program_.aux()[h].dim);
        if (program_.AuxTarget(tl, t, static_cast<int>(h), y.data())) out[h].insert(out[h].end(), y.begin(), y.end());
      }
    }
  }
  return out;
}

}  // namespace appl::policy
