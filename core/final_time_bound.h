// The upper bound on a job's final time (issue 19, item 4): what the
// aircraft can fly. A range-optimal path of fixed final time climbs, then
// dashes at the dash point for whatever time is left; a horizon many times
// the climb is all dash, costs memory and time in proportion (final_time_s
// = 1e4 s took minutes and 857 MiB, 1e6 s asked for 2.9 TB), and says
// nothing a shorter one does not. The bound is a named multiple of the
// aircraft's energy-climb time (report §2.3: t = integral dE / P_s along the
// energy-climb schedule, from 1000 ft of energy above the terrain to the dash
// energy). Thread-safe: pure functions of the aircraft.
#ifndef GTGEN_CORE_FINAL_TIME_BOUND_H_
#define GTGEN_CORE_FINAL_TIME_BOUND_H_

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "core/aircraft.h"
#include "core/problem_options.h"

namespace gtgen::core {

// final_time_s may be at most this multiple of the energy-climb time [-]. On
// the F-4 the energy-climb time is 274.2 s (bound 2193 s) and the chosen
// (auto) final time 497.2 s: the bound leaves room for any horizon a table is
// wanted for.
inline constexpr double kMaxFinalTimePerEnergyClimbTime = 8.0;

// The energy-climb time [s] of `aircraft` (see the file comment);
// FAILED_PRECONDITION if its schedule has no climb (P_s <= 0 everywhere).
absl::StatusOr<double> EnergyClimbTimeS(const Aircraft& aircraft);

// OK for final_time_s = 0 (auto) or at most kMaxFinalTimePerEnergyClimbTime
// x EnergyClimbTimeS; INVALID_ARGUMENT naming final_time_s, the bound, the
// multiple and the climb time otherwise.
absl::Status ValidateFinalTimeFor(const Aircraft& aircraft, const ProblemOptions& options);

}  // namespace gtgen::core

#endif  // GTGEN_CORE_FINAL_TIME_BOUND_H_
