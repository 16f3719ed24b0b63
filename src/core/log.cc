#include "appl/core/log.h"

#include <unistd.h>

#include <atomic>
#include <cstdio>
#include <mutex>

namespace appl {
namespace {
std::atomic<int> g_level{static_cast<int>(LogLevel::kInfo)};
std::mutex g_mutex;
const char* Prefix(LogLevel level) {
  switch (level) {
    case LogLevel::kDebug: return "debug: ";
    case LogLevel::kInfo: return "";
    case LogLevel::kWarn: return "warning: ";
    case LogLevel::kError: return "error: ";
    default: return "";
  }
}
}  // namespace

void SetLogLevel(LogLevel level) { g_level = static_cast<int>(level); }
LogLevel GetLogLevel() { return static_cast<LogLevel>(g_level.load()); }

void LogMessage(LogLevel level, const std::string& message) {
  if (static_cast<int>(level) < g_level.load()) return;
  std::lock_guard<std::mutex> lock(g_mutex);
  std::fprintf(stderr, "%s%s\n", Prefix(level), message.c_str());
  std::fflush(stderr);
}

ProgressBar::ProgressBar(std::string label, int64_t total)
    : label_(std::move(label)),
      total_(total < 1 ? 1 : total),
      tty_(::isatty(STDERR_FILENO) == 1),
      start_(std::chrono::steady_clock::now()),
      last_draw_(start_) {}

ProgressBar::~ProgressBar() { Finish(); }

void ProgressBar::Tick(int64_t n) {
  std::lock_guard<std::mutex> lock(g_mutex);
  done_ += n;
  const auto now = std::chrono::steady_clock::now();
  if (tty_) {
    if (now - last_draw_ > std::chrono::milliseconds(100) || done_ >= total_) {
      last_draw_ = now;
      Draw(false);
    }
  } else {
    // Logs and CI output: a line per 10% of progress, at most one every 5 seconds.
    const int decile = static_cast<int>(10 * done_ / total_);
    if (decile != last_decile_ && decile < 10 && now - last_draw_ > std::chrono::seconds(5)) {
      last_decile_ = decile;
      last_draw_ = now;
      Draw(false);
    }
  }
}

void ProgressBar::SetStatus(std::string status) {
  std::lock_guard<std::mutex> lock(g_mutex);
  status_ = std::move(status);
}

void ProgressBar::Finish() {
  std::lock_guard<std::mutex> lock(g_mutex);
  if (finished_) return;
  finished_ = true;
  Draw(true);
}

void ProgressBar::Draw(bool final_line) {
  if (GetLogLevel() > LogLevel::kInfo) return;
  const double secs =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
  const double rate = secs > 0 ? done_ / secs : 0.0;
  const double eta = rate > 0 ? (total_ - done_) / rate : 0.0;
  constexpr int kWidth = 24;
  const int filled = static_cast<int>(kWidth * std::min<int64_t>(done_, total_) / total_);
  std::string bar(filled, '#');
  bar += std::string(kWidth - filled, '-');
  char line[512];
  if (final_line) {
    std::snprintf(line, sizeof(line), "%s [%s] %lld/%lld  %.1fs  %s", label_.c_str(),
                  bar.c_str(), static_cast<long long>(done_), static_cast<long long>(total_),
                  secs, status_.c_str());
  } else {
    std::snprintf(line, sizeof(line), "%s [%s] %lld/%lld  %.1f/s  eta %.0fs  %s",
                  label_.c_str(), bar.c_str(), static_cast<long long>(done_),
                  static_cast<long long>(total_), rate, eta, status_.c_str());
  }
  if (tty_) {
    std::fprintf(stderr, "\r\033[K%s%s", line, final_line ? "\n" : "");
  } else {
    std::fprintf(stderr, "%s\n", line);
  }
  std::fflush(stderr);
}

}  // namespace appl
