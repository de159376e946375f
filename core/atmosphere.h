// US Standard Atmosphere 1976 (NOAA-S/T 76-1562), lower 86 km, in US units.
//
// The exact layer formulas (geopotential altitude, the eight defining layers of
// data/f4/atmosphere_us1976_layers.csv, R* = 8.31432 J/(mol K), M0 = 28.9644
// g/mol, g0 = 9.80665 m/s^2, gamma = 1.4) are tabulated once on a 1000-ft
// geopotential grid from -5000 ft to 105000 ft, and natural cubic splines are
// fitted through ln(rho) and a. The splines are what the dynamics use: they are
// C2, whereas a(h) from the layer formulas has a kink at the tropopause that the
// costate equations would feel (DESIGN.md §2). The altitude is treated as
// geopotential (flat earth, constant g).
// Thread-safe: immutable after construction.
#ifndef GTGEN_CORE_ATMOSPHERE_H_
#define GTGEN_CORE_ATMOSPHERE_H_

#include "core/spline.h"

namespace gtgen::core {

struct AtmosphereSample {
  double temperature_r;           // Rankine
  double pressure_psf;            // lbf/ft^2
  double density_slug_ft3;        // slug/ft^3
  double speed_of_sound_ft_s;     // ft/s
};

class Atmosphere {
 public:
  // The process-wide splined standard atmosphere, built on first use
  // (thread-safe function-local static; never destroyed; never fails).
  static const Atmosphere& Standard1976();

  // Exact layer formulas at geopotential altitude `altitude_ft`; valid for
  // -16000 ft <= altitude_ft <= 280000 ft (asserts outside; release builds
  // continue the nearest layer's formula). Below 0 ft the first layer's lapse
  // rate continues. Thread-safe: pure function.
  static AtmosphereSample Exact(double altitude_ft);

  // Splined ln(rho [slug/ft^3]) and a [ft/s] at geopotential altitude
  // `altitude_ft`, for T = double, Ad1 or Ad2; linear extrapolation outside the
  // tabulated band (-5000 ft .. 105000 ft), so never fails. The splines differ
  // from Exact() by < 7e-4 in ln(rho) and < 0.34 ft/s in a next to the
  // tropopause (36089 ft), < 2e-5 and < 0.01 ft/s 3000 ft or more away from
  // the layer boundaries (core/atmosphere_test.cc).
  template <typename T>
  T LnDensity(const T& altitude_ft) const { return ln_rho_(altitude_ft); }
  template <typename T>
  T SpeedOfSound(const T& altitude_ft) const { return a_(altitude_ft); }

  const CubicSpline& ln_density_spline() const { return ln_rho_; }
  const CubicSpline& speed_of_sound_spline() const { return a_; }

 private:
  Atmosphere();
  CubicSpline ln_rho_, a_;
};

}  // namespace gtgen::core

#endif  // GTGEN_CORE_ATMOSPHERE_H_
