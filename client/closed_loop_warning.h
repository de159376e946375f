// The warning of a large closed-loop range deficit (issue 20): a run of
// `gtgen simulate` or of `gtgen report` whose guided range falls short of the
// optimal range from the same start by more than
// core::kLargeRangeDeficitFraction of it, with what to do about it (a finer
// table). Said on stderr and, as fields, in the commands' --json output.
// Thread-safe: pure functions.
#ifndef GTGEN_CLIENT_CLOSED_LOOP_WARNING_H_
#define GTGEN_CLIENT_CLOSED_LOOP_WARNING_H_

#include <string>

#include <nlohmann/json.hpp>

#include "core/gain_table.h"

namespace gtgen::client {

struct RangeDeficitCheck {
  double deficit_fraction = 0.0;  // (optimal - guided) / optimal range (dimensionless)
  bool large = false;             // deficit_fraction > core::kLargeRangeDeficitFraction
  std::string advice;             // large: how to make this table finer; else ""
};

// The check of one run of `table`: range_deficit_ft = optimal - guided [ft],
// optimal_range_ft > 0 [ft].
RangeDeficitCheck CheckRangeDeficit(const core::GainTable& table, double range_deficit_ft,
                                    double optimal_range_ft);

// The --json fields: "range_deficit_large" (bool) and
// "range_deficit_threshold_fraction" (core::kLargeRangeDeficitFraction).
void AddRangeDeficitFields(const RangeDeficitCheck& check, nlohmann::json* out);

// One stderr line for a large deficit: "PREFIX: warning: the closed loop from
// START falls short of the optimal range by 4.35 % (...); ADVICE ...".
// `start` says where the run began ("+1000 ft off the nominal at E = ... ft").
std::string RangeDeficitWarning(const std::string& prefix, const std::string& start,
                                const RangeDeficitCheck& check, double range_deficit_ft,
                                double optimal_range_ft);

}  // namespace gtgen::client

#endif  // GTGEN_CLIENT_CLOSED_LOOP_WARNING_H_
