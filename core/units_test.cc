#include "core/units.h"

#include <cmath>

#include "gtest/gtest.h"

namespace gtgen::core {
namespace {

// A conversion and its inverse, applied in turn: a few roundings.
constexpr double kRoundTripTolerance = 4e-16;  // relative
// Against reference values computed independently from the definitions
// (1 ft = 0.3048 m, 1 lbm = 0.45359237 kg, g0 = 9.80665 m/s^2), 14 digits.
constexpr double kReferenceTolerance = 1e-12;  // relative

const double kSamples[] = {1.0, -3.5, 1e-7, 42000.0, 6.02214076e23, 0.3048};

// x -> x * to -> (x * to) * back must give x back.
void ExpectRoundTrips(double to, double back, const char* name) {
  for (double x : kSamples) {
    EXPECT_NEAR(x * to * back, x, kRoundTripTolerance * std::abs(x)) << name << " x = " << x;
    EXPECT_NEAR(x * back * to, x, kRoundTripTolerance * std::abs(x)) << name << " x = " << x;
  }
}

void ExpectRelNear(double value, double reference, const char* name) {
  EXPECT_NEAR(value / reference, 1.0, kReferenceTolerance) << name;
}

TEST(Units, LengthRoundTrips) {
  ExpectRoundTrips(kFtPerM, kMPerFt, "ft <-> m");
  EXPECT_EQ(kMPerFt, 0.3048);
  ExpectRelNear(1000.0 * kFtPerM, 3280.8398950131, "1 km in ft");
}

TEST(Units, AngleRoundTrips) {
  ExpectRoundTrips(kRadPerDeg, kDegPerRad, "rad <-> deg");
  EXPECT_NEAR(180.0 * kRadPerDeg, kPi, 1e-15);
  EXPECT_NEAR(kPi, std::acos(-1.0), 1e-15);
}

TEST(Units, TemperatureRoundTrips) {
  ExpectRoundTrips(kKelvinPerRankine, kRankinePerKelvin, "K <-> R");
  EXPECT_NEAR(288.15 * kRankinePerKelvin, 518.67, 1e-12);
}

TEST(Units, ForceAndMassRoundTrip) {
  ExpectRoundTrips(kNPerLbf, kLbfPerN, "N <-> lbf");
  ExpectRoundTrips(kKgPerSlug, kSlugPerKg, "kg <-> slug");
  ExpectRelNear(kNPerLbf, 4.4482216152605, "1 lbf in N");
  ExpectRelNear(kLbfPerN, 0.22480894309971, "1 N in lbf");
  ExpectRelNear(kKgPerSlug, 14.593902937206, "1 slug in kg");
}

TEST(Units, PressureRoundTrips) {
  ExpectRoundTrips(kPaPerPsf, kPsfPerPa, "Pa <-> psf");
  ExpectRelNear(kPaPerPsf, 47.880258980336, "1 psf in Pa");
  ExpectRelNear(101325.0 * kPsfPerPa, 2116.2166236739, "standard sea-level pressure in psf");
}

TEST(Units, DensityRoundTrips) {
  ExpectRoundTrips(kKgPerM3PerSlugPerFt3, kSlugPerFt3PerKgPerM3, "kg/m^3 <-> slug/ft^3");
  ExpectRelNear(kSlugPerFt3PerKgPerM3, 0.0019403203319797, "1 kg/m^3 in slug/ft^3");
  ExpectRelNear(kKgPerM3PerSlugPerFt3, 515.37881839320, "1 slug/ft^3 in kg/m^3");
}

TEST(Units, DerivedFactorsAreConsistent) {
  // 1 lbf = 1 slug ft/s^2; 1 slug = g0 lbm with g0 in ft/s^2.
  EXPECT_NEAR(kKgPerSlug * kMPerFt, kNPerLbf, 1e-15 * kNPerLbf);
  EXPECT_NEAR(kKgPerSlug / kKgPerLbm, kStandardGravityMPerS2 * kFtPerM, 1e-12);
  // The project's g [ft/s^2] (DESIGN.md §1) is the standard gravity to 5 digits.
  EXPECT_NEAR(kGravityFtPerS2, kStandardGravityMPerS2 * kFtPerM, 1e-4);
  // Density = pressure / (specific energy): psf / (ft^2/s^2) = slug/ft^3.
  EXPECT_NEAR(kPaPerPsf / (kMPerFt * kMPerFt), kKgPerM3PerSlugPerFt3,
              1e-15 * kKgPerM3PerSlugPerFt3);
}

}  // namespace
}  // namespace gtgen::core
