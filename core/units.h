// Units and physical constants of gtgen. The internal system is US customary:
// ft, s, lbf, slug, rad (rho in slug/ft^3, dynamic pressure in lbf/ft^2).
// This is the only place unit conversions live; convert through these names.
//
// The SI factors derive from the exact definitions of the foot (0.3048 m), the
// pound mass (0.45359237 kg) and standard gravity (9.80665 m/s^2, which defines
// the pound force); each kAPerB has its inverse kBPerA, so any conversion can
// be undone by the matching name.
#ifndef GTGEN_CORE_UNITS_H_
#define GTGEN_CORE_UNITS_H_

namespace gtgen::core {

// Standard gravity [ft/s^2] (DESIGN.md §1).
inline constexpr double kGravityFtPerS2 = 32.174;
inline constexpr double kPi = 3.14159265358979323846;

// Standard gravity in SI [m/s^2], exact by definition (also defines the lbf;
// used by the 1976 atmosphere). Not the same number as kGravityFtPerS2 in ft.
inline constexpr double kStandardGravityMPerS2 = 9.80665;

// Length.
inline constexpr double kFtPerM = 1.0 / 0.3048;  // exact by definition of the ft
inline constexpr double kMPerFt = 0.3048;

// Angle.
inline constexpr double kRadPerDeg = kPi / 180.0;
inline constexpr double kDegPerRad = 180.0 / kPi;

// Temperature intervals / absolute temperatures (both scales start at 0).
inline constexpr double kKelvinPerRankine = 5.0 / 9.0;
inline constexpr double kRankinePerKelvin = 9.0 / 5.0;

// Mass and force.
inline constexpr double kKgPerLbm = 0.45359237;                         // exact by definition
inline constexpr double kNPerLbf = kKgPerLbm * kStandardGravityMPerS2;  // 4.4482216152605
inline constexpr double kLbfPerN = 1.0 / kNPerLbf;                      // 0.224808943
inline constexpr double kKgPerSlug = kNPerLbf * kFtPerM;  // 1 lbf s^2/ft = 14.5939029 kg
inline constexpr double kSlugPerKg = 1.0 / kKgPerSlug;

// Pressure: 1 lbf/ft^2 = 47.8802589 Pa.
inline constexpr double kPaPerPsf = kNPerLbf * kFtPerM * kFtPerM;
inline constexpr double kPsfPerPa = 1.0 / kPaPerPsf;  // 0.0208854342

// Density: 1 slug/ft^3 = 515.378818 kg/m^3.
inline constexpr double kKgPerM3PerSlugPerFt3 = kKgPerSlug * kFtPerM * kFtPerM * kFtPerM;
inline constexpr double kSlugPerFt3PerKgPerM3 = 1.0 / kKgPerM3PerSlugPerFt3;  // 0.00194032033

}  // namespace gtgen::core

#endif  // GTGEN_CORE_UNITS_H_
