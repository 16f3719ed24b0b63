#include "appl/policy/fit.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "appl/core/error.h"
#include "appl/core/log.h"
#include "appl/core/rng.h"
#include "appl/core/strings.h"

namespace appl::policy {

namespace {
double Quantile(std::vector<double> v, double q) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  const size_t i = std::min(v.size() - 1, static_cast<size_t>(std::floor(q * (v.size() - 1) + 0.5)));
  return v[i];
}
}  // namespace

FitReport OpenLoopFit(const Policy& policy, const TrainingSet& set, const FitOptions& options,
                      ProgressBar* progress) {
  const Manifest& m = policy.manifest();
  APPL_CHECK(set.schema == m.schema, "open-loop fit: the data's observation schema '", set.schema.name(),
             "' is not the policy's ('", m.schema.name(), "')");
  APPL_CHECK(set.action_schema == m.action_schema, "open-loop fit: the data's action layout '",
             set.action_schema.name(), "' is not the policy's ('", m.action_schema.name(), "')");
  APPL_CHECK(options.every >= 1, "open-loop fit: every = ", options.every, "; must be >= 1");
  const int d = set.obs_dim, a = set.action_dim, ta = policy.n_action_steps();
  const auto& fields = set.action_schema.fields();
  std::vector<std::vector<double>> errors(fields.size());
  FitReport report;
  for (size_t e = 0; e < set.episodes.size(); ++e) {
    const Episode& ep = set.episodes[e];
    const std::vector<double> obs(ep.obs.begin(), ep.obs.end());
    const prior::ArgBinding args = policy.program().Bind(policy.program().TrainingArgs(ep.roles));
    std::vector<int> rows;
    for (int t = ep.context; t < ep.length; t += options.every) rows.push_back(t);
    std::vector<prior::Timeline> tls;
    std::vector<Rng> rngs;
    rngs.reserve(rows.size());
    for (int t : rows) {
      tls.push_back({obs.data(), t + 1, d, nullptr, &args});
      rngs.emplace_back(options.seed * 1000003ULL + e * 7919ULL + static_cast<uint64_t>(t));
    }
    std::vector<Rng*> rng_ptrs;
    for (auto& r : rngs) rng_ptrs.push_back(&r);
    const std::vector<double> chunks = policy.PredictChunk(tls, rng_ptrs);
    std::vector<double> third_sum(3, 0.0), third_n(3, 0.0);
    std::vector<double> act(static_cast<size_t>(a));
    std::vector<std::pair<int, double>> by_row;
    for (size_t i = 0; i < rows.size(); ++i) {
      const int t = rows[i];
      for (int k = 0; k < ta && t + k < ep.length; ++k) {
        const prior::Timeline tl{obs.data(), t + k + 1, d, nullptr, &args};
        policy.Decode(tl, t, t + k, &chunks[(i * ta + k) * a], act.data());
        int offset = 0;
        for (size_t f = 0; f < fields.size(); ++f) {
          double sq = 0;
          for (int j = 0; j < fields[f].dim; ++j) {
            const double diff = act[offset + j] - ep.actions[static_cast<size_t>(t + k) * a + offset + j];
            sq += diff * diff;
          }
          errors[f].push_back(std::sqrt(sq));
          if (f == 0 && k == 0) by_row.emplace_back(t, std::sqrt(sq));
          if (f == 0) {
            const int third = std::min(2, 3 * (t + k - ep.context) / std::max(1, ep.length - ep.context));
            third_sum[third] += std::sqrt(sq);
            third_n[third] += 1;
          }
          offset += fields[f].dim;
        }
      }
    }
    std::vector<double> by_third(3);
    for (int k = 0; k < 3; ++k) by_third[k] = third_n[k] > 0 ? third_sum[k] / third_n[k] : 0.0;
    report.first_field_by_third.push_back(by_third);
    report.first_field_by_row.push_back(std::move(by_row));
    report.chunks += static_cast<int>(rows.size());
    if (progress) progress->Tick();
  }
  for (size_t f = 0; f < fields.size(); ++f) {
    FieldFit ff;
    ff.name = fields[f].name;
    ff.unit = fields[f].unit;
    ff.samples = static_cast<int64_t>(errors[f].size());
    double sum = 0;
    for (double x : errors[f]) sum += x;
    ff.mean = errors[f].empty() ? 0 : sum / errors[f].size();
    ff.p95 = Quantile(errors[f], 0.95);
    ff.max = errors[f].empty() ? 0 : *std::max_element(errors[f].begin(), errors[f].end());
    report.fields.push_back(ff);
  }
  return report;
}

nlohmann::json FitReport::ToJson() const {
  nlohmann::json j = {{"chunks", chunks}, {"fields", nlohmann::json::array()},
                      {"first_field_by_third", first_field_by_third},
                      {"first_field_by_row", first_field_by_row}};
  for (const auto& f : fields)
    j["fields"].push_back(
        {{"name", f.name}, {"unit", f.unit}, {"mean", f.mean}, {"p95", f.p95}, {"max", f.max}, {"samples", f.samples}});
  return j;
}

std::string FitReport::Table() const {
  std::string out = "field            unit   mean       p95        max        samples\n";
  char line[160];
  for (const auto& f : fields) {
    std::snprintf(line, sizeof line, "%-16s %-6s %-10.5f %-10.5f %-10.5f %lld\n", f.name.c_str(), f.unit.c_str(),
                  f.mean, f.p95, f.max, static_cast<long long>(f.samples));
    out += line;
  }
  if (!fields.empty()) {
    out += "mean " + fields.front().name + " error per third of each episode's supervised rows:\n";
    for (size_t e = 0; e < first_field_by_third.size(); ++e) {
      std::snprintf(line, sizeof line, "  episode %-3zu %.5f  %.5f  %.5f\n", e, first_field_by_third[e][0],
                    first_field_by_third[e][1], first_field_by_third[e][2]);
      out += line;
    }
  }
  return out;
}

}  // namespace appl::policy
