// The training support R_i of a prior's input vector phi and the applicability check
// A_i = {o : phi(o) in R_i}.  See docs/prior-language.md, "Support and applicability":
//
//   * per component j: the range [lo_j, hi_j] of phi_j over all training states, widened
//     by tol_j = margin · (hi_j − lo_j) + 1e-6;
//   * a Mahalanobis distance d(phi) over the non-constant components (standardized, with
//     the covariance shrunk towards the identity by `shrinkage`), with the threshold
//     (1 + margin) · max over training states of d;
//   * phi is inside when every component lies in its widened range and d <= threshold.
//     The entry check (is this a state the policy may be *started* from?) uses the ranges
//     over the trajectories' first rows instead, widened the same way, and the same d.
#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>
#include <nlohmann/json.hpp>

#include "appl/prior/program.h"

namespace appl::prior {

/// The verdict on one input vector.
struct Applicability {
  bool inside = false;
  bool ranges_ok = false;       ///< every component within its widened range
  double distance = 0;          ///< Mahalanobis distance d(phi)
  double threshold = 0;
  /// Per component: signed distance to the nearest widened bound, in units of the
  /// component's training range (>= 0 inside, < 0 outside).
  std::vector<double> margin;
  int worst = -1;               ///< component with the smallest margin
  std::string worst_name;       ///< e.g. "rel[1]"
  std::vector<std::string> outside;  ///< names of components outside their range

  nlohmann::json ToJson() const;
};

class Support {
 public:
  Support() = default;
  /// Fits the support over every row of `data` (and the first rows as entry states).
  static Support Fit(const Program& program, const std::vector<Trajectory>& data, double margin = 0.1,
                     double shrinkage = 0.1);

  /// Checks an input vector (length dim()).
  Applicability Check(const double* phi, bool entry) const;
  /// Evaluates the program's inputs at row t of a timeline and checks them.
  Applicability CheckAt(const Program& program, const Timeline& tl, int t, bool entry) const;

  int dim() const { return static_cast<int>(names_.size()); }
  const std::vector<std::string>& names() const { return names_; }
  const std::vector<double>& lo() const { return lo_; }
  const std::vector<double>& hi() const { return hi_; }
  const std::vector<double>& entry_lo() const { return entry_lo_; }
  const std::vector<double>& entry_hi() const { return entry_hi_; }
  double threshold() const { return threshold_; }
  double margin() const { return margin_; }
  int n_states() const { return n_states_; }
  int n_entries() const { return n_entries_; }

  /// SUPPORT.json content; FromJson validates shapes and throws appl::Error naming the key.
  nlohmann::json ToJson() const;
  static Support FromJson(const nlohmann::json& j);

 private:
  double Distance(const double* phi) const;

  std::vector<std::string> names_;
  std::vector<double> lo_, hi_, entry_lo_, entry_hi_;
  std::vector<double> mean_, scale_;
  std::vector<int> active_;       ///< non-constant components used by the distance
  Eigen::MatrixXd precision_;     ///< inverse shrunk covariance over active_
  double margin_ = 0.1, shrinkage_ = 0.1, threshold_ = 0;
  int n_states_ = 0, n_entries_ = 0;
};

/// Component names of a program's input vector: "name" for 1-D inputs, "name[k]" else.
std::vector<std::string> ComponentNames(const Program& program);

}  // namespace appl::prior
