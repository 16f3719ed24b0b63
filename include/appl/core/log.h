// Logging and progress reporting to stderr (stdout is reserved for results).
#pragma once

#include <chrono>
#include <cstdint>
#include <string>

#include "appl/core/error.h"

namespace appl {

enum class LogLevel { kDebug = 0, kInfo = 1, kWarn = 2, kError = 3, kQuiet = 4 };

/// Messages below this level are dropped (default kInfo).
void SetLogLevel(LogLevel level);
LogLevel GetLogLevel();

void LogMessage(LogLevel level, const std::string& message);

template <typename... Args>
void LogInfo(Args&&... args) {
  if (GetLogLevel() <= LogLevel::kInfo)
    LogMessage(LogLevel::kInfo, internal::Concat(std::forward<Args>(args)...));
}
template <typename... Args>
void LogWarn(Args&&... args) {
  if (GetLogLevel() <= LogLevel::kWarn)
    LogMessage(LogLevel::kWarn, internal::Concat(std::forward<Args>(args)...));
}
template <typename... Args>
void LogDebug(Args&&... args) {
  if (GetLogLevel() <= LogLevel::kDebug)
    LogMessage(LogLevel::kDebug, internal::Concat(std::forward<Args>(args)...));
}

/// A progress bar on stderr for long loops.  On a terminal it redraws one line
/// ("label [#####-----] 12/20  3.4/s  eta 5s"); otherwise (logs, CI) it prints at most one
/// line per 10% of progress and per 5 seconds, and always a final line.
/// Silent when the log level is above kInfo.  Thread-safe Tick().
class ProgressBar {
 public:
  ProgressBar(std::string label, int64_t total);
  ~ProgressBar();
  ProgressBar(const ProgressBar&) = delete;
  ProgressBar& operator=(const ProgressBar&) = delete;

  void Tick(int64_t n = 1);
  /// Appends a short status (e.g. "ok 12 fail 0") to the line.
  void SetStatus(std::string status);
  void Finish();

 private:
  void Draw(bool final_line);

  std::string label_;
  std::string status_;
  int64_t total_;
  int64_t done_ = 0;
  int last_decile_ = -1;
  bool tty_;
  bool finished_ = false;
  std::chrono::steady_clock::time_point start_;
  std::chrono::steady_clock::time_point last_draw_;
};

}  // namespace appl
