// Closed-loop check of a gain table (DESIGN.md §5, report §2.9): the
// point-mass model (constant weight, throttle 1, flat earth)
//   E' = V (T - D)/W, h' = V sin(gamma), gamma' = (g/V)(L/W - cos(gamma)),
//   x' = V cos(gamma)
// flown under the guidance law C_L = C_L*(E) + dC_L/dh (h - h*) +
// dC_L/dgamma (gamma - gamma*) (clamped to +-C_Lmax(M)) from a disturbed state
// at a grid energy, compared with the optimal (Euler) solution from the same
// state and remaining time, found by homotopy in the disturbance from the
// nominal's tail.
// Tolerances: CVODES rtol = the table's integration_rtol (at most 1e-10).
#ifndef GTGEN_CORE_SIMULATE_H_
#define GTGEN_CORE_SIMULATE_H_

#include <functional>
#include <vector>

#include "absl/status/statusor.h"
#include "core/aircraft.h"
#include "core/gain_table.h"

namespace gtgen::core {

struct SimulationOptions {
  double altitude_offset_ft = 0.0;
  double gamma_offset_rad = 0.0;
  double energy_ft = 0.0;        // 0: the lowest grid energy where the state is flyable
  double min_speed_over_stall = 1.3;  // "flyable": V >= this x the 1-g stall speed
  double sample_interval_s = 1.0;     // output trajectories
  // The law flown instead of the table's GuidanceCl (issue 17: the exported
  // C's gtgen_guided_cl), C_L of (energy_ft, h_ft, gamma_rad); empty: the
  // table's. Clamped to +-C_Lmax(M) either way.
  std::function<double(double energy_ft, double h_ft, double gamma_rad)> guidance_cl;
};

struct SimulationSample {
  double time_s, energy_ft, h_ft, gamma_rad, range_ft, cl;
};

struct SimulationResult {
  double start_energy_ft = 0.0, start_h_ft = 0.0, start_gamma_rad = 0.0;
  double start_time_s = 0.0, remaining_time_s = 0.0;
  double guided_range_ft = 0.0, optimal_range_ft = 0.0, range_deficit_ft = 0.0;
  double max_altitude_difference_ft = 0.0;
  double guided_final_energy_to_go_ft = 0.0, guided_final_h_ft = 0.0, guided_final_gamma_rad = 0.0;
  int homotopy_steps = 0;
  std::vector<SimulationSample> guided, optimal;
};

// FAILED_PRECONDITION if no grid energy gives a flyable disturbed state, or
// for a table generated with variable mass (not modelled here);
// INTERNAL with the solve diagnostics if the optimal solution is not found.
absl::StatusOr<SimulationResult> SimulateClosedLoop(const Aircraft& aircraft,
                                                    const GainTable& table,
                                                    const SimulationOptions& options);

}  // namespace gtgen::core

#endif  // GTGEN_CORE_SIMULATE_H_
