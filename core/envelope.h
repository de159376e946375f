// Energy-state results of the aircraft model (DESIGN.md §3, report §2.2):
// the level-flight envelope, the dash point and the energy-climb schedule.
// Level flight: gamma = 0, L = W, throttle 1, constant weight.
// Thread-safe: pure functions of the aircraft.
#ifndef GTGEN_CORE_ENVELOPE_H_
#define GTGEN_CORE_ENVELOPE_H_

#include <vector>

#include "absl/status/statusor.h"
#include "core/aircraft.h"

namespace gtgen::core {

// The dash point: maximum level-flight speed, T = D with L = W and
// dT/dh|_V = dD/dh|_V, with the equilibrium costates of the state-Euler system
// (lambda_x = -1): dlambda/dt = 0 there, lambda_h = 0, H = -V.
struct DashPoint {
  double energy_ft = 0.0;
  double altitude_ft = 0.0;
  double speed_ft_s = 0.0;
  double mach = 0.0;
  double cl = 0.0;
  double lambda_e = 0.0;       // per ft of energy (range ft per energy ft)
  double lambda_h = 0.0;       // per ft
  double lambda_gamma = 0.0;   // ft per rad
  int newton_iterations = 0;
};

// 1-g stall speed [ft/s] at altitude_ft: L = W at C_Lmax(M) (fixed point in M).
double StallSpeedFtS(const Aircraft& aircraft, double altitude_ft);

// Level-flight excess thrust T - D [lbf] and specific excess power
// P_s = V (T - D) / W [ft/s] at (speed_ft_s, altitude_ft).
double LevelExcessThrustLbf(const Aircraft& aircraft, double speed_ft_s, double altitude_ft);
double SpecificExcessPowerFtS(const Aircraft& aircraft, double speed_ft_s, double altitude_ft);

// Newton on the two conditions from a scan of the envelope. INTERNAL with
// the residuals if Newton does not converge to 1e-10 (relative).
absl::StatusOr<DashPoint> FindDashPoint(const Aircraft& aircraft);

struct EnvelopeSample {
  double altitude_ft = 0.0;
  double min_speed_ft_s = 0.0;   // lower of stall (C_Lmax) and thrust-limited low-speed boundary
  double max_speed_ft_s = 0.0;   // thrust-limited maximum level speed
};
// Level-flight envelope at `count` altitudes from the terrain to the ceiling.
std::vector<EnvelopeSample> LevelFlightEnvelope(const Aircraft& aircraft, int count);

struct EnergyClimbPoint {
  double energy_ft = 0.0;
  double altitude_ft = 0.0;
  double speed_ft_s = 0.0;
  double mach = 0.0;
  double specific_excess_power_ft_s = 0.0;
};
// Altitude maximizing P_s at each of `count` energies from `min_energy_ft` to
// `max_energy_ft` (golden-section refinement of a scan; level flight, speed
// above stall).
std::vector<EnergyClimbPoint> EnergyClimbSchedule(const Aircraft& aircraft, double min_energy_ft,
                                                  double max_energy_ft, int count);

}  // namespace gtgen::core

#endif  // GTGEN_CORE_ENVELOPE_H_
