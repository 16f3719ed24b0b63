// Per-dimension affine normalization of observations and actions, fit only on the data a
// policy is trained on and saved with the policy.  x_norm = scale * x + offset.
//   limits   — maps [min, max] to [-1, 1]; a dimension whose range is below 1e-4 gets
//              scale 1 and the offset that puts its value at 0.
//   gaussian — maps to zero mean and unit standard deviation; a dimension whose standard
//              deviation is below 1e-4 gets scale 1 and offset -mean.
#pragma once

#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace appl::policy {

class Normalizer {
 public:
  static constexpr double kRangeEps = 1e-4;

  Normalizer() = default;
  /// Fits on `rows` samples of dimension `dim` (row-major `data`).  Throws appl::Error for
  /// an unknown mode, no samples, or a non-finite value (naming its row and column).
  static Normalizer Fit(const std::string& mode, const std::vector<float>& data, int dim);

  /// Makes column c pass through unchanged (scale 1, offset 0), e.g. a probability target.
  void SetIdentity(int c);

  int dim() const { return static_cast<int>(scale_.size()); }
  const std::string& mode() const { return mode_; }
  const std::vector<float>& scale() const { return scale_; }
  const std::vector<float>& offset() const { return offset_; }

  /// In place, over `n` consecutive vectors of dim().
  void Normalize(float* x, size_t n) const;
  void Unnormalize(float* x, size_t n) const;

  nlohmann::json ToJson() const;
  static Normalizer FromJson(const nlohmann::json& j, const std::string& what);

 private:
  std::string mode_;
  std::vector<float> scale_, offset_;
};

}  // namespace appl::policy
