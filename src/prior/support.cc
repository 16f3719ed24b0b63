#include "appl/prior/support.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include <Eigen/Cholesky>

#include "appl/core/error.h"

namespace appl::prior {

namespace {
constexpr double kAbsTol = 1e-6;

double Scale(double lo, double hi) { return std::max(hi - lo, 1e-3); }
}  // namespace

std::vector<std::string> ComponentNames(const Program& program) {
  std::vector<std::string> out;
  for (const auto& in : program.inputs()) {
    if (in.dim == 1) {
      out.push_back(in.name);
      continue;
    }
    for (int k = 0; k < in.dim; ++k) out.push_back(in.name + "[" + std::to_string(k) + "]");
  }
  return out;
}

nlohmann::json Applicability::ToJson() const {
  return {{"inside", inside},       {"ranges_ok", ranges_ok},   {"distance", distance},
          {"threshold", threshold}, {"worst", worst_name},      {"worst_margin", worst >= 0 ? margin[worst] : 0.0},
          {"outside", outside}};
}

Support Support::Fit(const Program& program, const std::vector<Trajectory>& data, double margin, double shrinkage) {
  APPL_CHECK(!data.empty(), "support of prior '", program.id(), "': no training trajectories");
  APPL_CHECK(margin >= 0 && margin <= 10, "support margin ", margin, " is outside [0, 10]");
  APPL_CHECK(shrinkage > 0 && shrinkage <= 1, "support shrinkage ", shrinkage, " is outside (0, 1]");
  Support s;
  s.names_ = ComponentNames(program);
  s.margin_ = margin;
  s.shrinkage_ = shrinkage;
  const int d = program.input_dim();
  const int D = program.obs_schema().dim();
  std::vector<double> rows;  // n × d
  std::vector<double> phi(d), gate(d);
  s.lo_.assign(d, std::numeric_limits<double>::infinity());
  s.hi_.assign(d, -std::numeric_limits<double>::infinity());
  s.entry_lo_ = s.lo_;
  s.entry_hi_ = s.hi_;
  for (const Trajectory& tr : data) {
    const Timeline tl = tr.timeline(D);
    for (int t = 0; t < tr.length; ++t) {
      program.Inputs(tl, t, phi.data(), gate.data());
      for (int j = 0; j < d; ++j) {
        APPL_CHECK(std::isfinite(phi[j]), "support of prior '", program.id(), "': input ", s.names_[j],
                   " is not finite at row ", t, " of a training trajectory");
        s.lo_[j] = std::min(s.lo_[j], phi[j]);
        s.hi_[j] = std::max(s.hi_[j], phi[j]);
        if (t == 0) {
          s.entry_lo_[j] = std::min(s.entry_lo_[j], phi[j]);
          s.entry_hi_[j] = std::max(s.entry_hi_[j], phi[j]);
        }
      }
      rows.insert(rows.end(), phi.begin(), phi.end());
    }
    s.n_entries_ += tr.length > 0;
  }
  const int n = static_cast<int>(rows.size() / d);
  APPL_CHECK(n >= 2, "support of prior '", program.id(), "': needs at least 2 training states, got ", n);
  s.n_states_ = n;
  s.mean_.assign(d, 0.0);
  s.scale_.assign(d, 1.0);
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < d; ++j) s.mean_[j] += rows[static_cast<size_t>(i) * d + j] / n;
  for (int j = 0; j < d; ++j) {
    double v = 0;
    for (int i = 0; i < n; ++i) {
      const double e = rows[static_cast<size_t>(i) * d + j] - s.mean_[j];
      v += e * e;
    }
    const double sd = std::sqrt(v / (n - 1));
    if (sd > 1e-9) {
      s.active_.push_back(j);
      s.scale_[j] = sd;
    }
  }
  const int a = static_cast<int>(s.active_.size());
  Eigen::MatrixXd z(n, a);
  for (int i = 0; i < n; ++i)
    for (int k = 0; k < a; ++k) {
      const int j = s.active_[k];
      z(i, k) = (rows[static_cast<size_t>(i) * d + j] - s.mean_[j]) / s.scale_[j];
    }
  Eigen::MatrixXd cov = a > 0 ? Eigen::MatrixXd((z.transpose() * z) / (n - 1)) : Eigen::MatrixXd(0, 0);
  cov = (1 - shrinkage) * cov + shrinkage * Eigen::MatrixXd::Identity(a, a);
  s.precision_ = cov.ldlt().solve(Eigen::MatrixXd::Identity(a, a));
  double worst = 0;
  for (int i = 0; i < n; ++i) worst = std::max(worst, s.Distance(rows.data() + static_cast<size_t>(i) * d));
  s.threshold_ = (1 + margin) * worst;
  return s;
}

double Support::Distance(const double* phi) const {
  const int a = static_cast<int>(active_.size());
  Eigen::VectorXd z(a);
  for (int k = 0; k < a; ++k) z[k] = (phi[active_[k]] - mean_[active_[k]]) / scale_[active_[k]];
  return std::sqrt(std::max(0.0, z.dot(precision_ * z)));
}

Applicability Support::Check(const double* phi, bool entry) const {
  Applicability out;
  const int d = dim();
  const std::vector<double>& lo = entry ? entry_lo_ : lo_;
  const std::vector<double>& hi = entry ? entry_hi_ : hi_;
  out.margin.resize(d);
  out.ranges_ok = true;
  for (int j = 0; j < d; ++j) {
    const double tol = margin_ * (hi[j] - lo[j]) + kAbsTol;
    const double m = std::min(phi[j] - (lo[j] - tol), (hi[j] + tol) - phi[j]) / Scale(lo[j], hi[j]);
    out.margin[j] = std::isfinite(m) ? m : -std::numeric_limits<double>::infinity();
    if (!(out.margin[j] >= 0)) {
      out.ranges_ok = false;
      out.outside.push_back(names_[j]);
    }
    if (out.worst < 0 || out.margin[j] < out.margin[out.worst]) out.worst = j;
  }
  if (out.worst >= 0) out.worst_name = names_[out.worst];
  out.distance = Distance(phi);
  out.threshold = threshold_;
  out.inside = out.ranges_ok && out.distance <= threshold_;
  return out;
}

Applicability Support::CheckAt(const Program& program, const Timeline& tl, int t, bool entry) const {
  APPL_CHECK(program.input_dim() == dim(), "support has ", dim(), " components but prior '", program.id(),
             "' has ", program.input_dim(), " inputs");
  std::vector<double> phi(dim()), gate(dim());
  program.Inputs(tl, t, phi.data(), gate.data());
  return Check(phi.data(), entry);
}

nlohmann::json Support::ToJson() const {
  nlohmann::json comps = nlohmann::json::array();
  for (int j = 0; j < dim(); ++j) {
    comps.push_back({{"name", names_[j]}, {"lo", lo_[j]}, {"hi", hi_[j]}, {"entry_lo", entry_lo_[j]},
                     {"entry_hi", entry_hi_[j]}, {"mean", mean_[j]}, {"scale", scale_[j]}});
  }
  std::vector<double> prec(precision_.data(), precision_.data() + precision_.size());
  return {{"format", "appl-support"},
          {"version", 1},
          {"margin", margin_},
          {"shrinkage", shrinkage_},
          {"n_states", n_states_},
          {"n_entries", n_entries_},
          {"components", comps},
          {"distance", {{"kind", "mahalanobis"}, {"active", active_}, {"precision", prec}, {"threshold", threshold_}}}};
}

Support Support::FromJson(const nlohmann::json& j) {
  Support s;
  try {
    APPL_CHECK(j.at("format") == "appl-support", "support: format is ", j.at("format").dump(), ", expected \"appl-support\"");
    APPL_CHECK(j.at("version") == 1, "support: version ", j.at("version").dump(), " is not supported (expected 1)");
    s.margin_ = j.at("margin").get<double>();
    s.shrinkage_ = j.at("shrinkage").get<double>();
    s.n_states_ = j.at("n_states").get<int>();
    s.n_entries_ = j.at("n_entries").get<int>();
    for (const auto& c : j.at("components")) {
      s.names_.push_back(c.at("name").get<std::string>());
      s.lo_.push_back(c.at("lo").get<double>());
      s.hi_.push_back(c.at("hi").get<double>());
      s.entry_lo_.push_back(c.at("entry_lo").get<double>());
      s.entry_hi_.push_back(c.at("entry_hi").get<double>());
      s.mean_.push_back(c.at("mean").get<double>());
      s.scale_.push_back(c.at("scale").get<double>());
    }
    const auto& dist = j.at("distance");
    s.active_ = dist.at("active").get<std::vector<int>>();
    const auto prec = dist.at("precision").get<std::vector<double>>();
    s.threshold_ = dist.at("threshold").get<double>();
    const size_t a = s.active_.size();
    APPL_CHECK(prec.size() == a * a, "support: distance.precision has ", prec.size(), " values; expected ", a * a);
    for (int k : s.active_) APPL_CHECK(k >= 0 && k < s.dim(), "support: distance.active holds ", k, ", outside [0, ", s.dim(), ")");
    s.precision_ = Eigen::Map<const Eigen::MatrixXd>(prec.data(), static_cast<Eigen::Index>(a), static_cast<Eigen::Index>(a));
  } catch (const nlohmann::json::exception& e) {
    throw Error(std::string("support: malformed SUPPORT.json: ") + e.what());
  }
  return s;
}

}  // namespace appl::prior
