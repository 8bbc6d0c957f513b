// Minimal leveled logging to stderr. Thread-safe (one line is written at once).
//   MAGIST3R_LOG(INFO) << "loaded " << n << " frames";
// The level is taken from the environment variable MAGIST3R_LOG_LEVEL
// (debug|info|warning|error, default info) when the first message is logged.
#pragma once

#include <sstream>

namespace magist3r {

enum class LogLevel { kDebug = 0, kInfo = 1, kWarning = 2, kError = 3 };

// True when messages of `level` are printed.
bool LogEnabled(LogLevel level);

class LogMessage {
 public:
  LogMessage(LogLevel level, const char* file, int line);
  ~LogMessage();
  LogMessage(const LogMessage&) = delete;
  LogMessage& operator=(const LogMessage&) = delete;
  std::ostream& stream() { return stream_; }

 private:
  LogLevel level_;
  std::ostringstream stream_;
};

}  // namespace magist3r

#define MAGIST3R_LOG_LEVEL_DEBUG ::magist3r::LogLevel::kDebug
#define MAGIST3R_LOG_LEVEL_INFO ::magist3r::LogLevel::kInfo
#define MAGIST3R_LOG_LEVEL_WARNING ::magist3r::LogLevel::kWarning
#define MAGIST3R_LOG_LEVEL_ERROR ::magist3r::LogLevel::kError

#define MAGIST3R_LOG(severity)                                      \
  if (!::magist3r::LogEnabled(MAGIST3R_LOG_LEVEL_##severity)) {     \
  } else                                                            \
    ::magist3r::LogMessage(MAGIST3R_LOG_LEVEL_##severity, __FILE__, __LINE__).stream()
