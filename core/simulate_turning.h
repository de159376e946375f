// Closed-loop check of a 3-D gain table (issue 16; the symmetric check is
// simulate.h): the point-mass model of turning_dynamics.h (constant weight,
// throttle 1, flat earth; states E, h, gamma, chi and the ground track x, y)
// flown under the lattice's guidance law
//   u = u*(e, psi) + du/dh (h - h*) + du/dgamma (gamma - gamma*),
// u = (u_v, u_h) read at the state's energy-to-go e and heading-to-go
// psi = -chi (gain_lattice.h GuidanceLift, mirror symmetry for psi < 0), its
// length bounded by the aircraft's C_b(E, h) (TurningSystem::LiftBound),
// from a state disturbed in altitude, path angle and heading-to-go at a grid
// energy; compared with the optimal 3-D path from the same state and
// remaining time (homotopy in the disturbance from the nominal's tail,
// embedded). Ranges are along the final heading (x), cross-ranges to its
// right (y).
// Tolerances: CVODES rtol = the table's integration_rtol (at most 1e-10).
#ifndef GTGEN_CORE_SIMULATE_TURNING_H_
#define GTGEN_CORE_SIMULATE_TURNING_H_

#include <vector>

#include "absl/status/statusor.h"
#include "core/aircraft.h"
#include "core/gain_table.h"
#include "core/simulate.h"

namespace gtgen::core {

struct TurningSimulationOptions {
  SimulationOptions base;          // altitude / gamma offsets, start energy, sampling
  double heading_offset_deg = 0.0;  // heading-to-go at the start [deg]
};

struct TurningSimulationSample {  // of the closed loop and the optimal path
  double time_s, energy_ft, h_ft, gamma_rad, heading_to_go_deg, x_ft, y_ft, cl, mu_rad;
};

struct TurningSimulationResult {
  double start_energy_ft = 0.0, start_h_ft = 0.0, start_gamma_rad = 0.0;
  double start_heading_to_go_deg = 0.0, start_time_s = 0.0, remaining_time_s = 0.0;
  double guided_range_ft = 0.0, guided_cross_range_ft = 0.0;
  double optimal_range_ft = 0.0, optimal_cross_range_ft = 0.0;
  double range_deficit_ft = 0.0;       // optimal - guided, along the final heading
  double range_deficit_fraction = 0.0;  // of the optimal range
  double max_altitude_difference_ft = 0.0;
  double guided_final_heading_to_go_deg = 0.0, guided_final_energy_to_go_ft = 0.0;
  int homotopy_steps = 0;
  std::vector<TurningSimulationSample> guided, optimal;
};

// FAILED_PRECONDITION for a table without a lattice, a start outside the
// lattice's covered heading-to-go, or no flyable start; INTERNAL with the
// solve diagnostics if the optimal path is not found.
absl::StatusOr<TurningSimulationResult> SimulateTurningClosedLoop(
    const Aircraft& aircraft, const GainTable& table, const TurningSimulationOptions& options);

}  // namespace gtgen::core

#endif  // GTGEN_CORE_SIMULATE_TURNING_H_
