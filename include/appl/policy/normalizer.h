// Per-dimension affine normalization of observations and actions, fit only on the data a
// policy is trained on and saved with the policy.  x_norm = scale * x + offset.
//
// Every mode takes a floor `min_range` on the spread it divides by, so no dimension's scale
// exceeds 2 / min_range.  Without it, a dimension that barely moves in the demonstrations
// (the quaternion of an object that only jitters in contact: ranges of 3e-4 to 6e-3) gets a
// scale in the thousands; the network sees the jitter as a feature, and at test time the
// tilt of an imperfect grasp throws its input to hundreds or thousands (Exp. 1's assembly:
// the plain policy saw normalized inputs above 1000 from the moment it grasped the wrench).
//   limits    — maps [min, max] to [-1, 1] (centre to 0); a dimension whose range is below
//               min_range is scaled as if its range were min_range, so it stays inside
//               [-range/min_range, range/min_range] and a constant lands at 0.
//   symmetric — a dimension whose range contains 0 maps [-m, m] to [-1, 1] with
//               m = max(max |x|, min_range / 2) and no offset, so 0 normalizes to 0; any
//               other dimension as limits.  For action coordinates: with limits, a
//               coordinate that is often 0 ("do not move along this axis") but never
//               negative sits on the edge of the sampler's clip interval [-1, 1], so every
//               sampling error is rectified into motion in one direction.
//   gaussian  — maps to zero mean and unit standard deviation, the deviation floored at
//               min_range / 2 (the scale a dimension at the floor gets under limits).
#pragma once

#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace appl::policy {

class Normalizer {
 public:
  /// The smallest floor a fit accepts (and the one action coordinates and auxiliary targets
  /// use): below it the float scale loses meaning.
  static constexpr double kRangeEps = 1e-4;

  Normalizer() = default;
  /// Fits on `rows` samples of dimension `dim` (row-major `data`).  Throws appl::Error for
  /// an unknown mode, a floor below kRangeEps or not finite, no samples, or a non-finite
  /// value (naming its row and column).
  static Normalizer Fit(const std::string& mode, const std::vector<float>& data, int dim,
                        double min_range = kRangeEps);

  /// Makes column c pass through unchanged (scale 1, offset 0), e.g. a probability target.
  void SetIdentity(int c);

  int dim() const { return static_cast<int>(scale_.size()); }
  const std::string& mode() const { return mode_; }
  /// The floor the fit used (0 for a normalizer read from a file that does not record it).
  double min_range() const { return min_range_; }
  const std::vector<float>& scale() const { return scale_; }
  const std::vector<float>& offset() const { return offset_; }

  /// In place, over `n` consecutive vectors of dim().
  void Normalize(float* x, size_t n) const;
  void Unnormalize(float* x, size_t n) const;

  /// {"mode", "min_range", "scale", "offset"}; FromJson also reads files without min_range.
  nlohmann::json ToJson() const;
  static Normalizer FromJson(const nlohmann::json& j, const std::string& what);

 private:
  std::string mode_;
  double min_range_ = 0;
  std::vector<float> scale_, offset_;
};

}  // namespace appl::policy
