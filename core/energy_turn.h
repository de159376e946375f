// The energy-turn model's altitude (report §2.10.2, Ref. 25; DESIGN-3D.md
// "The family of reference paths"): heading a slow variable beside energy,
// altitude and path angle fast, so that on the slow manifold the aircraft
// flies level (gamma = 0, vertical lift = weight: u_v = W / (q S)) at the
// altitude and horizontal lift that minimize the reduced Hamiltonian
//   H_r(h, u_h) = lambda_E dE/dt + lambda_chi dchi/dt - V cos(chi)
// at fixed E, chi, lambda_E, lambda_chi (TurningSystem::HamiltonianAt with
// gamma = 0, lambda_h = lambda_gamma = 0 and u_v = W / (q S): the same
// aerodynamics, thrust and load limit as the 3-D solves). In u_h the minimum
// is the full system's (g lambda_chi / (2 K lambda_E V^2)), held to the lift
// bound |u| <= C_b; in h it is found numerically (a scan, then golden
// section), as the local minimum nearest a given altitude: energy-state
// altitudes jump where two local minima exchange (report Fig. 2.27), and the
// family's start rule follows one minimum continuously.
// Units: ft, rad, lambda_E [range ft / energy ft], lambda_chi [ft/rad].
// Thread-safe: pure functions of their arguments.
#ifndef GTGEN_CORE_ENERGY_TURN_H_
#define GTGEN_CORE_ENERGY_TURN_H_

#include "absl/status/statusor.h"
#include "core/turning_dynamics.h"

namespace gtgen::core {

// The altitude search: samples every kEnergyTurnScanStepFt within
// kEnergyTurnScanHalfWidthFt of the given altitude (inside the flyable
// range: 0 <= h < E - 1 ft, level flight within the lift bound), then golden
// section in the bracket of the nearest sampled local minimum down to
// kEnergyTurnAltitudeToleranceFt.
inline constexpr double kEnergyTurnScanStepFt = 20.0;
inline constexpr double kEnergyTurnScanHalfWidthFt = 8000.0;
inline constexpr double kEnergyTurnAltitudeToleranceFt = 1e-4;

// One point of the energy-turn model.
struct EnergyTurnPoint {
  double altitude_ft = 0.0;
  double u_h = 0.0;                  // horizontal lift coefficient
  double reduced_hamiltonian = 0.0;  // H_r at the minimum [ft/s]
};

// H_r at altitude h with its minimizing u_h (written to *u_h when not null);
// +infinity where level flight is not possible (V^2 <= 2 g ft, or W / (q S)
// above the lift bound) or lambda_E >= 0 (no minimum in u_h).
double ReducedHamiltonian(const TurningSystem& system, double energy_ft, double altitude_ft,
                          double chi_rad, double lambda_e, double lambda_chi,
                          double* u_h = nullptr);

// The local minimum of H_r in h nearest `near_altitude_ft`: an interior one,
// or the ground h = 0 where H_r rises from it (at lift-off energy the F-4's
// minimum lies there). NOT_FOUND when the scan finds neither (H_r monotonic
// over the window or level flight impossible), naming the energy and the
// window.
absl::StatusOr<EnergyTurnPoint> EnergyTurnAltitude(const TurningSystem& system, double energy_ft,
                                                   double chi_rad, double lambda_e,
                                                   double lambda_chi, double near_altitude_ft);

}  // namespace gtgen::core

#endif  // GTGEN_CORE_ENERGY_TURN_H_
