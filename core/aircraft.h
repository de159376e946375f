// Aircraft model: the data of an aircraft file (aircraft.json naming CSV
// tables, the format of data/*/aircraft.json) and its smooth representation:
//   C_D = C_D0(M) + K(M) C_L^2,  |C_L| <= C_Lmax(M)   (natural cubic splines in M)
//   T(M, h) [lbf]: bicubic spline lattice of the thrust table, times the
//     optional fairings of the report's Table 2.1:
//       Mach limit:              f_M = 0.5 + atan(g_M (M_max - M)) / pi
//       dynamic-pressure limit:  f_q = 0.5 + atan(g_q (M* - M)) / pi,
//                                M* = sqrt(2 q_max / rho) / a
// Units: lbf, ft, ft^2, s, slug/ft^3; Mach dimensionless.
// Thread-safe: immutable after construction; copyable.
#ifndef GTGEN_CORE_AIRCRAFT_H_
#define GTGEN_CORE_AIRCRAFT_H_

#include <map>
#include <string>
#include <string_view>
#include <vector>

#include "absl/status/statusor.h"
#include "core/spline.h"
#include "core/units.h"

namespace gtgen::core {

// The aircraft as submitted: the aircraft.json text and the text of every CSV
// file it names. This is what the service stores and sends to workers.
struct AircraftDocument {
  std::string json;                            // aircraft.json
  std::map<std::string, std::string> files;    // CSV file name (as named in json) -> text
};

struct AircraftLimits {
  double mach_max = 0.0;                  // 0: no Mach fairing
  double mach_fairing_gain = 150.0;       // g_M, per unit Mach
  double dynamic_pressure_max_psf = 0.0;  // 0: no dynamic-pressure fairing
  double dynamic_pressure_fairing_gain = 150.0;  // g_q, per unit Mach
  double terrain_altitude_ft = 0.0;
  // Normal load-factor limit n = L/W <= max_load_factor (report §5.2,
  // beta_4 = n_max W - C_L q S >= 0), "limits.max_load_factor" in the file;
  // optional, > 1 when given. 0: no load limit. Only the 3-D system
  // (turning_dynamics.h) bounds C_L by it; the symmetric systems ignore it.
  double max_load_factor = 0.0;
};

class Aircraft {
 public:
  Aircraft() = default;

  // A built-in name ("f4", "seed-interceptor": compiled into the binary, so no
  // data folder is needed at run time) or the path of an aircraft.json (or of
  // the folder holding one), whose CSV names are relative to its folder. A
  // built-in name takes precedence over a file of the same name. Errors:
  // NOT_FOUND for a missing file (the message names its path) or unknown
  // name, INVALID_ARGUMENT (one line) naming the file, line and field.
  // Without a "name" in the JSON, name() is the folder's name.
  static absl::StatusOr<Aircraft> Load(std::string_view name_or_path);
  // Validates and builds the model from in-memory texts: the same
  // INVALID_ARGUMENT errors (the JSON is called "aircraft.json" in messages),
  // plus INVALID_ARGUMENT if a table the JSON names is not in `files`.
  static absl::StatusOr<Aircraft> FromDocument(const AircraftDocument& document);
  // The built-in aircraft names (their data/ folder names), sorted.
  static std::vector<std::string> BuiltinNames();
  // The document of a built-in aircraft: its aircraft.json and the four CSV
  // files it names (NOT_FOUND if the name is unknown).
  static absl::StatusOr<AircraftDocument> BuiltinDocument(std::string_view name);

  // A copy with other limits (e.g. softer fairings for a continuation). The
  // document is unchanged: the copy is for computation, not for storage.
  Aircraft WithLimits(const AircraftLimits& limits) const {
    Aircraft copy = *this;
    copy.limits_ = limits;
    return copy;
  }

  // A copy at another weight [lbf] (e.g. the dash point of the arriving
  // aircraft with variable mass); for computation, like WithLimits.
  Aircraft WithWeight(double weight_lbf) const {
    Aircraft copy = *this;
    copy.weight_lbf_ = weight_lbf;
    return copy;
  }

  const AircraftDocument& document() const { return document_; }
  const std::string& name() const { return name_; }
  double weight_lbf() const { return weight_lbf_; }
  double wing_area_ft2() const { return wing_area_ft2_; }
  double specific_impulse_s() const { return specific_impulse_s_; }  // 0 if not given
  const AircraftLimits& limits() const { return limits_; }

  template <typename T>
  T Cd0(const T& mach) const { return cd0_(mach); }
  template <typename T>
  T InducedDragFactor(const T& mach) const { return k_(mach); }
  template <typename T>
  T ClMax(const T& mach) const { return cl_max_(mach); }
  // Tabulated maximum thrust [lbf], no fairings.
  template <typename T>
  T RawThrust(const T& mach, const T& altitude_ft) const { return thrust_(mach, altitude_ft); }
  // Maximum thrust [lbf] with the fairings; rho [slug/ft^3] and a [ft/s] are
  // the atmosphere at altitude_ft (the caller has them already).
  template <typename T>
  T Thrust(const T& mach, const T& altitude_ft, const T& rho, const T& a) const;

  const CubicSpline& cd0_spline() const { return cd0_; }
  const CubicSpline& induced_drag_factor_spline() const { return k_; }
  const CubicSpline& cl_max_spline() const { return cl_max_; }
  const BicubicSpline& thrust_lattice() const { return thrust_; }

 private:
  // Validates `document` and builds the model. `label` names the JSON in
  // messages (its path, or "aircraft.json" for an in-memory document);
  // `fallback_name` is the name when the JSON has no "name".
  static absl::StatusOr<Aircraft> Build(const AircraftDocument& document,
                                        const std::string& label,
                                        const std::string& fallback_name);

  AircraftDocument document_;
  std::string name_;
  double weight_lbf_ = 0.0, wing_area_ft2_ = 0.0, specific_impulse_s_ = 0.0;
  AircraftLimits limits_;
  CubicSpline cd0_, k_, cl_max_;
  BicubicSpline thrust_;  // x = Mach, y = altitude_ft
};

template <typename T>
T Aircraft::Thrust(const T& mach, const T& altitude_ft, const T& rho, const T& a) const {
  using std::atan;
  using std::sqrt;
  T thrust = thrust_(mach, altitude_ft);
  if (limits_.mach_max > 0.0) {
    thrust = thrust * (0.5 + atan(limits_.mach_fairing_gain * (limits_.mach_max - mach)) / kPi);
  }
  if (limits_.dynamic_pressure_max_psf > 0.0) {
    const T mach_q = sqrt(2.0 * limits_.dynamic_pressure_max_psf / rho) / a;
    thrust = thrust * (0.5 + atan(limits_.dynamic_pressure_fairing_gain * (mach_q - mach)) / kPi);
  }
  return thrust;
}

}  // namespace gtgen::core

#endif  // GTGEN_CORE_AIRCRAFT_H_
