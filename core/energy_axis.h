// The independent variable of the gain table's splines (issue 15).
//
// Two coordinates of energy-to-go Delta = E_d - E [ft]:
//   kLnEnergyToGo:  s = ln(Delta)                       (DESIGN.md §5, report §2.8.3)
//   kLogLinear:     sigma = ln(Delta) + Delta / Delta_c  (Delta_c = delta_c_ft > 0)
// ln(Delta) resolves the terminal boundary layer, where the gains grow like
// powers of 1/Delta (report §2.8.2: "the gradient changes by six orders of
// magnitude in the vicinity of the end-point"), but it compresses the start of
// the climb: on the F-4, ln(Delta) changes by only 0.25 over the whole
// pull-up from lift-off (Delta 62 408 -> 48 796 ft, h 0 -> 8 195 ft), as much
// as over the last 1.3 ft of energy-to-go near the dash. sigma behaves like
// ln(Delta) for Delta << Delta_c and like Delta / Delta_c (energy, linearly)
// for Delta >> Delta_c: one coordinate smooth over the whole range, the
// report's composite (§2.8.3: ordinary splines outside, logarithmic ones in the
// terminal region, faired) in a single C-infinity map without a junction.
// dsigma/dDelta = 1/Delta + 1/Delta_c > 0, so sigma is strictly increasing and
// invertible (EnergyToGo, by Newton).
//
// Delta_c is the energy width of the terminal region, where the path is the
// linearized approach to the dash point; above it the climb's features (the
// pull-up, the transonic push-over) have energy widths of thousands of feet
// that do not shrink with Delta. The error-controlled grid (grid_refinement.h)
// takes Delta_c = kLogLinearScaleFraction x (the table's largest
// energy-to-go): see its comment for the measured effect of the choice.
//
// Thread-safe: a value type.
#ifndef GTGEN_CORE_ENERGY_AXIS_H_
#define GTGEN_CORE_ENERGY_AXIS_H_

#include <string>

#include <nlohmann/json.hpp>

#include "absl/status/statusor.h"

namespace gtgen::core {

struct EnergyAxis {
  enum class Kind { kLnEnergyToGo = 0, kLogLinear = 1 };
  Kind kind = Kind::kLnEnergyToGo;
  double delta_c_ft = 0.0;  // kLogLinear only: the crossover energy-to-go Delta_c [ft]

  static EnergyAxis Ln() { return {}; }
  static EnergyAxis LogLinear(double delta_c_ft) { return {Kind::kLogLinear, delta_c_ft}; }

  // The coordinate of energy-to-go `delta_ft` > 0 (NaN for delta_ft <= 0).
  double Coordinate(double delta_ft) const;
  // Its inverse: the energy-to-go [ft] of coordinate `x` (Newton on ln Delta
  // for kLogLinear, to round-off).
  double EnergyToGo(double x) const;
  // "s = ln(energy_to_go_ft)" (the text tables always had) or
  // "sigma = ln(energy_to_go_ft) + energy_to_go_ft / delta_c_ft".
  std::string Describe() const;

  // {"kind": "ln" | "log_linear", "variable": Describe(), "delta_c_ft": ...}.
  nlohmann::json ToJson() const;
  // INVALID_ARGUMENT for an unknown kind or a kLogLinear delta_c_ft that is
  // not finite and > 0.
  static absl::StatusOr<EnergyAxis> FromJson(const nlohmann::json& j);
};

}  // namespace gtgen::core

#endif  // GTGEN_CORE_ENERGY_AXIS_H_
