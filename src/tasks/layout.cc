#include "appl/tasks/layout.h"

#include <cctype>
#include <map>

#include "appl/core/error.h"
#include "appl/core/rng.h"
#include "appl/core/strings.h"

namespace appl::tasks {

std::string_view CellName(Cell cell) {
  switch (cell) {
    case Cell::kLL: return "LL";
    case Cell::kHH: return "HH";
    case Cell::kLH: return "LH";
    case Cell::kHL: return "HL";
    case Cell::kELL: return "ELL";
    case Cell::kELH: return "ELH";
    case Cell::kEHL: return "EHL";
    case Cell::kEHH: return "EHH";
  }
  return "?";
}

Cell ParseCell(std::string_view name) {
  std::string upper(name);
  for (char& c : upper) c = static_cast<char>(std::toupper(static_cast<unsigned char>(c)));
  for (Cell c : kAllCells)
    if (CellName(c) == upper) return c;
  throw Error(internal::Concat("cell '", name,
                               "' is unknown (known: LL, HH, LH, HL, ELL, ELH, EHL, EHH)"));
}

Group GroupOf(Cell cell) {
  switch (cell) {
    case Cell::kLL:
    case Cell::kHH: return Group::kIid;
    case Cell::kLH:
    case Cell::kHL: return Group::kC;
    default: return Group::kE;
  }
}

std::string_view GroupName(Group group) {
  switch (group) {
    case Group::kIid: return "iid";
    case Group::kC: return "c";
    case Group::kE: return "e";
  }
  return "?";
}

const Interval& CellInterval(const FactorSpec& spec, Cell cell, int factor_index) {
  APPL_DEMAND(factor_index == 0 || factor_index == 1);
  // The letters after an optional 'E' name the interval of factor 0 and factor 1.
  const std::string_view name = CellName(cell);
  const bool ext = name.size() == 3;
  const char letter = name[name.size() - 2 + factor_index];
  if (ext) return letter == 'L' ? spec.ext_low : spec.ext_high;
  return letter == 'L' ? spec.low : spec.high;
}

void CheckSplitName(std::string_view split) {
  for (auto s : kSplitNames)
    if (s == split) return;
  throw Error(internal::Concat("split '", split, "' is unknown (known: demo, dev, test, fresh)"));
}

std::string Layout::Id() const {
  char buf[96];
  std::snprintf(buf, sizeof(buf), "%s/%s/%02d", split.c_str(), std::string(CellName(cell)).c_str(),
                index);
  return buf;
}

nlohmann::json Layout::ToJson() const {
  return {{"task", task},   {"split", split},
          {"cell", std::string(CellName(cell))},
          {"index", index}, {"seed", seed},
          {"factors", {factors[0], factors[1]}}};
}

Layout Layout::FromJson(const nlohmann::json& j) {
  APPL_CHECK(j.is_object(), "layout: expected a JSON object, got ", j.type_name());
  for (const char* key : {"task", "cell", "factors"}) {
    APPL_CHECK(j.contains(key), "layout: missing field '", key, "'");
  }
  Layout l;
  APPL_CHECK(j["task"].is_string(), "layout.task: expected a string");
  l.task = j["task"].get<std::string>();
  l.split = j.value("split", std::string("custom"));
  APPL_CHECK(j["cell"].is_string(), "layout.cell: expected a string");
  l.cell = ParseCell(j["cell"].get<std::string>());
  l.index = j.value("index", 0);
  l.seed = j.value("seed", uint64_t{0});
  const auto& f = j["factors"];
  APPL_CHECK(f.is_array() && f.size() == 2 && f[0].is_number() && f[1].is_number(),
             "layout.factors: expected an array of two numbers, got ", f.dump());
  l.factors = {f[0].get<double>(), f[1].get<double>()};
  return l;
}

void ValidateLayout(const std::array<FactorSpec, 2>& factors, const Layout& layout) {
  for (int i = 0; i < 2; ++i) {
    const Interval& iv = CellInterval(factors[i], layout.cell, i);
    APPL_CHECK(iv.Contains(layout.factors[i]), "layout '", layout.Id(), "' of task '",
               layout.task, "': factor ", factors[i].name, " = ",
               FormatDouble(layout.factors[i]), " ", factors[i].unit,
               " is outside cell ", CellName(layout.cell), "'s interval [",
               FormatDouble(iv.lo), ", ", FormatDouble(iv.hi), "]");
  }
}

Layout SampleLayout(std::string_view task, const std::array<FactorSpec, 2>& factors,
                    std::string_view split, Cell cell, int index, uint64_t seed) {
  Layout l;
  l.task = std::string(task);
  l.split = std::string(split);
  l.cell = cell;
  l.index = index;
  l.seed = seed;
  Rng rng(seed);
  for (int i = 0; i < 2; ++i) {
    const Interval& iv = CellInterval(factors[i], cell, i);
    l.factors[i] = rng.Uniform(iv.lo, iv.hi);
  }
  return l;
}

std::vector<Layout> FirstPerCell(std::vector<Layout> layouts, int per_cell) {
  if (per_cell <= 0) return layouts;
  std::map<Cell, int> taken;
  std::vector<Layout> out;
  for (auto& l : layouts)
    if (taken[l.cell]++ < per_cell) out.push_back(std::move(l));
  return out;
}

int CellCount(std::string_view split, Cell cell) {
  CheckSplitName(split);
  const Group g = GroupOf(cell);
  if (split == "demo") return cell == Cell::kLL || cell == Cell::kHH ? 10 : 0;
  // dev: 5 per IID cell, 10 per C cell, 5 per E cell; test doubles dev.
  const int dev = g == Group::kIid ? 5 : g == Group::kC ? 10 : 5;
  if (split == "dev") return dev;
  if (split == "test") return 2 * dev;
  // fresh: 200 states per group, split evenly over the group's cells.
  return g == Group::kE ? 50 : 100;
}

std::vector<Layout> SplitLayouts(std::string_view task, const std::array<FactorSpec, 2>& factors,
                                 std::string_view split) {
  CheckSplitName(split);
  std::vector<Layout> out;
  const std::string tag = std::string(task) + "/" + std::string(split);
  if (split == "demo") {
    // Alternating LL, HH: the first N layouts form D_N, so D2 ⊂ D5 ⊂ D10 ⊂ D20 with
    // 1/1, 3/2, 5/5 and 10/10 LL/HH episodes.
    for (int i = 0; i < 20; ++i) {
      const Cell cell = i % 2 == 0 ? Cell::kLL : Cell::kHH;
      out.push_back(SampleLayout(task, factors, split, cell, i, DeriveSeed(tag, i)));
    }
    return out;
  }
  int index = 0;
  for (Cell cell : kAllCells) {
    const int n = CellCount(split, cell);
    for (int j = 0; j < n; ++j) {
      Layout l = SampleLayout(task, factors, split, cell, index++,
                              DeriveSeed(tag, static_cast<uint64_t>(cell), j));
      out.push_back(l);
    }
  }
  return out;
}

}  // namespace appl::tasks
