// Layout factors, cells and evaluation splits of the single-skill suite.
//
// Each task varies two spatial factors.  Every factor has a low (L) and a high (H)
// demonstrated interval and two extrapolation intervals (E-L below, E-H above).  A cell
// names the interval of each factor:
//   LL, HH           demonstrated combinations (demonstrations and IID states)
//   LH, HL           recombined combinations (C)
//   ELL, ELH, EHL, EHH   both factors extrapolated (E)
// Splits are fixed, seeded lists of layouts: `demo` (20, alternating LL/HH, nested
// D2 ⊂ D5 ⊂ D10 ⊂ D20), `dev` (50), `test` (100) and `fresh` (600, for checking experts).
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include <nlohmann/json.hpp>

namespace appl::tasks {

/// A closed interval [lo, hi].
struct Interval {
  double lo = 0;
  double hi = 0;
  bool Contains(double x) const { return x >= lo && x <= hi; }
};

/// One layout factor of a task.
struct FactorSpec {
  std::string name;     ///< e.g. "object_x"
  std::string unit;     ///< "m" or "deg"
  std::string meaning;  ///< one sentence
  Interval low, high, ext_low, ext_high;
};

enum class Cell { kLL, kHH, kLH, kHL, kELL, kELH, kEHL, kEHH };
/// The three evaluation groups a cell belongs to.
enum class Group { kIid, kC, kE };

inline constexpr std::array<Cell, 8> kAllCells = {Cell::kLL,  Cell::kHH,  Cell::kLH,
                                                  Cell::kHL,  Cell::kELL, Cell::kELH,
                                                  Cell::kEHL, Cell::kEHH};

std::string_view CellName(Cell cell);
/// Parses "LL", "HH", ..., "EHH" (case-insensitive); throws appl::Error listing the cells.
Cell ParseCell(std::string_view name);
Group GroupOf(Cell cell);
std::string_view GroupName(Group group);  ///< "iid", "c", "e"
/// Interval of factor `spec` in cell `cell` (factor index 0 or 1).
const Interval& CellInterval(const FactorSpec& spec, Cell cell, int factor_index);

/// The named splits.
inline constexpr std::array<std::string_view, 4> kSplitNames = {"demo", "dev", "test", "fresh"};
/// Throws appl::Error naming the value and the known splits.
void CheckSplitName(std::string_view split);

/// One sampled initial layout of a task.
struct Layout {
  std::string task;               ///< task name
  std::string split;              ///< "demo", "dev", "test", "fresh" or "custom"
  Cell cell = Cell::kLL;
  int index = 0;                  ///< position within its split
  uint64_t seed = 0;              ///< seed the factors were drawn from (0 for custom)
  std::array<double, 2> factors{};  ///< factor values (metres or degrees, per FactorSpec)

  /// "dev/LH/07"-style identifier, unique within a task.
  std::string Id() const;
  nlohmann::json ToJson() const;
  static Layout FromJson(const nlohmann::json& j);
};

/// Throws appl::Error when a factor value lies outside its cell's interval, naming the
/// factor, the value, the cell and the interval.
void ValidateLayout(const std::array<FactorSpec, 2>& factors, const Layout& layout);

/// Draws the factor values of a layout uniformly from its cell's intervals.
Layout SampleLayout(std::string_view task, const std::array<FactorSpec, 2>& factors,
                    std::string_view split, Cell cell, int index, uint64_t seed);

/// All layouts of a split, in a fixed order (grouped by cell, except `demo`, which
/// alternates LL and HH).  Deterministic: fixed seeds derived from task, split, cell and
/// index.
std::vector<Layout> SplitLayouts(std::string_view task, const std::array<FactorSpec, 2>& factors,
                                 std::string_view split);

/// Number of layouts per cell in a split (e.g. dev: LL 5, HH 5, LH 10, HL 10, E* 5).
int CellCount(std::string_view split, Cell cell);

/// The first `per_cell` layouts of every cell, in the list's order (all of them when
/// per_cell <= 0): smaller evaluations for smoke runs and tests.
std::vector<Layout> FirstPerCell(std::vector<Layout> layouts, int per_cell);

}  // namespace appl::tasks
