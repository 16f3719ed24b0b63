#include "appl/policy/normalizer.h"

#include <algorithm>
#include <cmath>

#include "appl/core/error.h"

namespace appl::policy {

Normalizer Normalizer::Fit(const std::string& mode, const std::vector<float>& data, int dim,
                           double min_range) {
  APPL_CHECK(mode == "limits" || mode == "symmetric" || mode == "gaussian", "normalizer mode '", mode,
             "': expected 'limits', 'symmetric' or 'gaussian'");
  APPL_CHECK(std::isfinite(min_range) && min_range >= kRangeEps, "normalizer min_range = ", min_range,
             ": must be finite and >= ", kRangeEps);
  APPL_CHECK(dim > 0 && !data.empty() && data.size() % dim == 0,
             "normalizer: need at least one sample of dimension ", dim, ", got ", data.size(),
             " values");
  const size_t rows = data.size() / dim;
  Normalizer n;
  n.mode_ = mode;
  n.min_range_ = min_range;
  n.scale_.resize(dim);
  n.offset_.resize(dim);
  for (int c = 0; c < dim; ++c) {
    double lo = INFINITY, hi = -INFINITY, sum = 0, sq = 0;
    for (size_t r = 0; r < rows; ++r) {
      const double v = data[r * dim + c];
      APPL_CHECK(std::isfinite(v), "normalizer: sample ", r, ", dimension ", c,
                 " is not finite (", v, ")");
      lo = std::min(lo, v);
      hi = std::max(hi, v);
      sum += v;
      sq += v * v;
    }
    double scale, centre;
    if (mode == "symmetric" && lo <= 0 && hi >= 0) {
      // [-m, m] to [-1, 1]: zero stays zero, inside the sampler's clip interval.
      scale = 1.0 / std::max({-lo, hi, min_range / 2});
      centre = 0;
    } else if (mode == "limits" || mode == "symmetric") {
      scale = 2.0 / std::max(hi - lo, min_range);
      centre = 0.5 * (lo + hi);
    } else {
      const double mean = sum / rows;
      scale = 1.0 / std::max(std::sqrt(std::max(0.0, sq / rows - mean * mean)), min_range / 2);
      centre = mean;
    }
    n.scale_[c] = static_cast<float>(scale);
    n.offset_[c] = static_cast<float>(-scale * centre);
  }
  return n;
}

void Normalizer::SetIdentity(int c) {
  APPL_DEMAND(c >= 0 && c < dim(), "normalizer column ", c);
  scale_[c] = 1.0f;
  offset_[c] = 0.0f;
}

void Normalizer::Normalize(float* x, size_t n) const {
  const size_t d = scale_.size();
  for (size_t i = 0; i < n; ++i)
    for (size_t c = 0; c < d; ++c) x[i * d + c] = x[i * d + c] * scale_[c] + offset_[c];
}

void Normalizer::Unnormalize(float* x, size_t n) const {
  const size_t d = scale_.size();
  for (size_t i = 0; i < n; ++i)
    for (size_t c = 0; c < d; ++c) x[i * d + c] = (x[i * d + c] - offset_[c]) / scale_[c];
}

nlohmann::json Normalizer::ToJson() const {
  return {{"mode", mode_}, {"min_range", min_range_}, {"scale", scale_}, {"offset", offset_}};
}

Normalizer Normalizer::FromJson(const nlohmann::json& j, const std::string& what) {
  APPL_CHECK(j.is_object() && j.contains("mode") && j.contains("scale") && j.contains("offset"),
             what, ": expected an object with mode, scale and offset");
  Normalizer n;
  try {
    n.mode_ = j.at("mode").get<std::string>();
    n.scale_ = j.at("scale").get<std::vector<float>>();
    n.offset_ = j.at("offset").get<std::vector<float>>();
    if (j.contains("min_range")) n.min_range_ = j.at("min_range").get<double>();
  } catch (const nlohmann::json::exception& e) {
    throw Error(what + ": " + e.what());
  }
  APPL_CHECK(n.scale_.size() == n.offset_.size() && !n.scale_.empty(), what,
             ": scale and offset must be non-empty and of equal length (", n.scale_.size(), " vs ",
             n.offset_.size(), ")");
  for (float s : n.scale_) APPL_CHECK(std::isfinite(s) && s != 0.0f, what, ": scale ", s, " is invalid");
  return n;
}

}  // namespace appl::policy
