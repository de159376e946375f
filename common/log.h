// The log of gtgen-coordinator and gtgen-worker (issue 20), over spdlog: one
// line per event on stderr with a timestamp, a level and the program,
//
//   2026-12-18 10:39:23.123 info  gtgen-coordinator: job 3 submitted (f4, 21 tasks)
//
// written as a stream:
//
//   GTGEN_LOG(info) << "job " << id << " submitted";
//   GTGEN_LOG(warn) << "lease of task " << t << " expired";
//   GTGEN_LOG(err) << "reduction failed";   // spdlog::level::err
//
// Levels: trace, debug, info (the default), warn, error, off (--log-level).
// Thread-safe (spdlog's multi-threaded stderr sink); before Init, lines carry
// the program name "gtgen" (the libraries in tests).
#ifndef GTGEN_COMMON_LOG_H_
#define GTGEN_COMMON_LOG_H_

#include <sstream>
#include <string>

#include <spdlog/spdlog.h>

#include "absl/status/status.h"

namespace gtgen::logging {

// Names the program in every line and sets the level; INVALID_ARGUMENT for a
// level other than trace, debug, info, warn, error, off.
absl::Status Init(const std::string& program, const std::string& level);
// The logger (stderr).
spdlog::logger& Logger();

// One log line, written when it goes out of scope (a trailing newline dropped).
class Line {
 public:
  explicit Line(spdlog::level::level_enum level) : level_(level) {}
  Line(const Line&) = delete;
  Line& operator=(const Line&) = delete;
  ~Line();
  template <typename T>
  Line& operator<<(const T& value) {
    if (Logger().should_log(level_)) text_ << value;
    return *this;
  }

 private:
  spdlog::level::level_enum level_;
  std::ostringstream text_;
};

}  // namespace gtgen::logging

#define GTGEN_LOG(severity) ::gtgen::logging::Line(::spdlog::level::severity)

#endif  // GTGEN_COMMON_LOG_H_
