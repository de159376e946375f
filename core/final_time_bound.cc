#include "core/final_time_bound.h"

#include "absl/strings/str_format.h"
#include "core/envelope.h"

namespace gtgen::core {
namespace {
// The schedule of the nominal's stage 2 (nominal.h): from this much energy
// above the terrain, at this many energies.
constexpr double kClimbStartAboveTerrainFt = 1000.0;
constexpr int kClimbSchedulePoints = 60;
}  // namespace

absl::StatusOr<double> EnergyClimbTimeS(const Aircraft& aircraft) {
  absl::StatusOr<DashPoint> dash = FindDashPoint(aircraft);
  if (!dash.ok()) return dash.status();
  const double e0 = aircraft.limits().terrain_altitude_ft + kClimbStartAboveTerrainFt;
  const auto climb = EnergyClimbSchedule(aircraft, e0, dash->energy_ft, kClimbSchedulePoints);
  double time_s = 0.0;
  for (size_t k = 0; k + 1 < climb.size(); ++k) {
    // Trapezoidal mean of P_s over the step, dt = dE / P_s.
    const double ps =
        0.5 * (climb[k].specific_excess_power_ft_s + climb[k + 1].specific_excess_power_ft_s);
    if (ps > 0.0) time_s += (climb[k + 1].energy_ft - climb[k].energy_ft) / ps;
  }
  if (!(time_s > 0.0)) {
    return absl::FailedPreconditionError(absl::StrFormat(
        "aircraft '%s': no energy climb from %.0f ft to the dash energy %.0f ft (P_s <= 0)",
        aircraft.name(), e0, dash->energy_ft));
  }
  return time_s;
}

absl::Status ValidateFinalTimeFor(const Aircraft& aircraft, const ProblemOptions& options) {
  if (options.final_time_s == 0.0) return absl::OkStatus();
  absl::StatusOr<double> climb_s = EnergyClimbTimeS(aircraft);
  if (!climb_s.ok()) return climb_s.status();
  const double max_s = kMaxFinalTimePerEnergyClimbTime * *climb_s;
  if (options.final_time_s > max_s) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "final_time_s = %g s: exceeds what aircraft '%s' can use, %.1f s "
        "(kMaxFinalTimePerEnergyClimbTime = %g x its energy-climb time %.1f s); give at most "
        "%.1f s, or omit it to choose it from the final load factor",
        options.final_time_s, aircraft.name(), max_s, kMaxFinalTimePerEnergyClimbTime, *climb_s,
        max_s));
  }
  return absl::OkStatus();
}

}  // namespace gtgen::core
