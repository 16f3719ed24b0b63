#include "prior_harness.h"

#include <cmath>
#include <string>
#include <vector>

#include "appl/core/error.h"
#include "appl/prior/describe.h"
#include "appl/prior/expr.h"
#include "appl/prior/program.h"
#include "appl/prior/support.h"

namespace appl::fuzz {
namespace {

// A schema with every field kind (a drawer-like task), and the single-skill actions.
const ObservationSchema& Obs() {
  static const ObservationSchema s(
      "fuzz", {{"hand_pos", 3, FieldKind::kPoint, "world", "m", "hand"},
               {"gripper_aperture", 1, FieldKind::kScalar, "", "1", "aperture"},
               {"handle_pos", 3, FieldKind::kPoint, "world", "m", "handle"},
               {"handle_quat", 4, FieldKind::kQuat, "world", "1", "handle orientation"},
               {"prev_hand_pos", 3, FieldKind::kPoint, "world", "m", "hand, one step earlier"},
               {"goal_pos", 3, FieldKind::kPoint, "world", "m", "goal"},
               {"box_half_size", 3, FieldKind::kVector, "world", "m", "extent"},
               {"cabinet_yaw", 2, FieldKind::kYaw, "world", "1", "heading"},
               {"pair", 2, FieldKind::kScalar, "", "1", "two numbers"}});
  return s;
}

const ObservationSchema& Act() {
  static const ObservationSchema s("fuzz-action", {{"move", 3, FieldKind::kVector, "world", "0.01 m", "move"},
                                                   {"grip", 1, FieldKind::kScalar, "", "1", "grip"}});
  return s;
}

// Deterministic rows: smooth motion with a quaternion that stays a rotation.
prior::Trajectory Synthetic(int length) {
  prior::Trajectory t;
  t.length = length;
  const int D = Obs().dim();
  for (int r = 0; r < length; ++r) {
    std::vector<double> row(D, 0.0);
    for (int i = 0; i < D; ++i) row[i] = std::sin(0.37 * (i + 1) + 0.11 * r);
    const int q = Obs().OffsetOf("handle_quat");
    row[q] = std::cos(0.05 * r);
    row[q + 1] = 0;
    row[q + 2] = 0;
    row[q + 3] = std::sin(0.05 * r);
    t.obs.insert(t.obs.end(), row.begin(), row.end());
    for (int i = 0; i < Act().dim(); ++i) t.actions.push_back(std::cos(0.29 * (i + 1) + 0.07 * r));
  }
  return t;
}

void Exercise(const prior::Program& p) {
  const std::vector<prior::Trajectory> data = {Synthetic(7), Synthetic(4)};
  const int D = Obs().dim(), A = Act().dim();
  std::vector<double> phi(p.input_dim()), gate(p.input_dim()), z(A), back(A);
  for (const auto& tr : data) {
    const prior::Timeline tl = tr.timeline(D);
    for (int t = 0; t < tr.length; ++t) {
      p.Inputs(tl, t, phi.data(), gate.data());
      for (int s = 0; s < tr.length; s += 2) {
        p.Encode(tl, t, s, tr.actions.data() + static_cast<size_t>(s) * A, z.data());
        p.Decode(tl, t, s, z.data(), back.data());
      }
      for (size_t h = 0; h < p.aux().size(); ++h) {
        std::vector<double> y(p.aux()[h].dim);
        p.AuxTarget(tl, t, static_cast<int>(h), y.data());
      }
    }
  }
  prior::Program fitted = p;
  if (fitted.needs_fit()) fitted.FitGains(data);  // may throw Error (zero base)
  const prior::Support s = prior::Support::Fit(fitted, data);  // may throw Error (non-finite input)
  fitted.Inputs(data[0].timeline(D), 3, phi.data(), gate.data());
  s.Check(phi.data(), true);
  prior::Support::FromJson(s.ToJson());
  const auto inv = prior::MeasureInvariances(fitted, data);
  prior::DescribeMarkdown(fitted, s, inv, "fuzz");
}

}  // namespace

void RunPriorInput(const uint8_t* data, size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  size_t first = 0;
  while (first < text.size() && std::isspace(static_cast<unsigned char>(text[first]))) ++first;
  nlohmann::json program;
  if (first < text.size() && text[first] == '{') {
    program = nlohmann::json::parse(text, nullptr, /*allow_exceptions=*/false);
    if (program.is_discarded()) return;  // not JSON: the loader's syntax diagnostic
  } else {
    try {
      // The canonical text of a parsed expression parses to itself.
      const std::string canonical = prior::ToString(*prior::ParseExpr(text));
      APPL_DEMAND(prior::ToString(*prior::ParseExpr(canonical)) == canonical, "canonical text is not stable: ", canonical);
    } catch (const Error&) {
      return;
    }
    program = {{"id", "fuzz"}, {"task", "fuzz"}, {"summary", "one expression"},
               {"inputs", {{{"name", "x"}, {"expr", text}}}}};
    if (size > 0 && data[0] % 3 == 0) program["action"] = {{"move", {{"codec", "residual"}, {"base", text}, {"gain", 1}}}};
  }
  try {
    const prior::Program p = prior::Program::Compile(program, Obs(), Act(), "fuzz");
    Exercise(p);
  } catch (const Error&) {
    // A diagnostic: the expected outcome for bad input.
  }
}

}  // namespace appl::fuzz
