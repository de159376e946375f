#include "core/atmosphere.h"

#include <array>
#include <cassert>
#include <cmath>
#include <utility>
#include <vector>

#include "core/units.h"

namespace gtgen::core {
namespace {

// Constants of the 1976 standard (NOAA-S/T 76-1562, Table 2 and eq. 33a/33b).
constexpr double kGasConstantJPerMolK = 8.31432;   // R*, J/(mol K)
constexpr double kMolarMassKgPerMol = 28.9644e-3;  // M0, kg/mol (sea-level mean)
constexpr double kHeatCapacityRatio = 1.4;         // gamma
constexpr double kSeaLevelPressurePa = 101325.0;
constexpr double kSeaLevelTemperatureK = 288.15;
// Hydrostatic constant g0 M0 / R* [K/km] (34.163195 K/km).
constexpr double kGmrKPerKm =
    1.0e3 * kStandardGravityMPerS2 * kMolarMassKgPerMol / kGasConstantJPerMolK;

// Tabulation of the splines (atmosphere.h): a 1000-ft geopotential grid.
constexpr double kTableMinFt = -5000.0;
constexpr double kTableMaxFt = 105000.0;
constexpr double kTableStepFt = 1000.0;

// The eight defining layers (data/f4/atmosphere_us1976_layers.csv): base
// geopotential altitude [km] and molecular-scale temperature gradient [K/km].
// Base temperatures and pressures follow from these by the layer formulas.
constexpr int kLayerCount = 8;
constexpr std::array<double, kLayerCount> kLayerBaseKm = {0.0,  11.0, 20.0, 32.0,
                                                          47.0, 51.0, 71.0, 84.852};
constexpr std::array<double, kLayerCount> kLayerLapseKPerKm = {-6.5, 0.0,  1.0,  2.8,
                                                               0.0,  -2.8, -2.0, 0.0};

struct LayerBase {
  double altitude_km;
  double lapse_k_per_km;
  double temperature_k;
  double pressure_pa;
};

// Temperature [K] and pressure [Pa] at `altitude_km` within a layer (eq. 33a
// for a gradient layer, 33b for an isothermal one).
void LayerState(const LayerBase& b, double altitude_km, double* temperature_k,
                double* pressure_pa) {
  const double dh_km = altitude_km - b.altitude_km;
  if (b.lapse_k_per_km == 0.0) {
    *temperature_k = b.temperature_k;
    *pressure_pa = b.pressure_pa * std::exp(-kGmrKPerKm * dh_km / b.temperature_k);
  } else {
    *temperature_k = b.temperature_k + b.lapse_k_per_km * dh_km;
    *pressure_pa =
        b.pressure_pa * std::pow(b.temperature_k / *temperature_k, kGmrKPerKm / b.lapse_k_per_km);
  }
}

// The layer bases, computed once from sea level upwards.
const std::array<LayerBase, kLayerCount>& LayerBases() {
  static const std::array<LayerBase, kLayerCount> bases = [] {
    std::array<LayerBase, kLayerCount> b{};
    b[0] = {kLayerBaseKm[0], kLayerLapseKPerKm[0], kSeaLevelTemperatureK, kSeaLevelPressurePa};
    for (int i = 1; i < kLayerCount; ++i) {
      b[i].altitude_km = kLayerBaseKm[i];
      b[i].lapse_k_per_km = kLayerLapseKPerKm[i];
      LayerState(b[i - 1], kLayerBaseKm[i], &b[i].temperature_k, &b[i].pressure_pa);
    }
    return b;
  }();
  return bases;
}

}  // namespace

AtmosphereSample Atmosphere::Exact(double altitude_ft) {
  assert(altitude_ft >= -16000.0 && altitude_ft <= 280000.0);
  const double altitude_km = altitude_ft * kMPerFt * 1.0e-3;
  const std::array<LayerBase, kLayerCount>& bases = LayerBases();
  int layer = 0;
  while (layer + 1 < kLayerCount && altitude_km >= bases[layer + 1].altitude_km) ++layer;
  double temperature_k = 0.0, pressure_pa = 0.0;
  LayerState(bases[layer], altitude_km, &temperature_k, &pressure_pa);
  // rho = P M0 / (R* T), a = sqrt(gamma R* T / M0).
  const double density_kg_m3 =
      pressure_pa * kMolarMassKgPerMol / (kGasConstantJPerMolK * temperature_k);
  const double speed_of_sound_m_s =
      std::sqrt(kHeatCapacityRatio * kGasConstantJPerMolK * temperature_k / kMolarMassKgPerMol);
  AtmosphereSample sample;
  sample.temperature_r = temperature_k * kRankinePerKelvin;
  sample.pressure_psf = pressure_pa * kPsfPerPa;
  sample.density_slug_ft3 = density_kg_m3 * kSlugPerFt3PerKgPerM3;
  sample.speed_of_sound_ft_s = speed_of_sound_m_s * kFtPerM;
  return sample;
}

Atmosphere::Atmosphere() {
  const int n = static_cast<int>(std::lround((kTableMaxFt - kTableMinFt) / kTableStepFt)) + 1;
  std::vector<double> altitude_ft(n), ln_rho(n), a(n);
  for (int i = 0; i < n; ++i) {
    altitude_ft[i] = kTableMinFt + i * kTableStepFt;
    const AtmosphereSample s = Exact(altitude_ft[i]);
    ln_rho[i] = std::log(s.density_slug_ft3);
    a[i] = s.speed_of_sound_ft_s;
  }
  absl::StatusOr<CubicSpline> ln_rho_spline =
      CubicSpline::Create(altitude_ft, std::move(ln_rho), "atmosphere ln_density");
  absl::StatusOr<CubicSpline> a_spline =
      CubicSpline::Create(std::move(altitude_ft), std::move(a), "atmosphere speed_of_sound");
  assert(ln_rho_spline.ok() && a_spline.ok());  // fixed, valid table
  ln_rho_ = *std::move(ln_rho_spline);
  a_ = *std::move(a_spline);
}

const Atmosphere& Atmosphere::Standard1976() {
  // Function-local static: initialized once, thread-safe (C++11), never destroyed.
  static const Atmosphere* const atmosphere = new Atmosphere();
  return *atmosphere;
}

}  // namespace gtgen::core
