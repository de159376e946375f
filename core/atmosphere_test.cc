#include "core/atmosphere.h"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include "absl/strings/numbers.h"
#include "absl/strings/str_split.h"
#include "core/autodiff.h"
#include "core/units.h"
#include "gtest/gtest.h"

namespace gtgen::core {
namespace {

// Reference values are compared to half a unit in their last printed digit,
// plus this relative slack for the binary representation of the parsed text.
constexpr double kPrintedSlack = 1e-12;
// The dymos table (data/f4/atmosphere_us1976_dymos_us.csv) prints 6 digits but
// scatters by up to 5e-6 around the standard in T, p and a; its density is
// systematically 1.2e-4 high (it is not P M0 / (R* T)).
constexpr double kDymosRelTolerance = 5e-6;
constexpr double kDymosDensityRelTolerance = 2e-4;
// The GPOPS-II SI table is checked below this geometric altitude (its test).
constexpr double kSiTableTopM = 32000.0;
// Splines vs exact formulas over the tabulated band -5000 .. 105000 ft. The
// splines smooth the kinks of a(h) at the layer boundaries (11, 20, 32 km), so
// the difference peaks next to the tropopause (6.9e-4 and 0.33 ft/s at
// 35620 ft) and decays by ~3.7x per 1000 ft away from it.
constexpr double kSplineLnDensityTolerance = 1e-3;
constexpr double kSplineSpeedOfSoundTolerance_ft_s = 0.4;
// ... and at least kFarFromBoundary_ft away from every layer boundary.
constexpr double kFarFromBoundary_ft = 3000.0;
constexpr double kFarSplineLnDensityTolerance = 2e-5;
constexpr double kFarSplineSpeedOfSoundTolerance_ft_s = 0.01;
// Points of a reference table closer than this to a layer boundary are
// checked against the spline-vs-exact tolerance instead of the printed digits.
constexpr double kNearBoundary_ft = 1500.0;
// Spline through its own knots.
constexpr double kKnotTolerance = 1e-12;
// C2 check: left limits at a knot are Taylor series from this far below it;
// allowed jump (rounding) relative to the largest |f^(order)| at the knots.
constexpr double kLeftOffset_ft = 500.0;
constexpr double kJumpTolerance = 1e-10;
// Effective earth radius of the 1976 standard, for geometric -> geopotential.
constexpr double kEarthRadius_m = 6356766.0;
constexpr double kSeaLevelPressurePa = 101325.0;

const double kLayerBoundariesFt[] = {11000.0 * kFtPerM, 20000.0 * kFtPerM, 32000.0 * kFtPerM};

double DistanceToLayerBoundary(double altitude_ft) {
  double d = INFINITY;
  for (double b : kLayerBoundariesFt) d = std::min(d, std::abs(altitude_ft - b));
  return d;
}

double GeopotentialFromGeometricFt(double geometric_ft) {
  const double r_ft = kEarthRadius_m * kFtPerM;
  return geometric_ft * r_ft / (r_ft + geometric_ft);
}

// Rows of a CSV file of data/ (header dropped), cells as text.
std::vector<std::vector<std::string>> ReadCsv(const std::string& relative_path) {
  std::ifstream in(std::string(GTGEN_SOURCE_DIR) + "/" + relative_path);
  EXPECT_TRUE(in.good()) << relative_path;
  std::vector<std::vector<std::string>> rows;
  std::string line;
  std::getline(in, line);  // header
  while (std::getline(in, line)) {
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line.empty()) continue;
    rows.push_back(absl::StrSplit(line, ','));
  }
  EXPECT_FALSE(rows.empty()) << relative_path;
  return rows;
}

double Number(const std::string& text) {
  double v = 0.0;
  EXPECT_TRUE(absl::SimpleAtod(text, &v)) << text;
  return v;
}

// Half a unit in the last printed digit of `text` ("2.377E-3" -> 5e-7,
// "1116.5" -> 0.05, "24200" -> 0.5).
double HalfUnitInLastPlace(const std::string& text) {
  const size_t e = text.find_first_of("eE");
  const std::string mantissa = text.substr(0, e);
  const int exponent = e == std::string::npos ? 0 : std::stoi(text.substr(e + 1));
  const size_t dot = mantissa.find('.');
  const int decimals = dot == std::string::npos ? 0 : static_cast<int>(mantissa.size() - dot - 1);
  return 0.5 * std::pow(10.0, exponent - decimals);
}

// Expects |computed - printed| <= half a unit in the printed value's last place.
void ExpectMatchesPrinted(double computed, const std::string& printed, const std::string& what) {
  const double value = Number(printed);
  EXPECT_NEAR(computed, value, HalfUnitInLastPlace(printed) + kPrintedSlack * std::abs(value))
      << what << " (printed " << printed << ")";
}

TEST(Atmosphere, SeaLevelIsTheStandardDay) {
  const AtmosphereSample s = Atmosphere::Exact(0.0);
  EXPECT_NEAR(s.temperature_r, 288.15 * kRankinePerKelvin, 1e-12);
  EXPECT_NEAR(s.pressure_psf, kSeaLevelPressurePa * kPsfPerPa, 1e-9);
  EXPECT_NEAR(s.density_slug_ft3, 1.2250 * kSlugPerFt3PerKgPerM3,
              1e-4 * 1.225 * kSlugPerFt3PerKgPerM3);
  EXPECT_NEAR(s.speed_of_sound_ft_s, 340.294 * kFtPerM, 0.0005 * kFtPerM);
}

TEST(Atmosphere, LayerBasesMatchTheDefiningLayersTable) {
  // base_geopotential_altitude_km, base_temperature_K, base_pressure_ratio, lapse_rate_K_per_km
  for (const auto& row : ReadCsv("data/f4/atmosphere_us1976_layers.csv")) {
    ASSERT_EQ(row.size(), 4u);
    const double base_ft = Number(row[0]) * 1000.0 * kFtPerM;
    const AtmosphereSample s = Atmosphere::Exact(base_ft);
    ExpectMatchesPrinted(s.temperature_r * kKelvinPerRankine, row[1], "T_K at " + row[0] + " km");
    ExpectMatchesPrinted(s.pressure_psf * kPaPerPsf / kSeaLevelPressurePa, row[2],
                         "P/P0 at " + row[0] + " km");
    // The lapse rate: dT/dh just above the base.
    const double dh_ft = 100.0;
    const double lapse_k_per_km =
        (Atmosphere::Exact(base_ft + dh_ft).temperature_r - s.temperature_r) * kKelvinPerRankine /
        (dh_ft * kMPerFt * 1e-3);
    EXPECT_NEAR(lapse_k_per_km, Number(row[3]), 1e-9) << row[0] << " km";
  }
}

TEST(Atmosphere, ExactMatchesUsTableToPrintedPrecision) {
  // data/f4/atmosphere_us1976_us.csv (YAPSS, from PDAS atmosTable1US) is
  // indexed by geometric altitude: converted here (the geopotential reading
  // is off by 1.8% in density at 90000 ft).
  for (const auto& row : ReadCsv("data/f4/atmosphere_us1976_us.csv")) {
    ASSERT_EQ(row.size(), 3u);
    const double h_ft = GeopotentialFromGeometricFt(Number(row[0]));
    const AtmosphereSample s = Atmosphere::Exact(h_ft);
    ExpectMatchesPrinted(s.density_slug_ft3, row[1], "rho at " + row[0] + " ft");
    ExpectMatchesPrinted(s.speed_of_sound_ft_s, row[2], "a at " + row[0] + " ft");
  }
}

TEST(Atmosphere, ExactMatchesSiTableInTheFlightBand) {
  // data/f4/atmosphere_us1976_si.csv (GPOPS-II), geometric metres: a check of
  // the SI conversions, to printed precision below 32 km (the splines' band
  // ends at 105000 ft = 32 km). Higher up the table is not exact to its 4
  // digits (it truncates 7.2579e-3 kg/m^3 at 36 km to 7.257e-3, and its
  // densities drift by up to 6e-4 above 50 km), so those rows are skipped.
  int checked = 0;
  for (const auto& row : ReadCsv("data/f4/atmosphere_us1976_si.csv")) {
    ASSERT_EQ(row.size(), 3u);
    const double geometric_m = Number(row[0]);
    if (geometric_m >= kSiTableTopM) continue;
    ++checked;
    const double h_ft = GeopotentialFromGeometricFt(geometric_m * kFtPerM);
    const AtmosphereSample s = Atmosphere::Exact(h_ft);
    ExpectMatchesPrinted(s.density_slug_ft3 * kKgPerM3PerSlugPerFt3, row[1],
                         "rho at " + row[0] + " m");
    ExpectMatchesPrinted(s.speed_of_sound_ft_s * kMPerFt, row[2], "a at " + row[0] + " m");
  }
  EXPECT_EQ(checked, 17);  // -2 km .. 30 km
}

TEST(Atmosphere, ExactMatchesDymosTableAtSamplePoints) {
  // geopotential_altitude_ft, temperature_degR, pressure_psi, density_slug_per_ft3,
  // speed_of_sound_ft_per_s, viscosity
  const std::vector<double> sample_ft = {-15000, -5000,  0,      11000,  36000,
                                         37000,  50000,  65000,  66000,  90000,
                                         105000, 150000, 170000, 200000, 250000};
  int found = 0;
  for (const auto& row : ReadCsv("data/f4/atmosphere_us1976_dymos_us.csv")) {
    ASSERT_EQ(row.size(), 6u);
    const double h_ft = Number(row[0]);
    if (std::find(sample_ft.begin(), sample_ft.end(), h_ft) == sample_ft.end()) continue;
    ++found;
    const AtmosphereSample s = Atmosphere::Exact(h_ft);
    const double psf_per_psi = 144.0;  // in^2 per ft^2
    EXPECT_NEAR(s.temperature_r / Number(row[1]), 1.0, kDymosRelTolerance) << h_ft;
    EXPECT_NEAR(s.pressure_psf / psf_per_psi / Number(row[2]), 1.0, kDymosRelTolerance) << h_ft;
    EXPECT_NEAR(s.density_slug_ft3 / Number(row[3]), 1.0, kDymosDensityRelTolerance) << h_ft;
    EXPECT_NEAR(s.speed_of_sound_ft_s / Number(row[4]), 1.0, kDymosRelTolerance) << h_ft;
  }
  EXPECT_EQ(found, static_cast<int>(sample_ft.size()));
}

TEST(Atmosphere, SplinesPassThroughTheTabulatedGrid) {
  const Atmosphere& atmosphere = Atmosphere::Standard1976();
  const CubicSpline& ln_rho = atmosphere.ln_density_spline();
  ASSERT_EQ(ln_rho.x().size(), 111u);
  EXPECT_EQ(ln_rho.x().front(), -5000.0);
  EXPECT_EQ(ln_rho.x().back(), 105000.0);
  for (double h_ft = -5000.0; h_ft <= 105000.0; h_ft += 1000.0) {
    const AtmosphereSample s = Atmosphere::Exact(h_ft);
    EXPECT_NEAR(atmosphere.LnDensity(h_ft), std::log(s.density_slug_ft3), kKnotTolerance) << h_ft;
    EXPECT_NEAR(atmosphere.SpeedOfSound(h_ft), s.speed_of_sound_ft_s, kKnotTolerance * 1e3) << h_ft;
  }
}

TEST(Atmosphere, SplinesStayCloseToExactFormulas) {
  const Atmosphere& atmosphere = Atmosphere::Standard1976();
  double max_ln_rho = 0.0, max_a = 0.0;
  for (double h_ft = -5000.0; h_ft <= 105000.0; h_ft += 10.0) {
    const AtmosphereSample s = Atmosphere::Exact(h_ft);
    const double e_ln_rho = std::abs(atmosphere.LnDensity(h_ft) - std::log(s.density_slug_ft3));
    const double e_a = std::abs(atmosphere.SpeedOfSound(h_ft) - s.speed_of_sound_ft_s);
    max_ln_rho = std::max(max_ln_rho, e_ln_rho);
    max_a = std::max(max_a, e_a);
    EXPECT_LT(e_ln_rho, kSplineLnDensityTolerance) << h_ft;
    EXPECT_LT(e_a, kSplineSpeedOfSoundTolerance_ft_s) << h_ft;
    if (DistanceToLayerBoundary(h_ft) >= kFarFromBoundary_ft) {
      EXPECT_LT(e_ln_rho, kFarSplineLnDensityTolerance) << h_ft;
      EXPECT_LT(e_a, kFarSplineSpeedOfSoundTolerance_ft_s) << h_ft;
    }
  }
  // The splines do smooth the tropopause kink (they are not the raw formulas).
  EXPECT_GT(max_a, 0.1 * kSplineSpeedOfSoundTolerance_ft_s);
  EXPECT_GT(max_ln_rho, 0.1 * kSplineLnDensityTolerance);
}

TEST(Atmosphere, SplinesMatchUsTableToPrintedPrecisionAwayFromLayerBoundaries) {
  const Atmosphere& atmosphere = Atmosphere::Standard1976();
  for (const auto& row : ReadCsv("data/f4/atmosphere_us1976_us.csv")) {
    const double h_ft = GeopotentialFromGeometricFt(Number(row[0]));
    const double rho = std::exp(atmosphere.LnDensity(h_ft));
    const double a = atmosphere.SpeedOfSound(h_ft);
    if (DistanceToLayerBoundary(h_ft) < kNearBoundary_ft) {
      EXPECT_NEAR(std::log(rho / Number(row[1])), 0.0,
                  kSplineLnDensityTolerance + HalfUnitInLastPlace(row[1]) / Number(row[1]))
          << row[0];
      EXPECT_NEAR(a, Number(row[2]),
                  kSplineSpeedOfSoundTolerance_ft_s + HalfUnitInLastPlace(row[2]))
          << row[0];
    } else {
      ExpectMatchesPrinted(rho, row[1], "spline rho at " + row[0] + " ft");
      ExpectMatchesPrinted(a, row[2], "spline a at " + row[0] + " ft");
    }
  }
}

// The limit from the left at `knot` of the `order`-th derivative: the Taylor
// series of the left interval's cubic from knot - kLeftOffset_ft, which is
// exact for a cubic.
double LeftLimit(const CubicSpline& s, double knot, int order) {
  const double x = knot - kLeftOffset_ft;
  double sum = 0.0, factor = 1.0;
  for (int j = 0; order + j <= 3; ++j) {
    sum += factor * s.Derivative(x, order + j);
    factor *= kLeftOffset_ft / (j + 1);
  }
  return sum;
}

TEST(Atmosphere, SplinesAreC2) {
  const Atmosphere& atmosphere = Atmosphere::Standard1976();
  for (const CubicSpline* s :
       {&atmosphere.ln_density_spline(), &atmosphere.speed_of_sound_spline()}) {
    for (int order = 0; order <= 2; ++order) {
      double scale = 0.0;
      for (double knot : s->x()) scale = std::max(scale, std::abs(s->Derivative(knot, order)));
      ASSERT_GT(scale, 0.0);
      for (size_t k = 1; k < s->x().size(); ++k) {
        const double knot = s->x()[k];
        EXPECT_NEAR(LeftLimit(*s, knot, order), s->Derivative(knot, order), kJumpTolerance * scale)
            << "knot " << knot << " ft, order " << order;
      }
    }
    // The third derivative does jump (the splines are C2, not C3).
    const double knot = kLayerBoundariesFt[0] - std::fmod(kLayerBoundariesFt[0], 1000.0);
    EXPECT_GT(std::abs(LeftLimit(*s, knot, 3) - s->Derivative(knot, 3)), 0.0);
  }
}

TEST(Atmosphere, SplineSecondDerivativeIsContinuousAtTheTropopause) {
  // The exact a(h) has a slope jump at 36089 ft; the spline has none, and its
  // second derivative has no jump either (checked through Ad2, as the
  // dynamics use it).
  const Atmosphere& atmosphere = Atmosphere::Standard1976();
  const double tropopause_ft = kLayerBoundariesFt[0];
  auto second = [&](double h_ft) {
    Ad1Vec6 d;
    for (int k = 0; k < 6; ++k) d(k) = Ad1(k == 1 ? 1.0 : 0.0, Vec6::Zero());
    const Ad2 h(Ad1(h_ft, 6, 1), d);
    const Ad2 a = atmosphere.SpeedOfSound(h);
    const Ad2 ln_rho = atmosphere.LnDensity(h);
    return std::make_pair(a.derivatives()(1).derivatives()(1),
                          ln_rho.derivatives()(1).derivatives()(1));
  };
  const double dh = 1e-3;
  for (double h_ft : {tropopause_ft, 36000.0, 37000.0}) {
    const auto below = second(h_ft - dh), above = second(h_ft + dh);
    EXPECT_NEAR(below.first, above.first, 1e-9) << h_ft;
    EXPECT_NEAR(below.second, above.second, 1e-12) << h_ft;
  }
  // The exact slope does jump there (what the spline removes).
  const double e = 1.0;
  const double slope_below = (Atmosphere::Exact(tropopause_ft - e).speed_of_sound_ft_s -
                              Atmosphere::Exact(tropopause_ft - 2 * e).speed_of_sound_ft_s) /
                             e;
  const double slope_above = (Atmosphere::Exact(tropopause_ft + 2 * e).speed_of_sound_ft_s -
                              Atmosphere::Exact(tropopause_ft + e).speed_of_sound_ft_s) /
                             e;
  EXPECT_LT(slope_below, -1e-3);
  EXPECT_NEAR(slope_above, 0.0, 1e-12);
}

TEST(Atmosphere, SplinesExtrapolateLinearlyOutsideTheTable) {
  const Atmosphere& atmosphere = Atmosphere::Standard1976();
  const CubicSpline& a = atmosphere.speed_of_sound_spline();
  for (double h_ft : {-6000.0, -16000.0, 110000.0}) {
    const double edge = h_ft < 0.0 ? -5000.0 : 105000.0;
    EXPECT_NEAR(atmosphere.SpeedOfSound(h_ft),
                atmosphere.SpeedOfSound(edge) + (h_ft - edge) * a.Derivative(edge, 1), 1e-9)
        << h_ft;
  }
}

TEST(Atmosphere, Standard1976IsOneInstanceAcrossThreads) {
  std::vector<const Atmosphere*> seen(4, nullptr);
  std::vector<std::thread> threads;
  for (size_t i = 0; i < seen.size(); ++i) {
    threads.emplace_back([&seen, i] { seen[i] = &Atmosphere::Standard1976(); });
  }
  for (std::thread& t : threads) t.join();
  for (const Atmosphere* p : seen) EXPECT_EQ(p, &Atmosphere::Standard1976());
}

}  // namespace
}  // namespace gtgen::core
