// The embedded designer's private parts shared by its sources (designer.cc: the session's
// tools, programs and design records; designer_analysis.cc: the analysis of D_N).
#pragma once

#include <array>
#include <cstdio>
#include <map>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "appl/agent/designer.h"

namespace appl::agent {

using Vec3 = std::array<double, 3>;

// Fixed-precision text for numbers in expressions and design texts (deterministic).
inline std::string Num(double v, int digits = 3) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*f", digits, v);
  return buf;
}

// "handle_pos" -> "handle"
inline std::string Base(const std::string& field) {
  const std::string suffix = "_pos";
  return field.size() > suffix.size() && field.compare(field.size() - suffix.size(), suffix.size(), suffix) == 0
             ? field.substr(0, field.size() - suffix.size())
             : field;
}

struct FieldInfo {
  std::string name, kind, frame;
  int dim = 0;
};

struct DemoRows {
  std::string id;
  int steps = 0;
  std::map<std::string, std::vector<std::vector<double>>> obs;  // field -> rows
  std::vector<std::vector<double>> actions;

  Vec3 P(const std::string& field, int t) const {
    const auto& r = obs.at(field).at(static_cast<size_t>(t));
    return {r[0], r[1], r[2]};
  }
};

// What the designer has learned from the tools, kept between its phases.
struct DesignerMemory {
  nlohmann::json bundle;
  std::vector<FieldInfo> fields;
  std::vector<DemoRows> demos;
  std::vector<std::string> evidence;  // demo references already read
  DemoAnalysis a;
};

/// Fills memory.a from the bundle and the demonstrations read (designer_analysis.cc).
void Analyse(DesignerMemory& memory);

}  // namespace appl::agent
