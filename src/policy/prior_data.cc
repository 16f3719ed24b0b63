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
  std::vector<double> moved(shift ? a : 0);
  for (int k = 0; k < horizon_; ++k) {
    const int row = std::clamp(win.start + k, 0, tr.length - 1);
    const double* act = tr.actions.data() + static_cast<size_t>(row) * a;
    if (shift) {  // the translated scene's demonstrated action
      for (int j = 0; j < a; ++j) moved[j] = act[j] + shift[obs_dim_ + j];
      act = moved.data();
    }
    program_.Encode(tl, now, row, act, zz.data());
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

void AddTranslation(const prior::Program& program, const prior::AugmentSpec& aug, const double delta[3],
                    double* shift) {
  const int D = program.obs_schema().dim();
  for (const auto& f : aug.fields) {
    const int off = program.obs_schema().OffsetOf(f);
    for (int i = 0; i < 3; ++i) shift[off + i] += delta[i];
  }
  for (const auto& f : aug.action_fields) {
    const int off = D + program.action_schema().OffsetOf(f);
    for (int i = 0; i < 3; ++i) shift[off + i] += delta[i];
  }
}

bool PriorSampler::DrawShift(Rng& rng, std::vector<double>& shift) const {
  if (program_.augment().empty()) return false;
  shift.assign(static_cast<size_t>(obs_dim_) + program_.action_dim(), 0.0);
  for (const auto& aug : program_.augment()) {
    double delta[3];
    for (int i = 0; i < 3; ++i) delta[i] = aug.range[i] > 0 ? rng.Uniform(-aug.range[i], aug.range[i]) : 0.0;
    AddTranslation(program_, aug, delta, shift.data());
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

PriorNormalizers PriorNormalizers::Fit(const PriorSampler& sampler, const prior::Program& program,
                                       const Recipe& recipe) {
  PriorNormalizers n;
  n.input = Normalizer::Fit(recipe.normalizer, sampler.InputRows(), sampler.input_dim(), recipe.input_min_range);
  n.action = Normalizer::Fit(recipe.action_normalizer, sampler.ActionRows(), sampler.action_dim());
  const auto rows = sampler.AuxRows();
  for (size_t k = 0; k < program.aux().size(); ++k) {
    const auto& spec = program.aux()[k];
    APPL_CHECK(!rows[k].empty(), "prior '", program.id(), "': auxiliary head '", spec.name,
               "' has no valid target on the training data (its mask or future window never holds)");
    Normalizer a = Normalizer::Fit("gaussian", rows[k], spec.dim);
    if (spec.loss == prior::AuxLoss::kBce) {
      for (float v : rows[k])
        APPL_CHECK(v >= 0 && v <= 1, "prior '", program.id(), "': bce head '", spec.name, "' has target ", v,
                   " outside [0, 1] on the training data");
      for (int c = 0; c < spec.dim; ++c) a.SetIdentity(c);
    }
    n.aux.push_back(a);
  }
  return n;
}

nlohmann::json PriorNormalizers::ToJson(const prior::Program& program) const {
  nlohmann::json j = {{"input", input.ToJson()}, {"action", action.ToJson()}};
  if (!aux.empty()) {
    nlohmann::json a = nlohmann::json::object();
    for (size_t k = 0; k < aux.size(); ++k) a[program.aux()[k].name] = aux[k].ToJson();
    j["aux"] = a;
  }
  return j;
}

PriorBatcher::PriorBatcher(const PriorSampler& sampler, const PriorNormalizers& norms, const prior::Program& program,
                           int batch)
    : s_(sampler), n_(norms), p_(program), batch_(batch) {
  const size_t B = static_cast<size_t>(batch);
  phi_.resize(B * s_.input_dim());
  gate_.resize(phi_.size());
  z_.resize(B * s_.horizon() * s_.action_dim());
  aux_.resize(B * s_.aux_dim());
  mask_.resize(B * s_.aux_heads());
}

void PriorBatcher::Set(int b, size_t w, const double* shift) {
  const size_t i = static_cast<size_t>(b);
  s_.Fill(w, shift, &phi_[i * s_.input_dim()], &gate_[i * s_.input_dim()],
          &z_[i * s_.horizon() * s_.action_dim()], &aux_[i * s_.aux_dim()], &mask_[i * s_.aux_heads()]);
}

PriorBatch PriorBatcher::Finish() {
  const size_t B = static_cast<size_t>(batch_);
  n_.input.Normalize(phi_.data(), B);
  for (size_t i = 0; i < phi_.size(); ++i) phi_[i] *= gate_[i];
  n_.action.Normalize(z_.data(), B * s_.horizon());
  for (size_t b = 0; b < B; ++b) {
    int col = 0;
    for (size_t k = 0; k < n_.aux.size(); ++k) {
      n_.aux[k].Normalize(&aux_[b * s_.aux_dim() + col], 1);
      col += p_.aux()[k].dim;
    }
  }
  PriorBatch out;
  out.phi = torch::from_blob(phi_.data(), {batch_, s_.input_dim()}, torch::kFloat32);
  out.trajectory = torch::from_blob(z_.data(), {batch_, s_.horizon(), s_.action_dim()}, torch::kFloat32);
  if (s_.aux_heads() > 0) {
    out.aux = torch::from_blob(aux_.data(), {batch_, s_.aux_dim()}, torch::kFloat32);
    out.aux_mask = torch::from_blob(mask_.data(), {batch_, s_.aux_heads()}, torch::kFloat32);
  }
  return out;
}

}  // namespace appl::policy
