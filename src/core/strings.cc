#include "appl/core/strings.h"

#include <charconv>
#include <cmath>
#include <cstdio>

#include "appl/core/error.h"

namespace appl {

std::string FormatDouble(double x) {
  if (std::isnan(x)) return "nan";
  if (std::isinf(x)) return x > 0 ? "inf" : "-inf";
  if (x == 0) x = 0;  // no "-0"
  char buf[64];
  auto res = std::to_chars(buf, buf + sizeof(buf), x);
  APPL_DEMAND(res.ec == std::errc());
  return std::string(buf, res.ptr);
}

std::string FormatFixed(double x, int digits) {
  char buf[64];
  std::snprintf(buf, sizeof(buf), "%.*f", digits, x);
  return buf;
}

double ParseDouble(std::string_view text, std::string_view what) {
  double v = 0;
  const char* end = text.data() + text.size();
  auto res = std::from_chars(text.data(), end, v);
  APPL_CHECK(!text.empty() && res.ec == std::errc() && res.ptr == end, what,
             ": expected a number, got '", text, "'");
  return v;
}

int64_t ParseInt(std::string_view text, std::string_view what) {
  int64_t v = 0;
  const char* end = text.data() + text.size();
  auto res = std::from_chars(text.data(), end, v);
  APPL_CHECK(!text.empty() && res.ec == std::errc() && res.ptr == end, what,
             ": expected an integer, got '", text, "'");
  return v;
}

std::vector<std::string> Split(std::string_view text, char sep) {
  std::vector<std::string> out;
  size_t start = 0;
  while (true) {
    size_t pos = text.find(sep, start);
    out.emplace_back(text.substr(start, pos == std::string_view::npos ? std::string_view::npos
                                                                         : pos - start));
    if (pos == std::string_view::npos) break;
    start = pos + 1;
  }
  return out;
}

std::string Join(const std::vector<std::string>& items, std::string_view sep) {
  std::string out;
  for (size_t i = 0; i < items.size(); ++i) {
    if (i) out += sep;
    out += items[i];
  }
  return out;
}

}  // namespace appl
