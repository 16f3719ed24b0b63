// Small string helpers shared by every module: exact number formatting, parsing with
// clear errors, joining.
#pragma once

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

namespace appl {

/// Shortest decimal text that parses back to exactly `x` (std::to_chars); "nan"/"inf"
/// for non-finite values.  Deterministic, so generated MJCF is byte-identical per layout.
std::string FormatDouble(double x);

/// Fixed-point text with `digits` decimals (for human-facing tables).
std::string FormatFixed(double x, int digits);

/// Parses a whole string as a double / integer; throws appl::Error naming `what`.
double ParseDouble(std::string_view text, std::string_view what);
int64_t ParseInt(std::string_view text, std::string_view what);

/// Splits on `sep` (empty fields kept).
std::vector<std::string> Split(std::string_view text, char sep);

/// Joins items with `sep`.
std::string Join(const std::vector<std::string>& items, std::string_view sep);

}  // namespace appl
