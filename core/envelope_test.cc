// Tests of the energy-state results (core/envelope.h) on the built-in aircraft:
// the dash point (T = D in level flight, stationary in altitude at fixed speed,
// the fastest point of the level-flight envelope, its equilibrium costates),
// the level-flight envelope and the energy-climb schedule.
#include "core/envelope.h"

#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "core/aircraft.h"
#include "core/atmosphere.h"
#include "core/units.h"
#include "gtest/gtest.h"

namespace gtgen::core {
namespace {

// |T - D| at the dash point relative to the weight: the header's Newton
// convergence level (1e-10 relative).
constexpr double kDashExcessThrustTolerance = 1e-10;
// Central-difference step in altitude for d(T - D)/dh at fixed V [ft]: the
// quotient's truncation error is ~1.5e-8 lbf/ft per ft^2 of step (the F-4's
// third derivative is ~9e-8 lbf/ft^3), its rounding ~1e-11 lbf/ft.
constexpr double kAltitudeStep_ft = 1.0;
// d(T - D)/dh * kAltitudeReference_ft / W at the dash point: the Newton stops
// when its altitude step is < 1e-7 ft (curvature ~1e-4 lbf/ft^2, so the true
// slope is ~1e-11 lbf/ft); the 1-ft quotient adds ~4e-9 in these units.
constexpr double kAltitudeReference_ft = 1e4;
constexpr double kStationarityTolerance = 1e-7;
// Altitude offset of the second difference showing T - D has a maximum in h.
constexpr double kCurvatureOffset_ft = 500.0;
// Altitudes of the envelope scan (terrain to the top of the thrust data).
constexpr int kEnvelopeSamples = 281;
// No envelope speed may exceed the dash speed by more than this (relative):
// bisection (1e-11) and dash Newton (1e-10) accuracy.
constexpr double kMaxSpeedTolerance = 1e-9;
// The best scanned speed lies within this of the dash speed (relative): the
// scan passes within ~130 ft of the dash altitude, where V(h) is ~1e-5 lower.
constexpr double kScanNearDashTolerance = 1e-4;
// |T - D| at an envelope's maximum speed relative to the weight (bisection to
// 1e-11 in V times dD/dV ~ 20 lbf/(ft/s)).
constexpr double kEnvelopeExcessThrustTolerance = 1e-7;
// Relative speed offset above the envelope's maximum at which T - D < 0.
constexpr double kAboveMaxSpeedOffset = 1e-6;
// Coverage check: altitudes every kCoverageAltitudeStep_ft, Mach every
// kCoverageMachStep up to the end of the C_D0 table (no extrapolated drag).
constexpr double kCoverageAltitudeStep_ft = 2500.0;
constexpr double kCoverageMachStep = 0.01;
// Altitude offset of the energy-climb optimality check at fixed energy [ft].
constexpr double kClimbAltitudeOffset_ft = 500.0;
// P_s and speed recomputed from a schedule point: the same formulas, rounding.
constexpr double kRecomputeTolerance = 1e-9;
// Energy-climb schedule sampled from this energy to the dash energy [ft].
constexpr double kClimbMinEnergy_ft = 5000.0;
constexpr int kClimbPoints = 25;
// The interceptor's Mach fairing is at 2.4; its dash must lie below this.
constexpr double kInterceptorMachBound = 2.45;
// A level-flight point of the interceptor with T > D (~4100 lbf to spare):
// 2200 ft/s at 36000 ft, Mach 2.27.
constexpr double kInterceptorFastLevelSpeed_ft_s = 2200.0;
constexpr double kInterceptorFastLevelAltitude_ft = 36000.0;

const Aircraft& LoadAircraft(const std::string& name) {
  static const Aircraft* f4 = new Aircraft(*Aircraft::Load("f4"));
  static const Aircraft* seed = new Aircraft(*Aircraft::Load("seed-interceptor"));
  return name == "f4" ? *f4 : *seed;
}

std::string AircraftTestName(const ::testing::TestParamInfo<std::string>& info) {
  return info.param == "f4" ? "F4" : "SeedInterceptor";
}

class Envelope : public ::testing::TestWithParam<std::string> {
 protected:
  void SetUp() override { aircraft_ = &LoadAircraft(GetParam()); }
  // The dash point, or a fatal failure naming the aircraft.
  void FindDash(DashPoint* out) {
    const absl::StatusOr<DashPoint> dash = FindDashPoint(*aircraft_);
    ASSERT_TRUE(dash.ok()) << GetParam() << ": " << dash.status();
    *out = *dash;
  }
  const Aircraft* aircraft_ = nullptr;
};

TEST_P(Envelope, DashPointHasThrustEqualToDragInLevelFlight) {
  DashPoint dash;
  ASSERT_NO_FATAL_FAILURE(FindDash(&dash));
  const double w = aircraft_->weight_lbf();
  EXPECT_LE(std::abs(LevelExcessThrustLbf(*aircraft_, dash.speed_ft_s, dash.altitude_ft)) / w,
            kDashExcessThrustTolerance);
  EXPECT_NEAR(SpecificExcessPowerFtS(*aircraft_, dash.speed_ft_s, dash.altitude_ft), 0.0,
              kDashExcessThrustTolerance * dash.speed_ft_s);
}

TEST_P(Envelope, DashPointExcessThrustIsStationaryAndMaximalInAltitudeAtFixedSpeed) {
  DashPoint dash;
  ASSERT_NO_FATAL_FAILURE(FindDash(&dash));
  const double w = aircraft_->weight_lbf();
  auto excess = [&](double h) { return LevelExcessThrustLbf(*aircraft_, dash.speed_ft_s, h); };
  const double slope = (excess(dash.altitude_ft + kAltitudeStep_ft) -
                        excess(dash.altitude_ft - kAltitudeStep_ft)) /
                       (2.0 * kAltitudeStep_ft);
  EXPECT_LE(std::abs(slope) * kAltitudeReference_ft / w, kStationarityTolerance)
      << "d(T - D)/dh = " << slope << " lbf/ft";
  // A maximum in h: T - D < 0 on both sides, so no altitude flies faster.
  EXPECT_LT(excess(dash.altitude_ft + kCurvatureOffset_ft), 0.0);
  EXPECT_LT(excess(dash.altitude_ft - kCurvatureOffset_ft), 0.0);
}

TEST_P(Envelope, DashSpeedIsTheMaximumLevelFlightSpeedOverAltitude) {
  DashPoint dash;
  ASSERT_NO_FATAL_FAILURE(FindDash(&dash));
  const std::vector<EnvelopeSample> env = LevelFlightEnvelope(*aircraft_, kEnvelopeSamples);
  ASSERT_FALSE(env.empty());
  double best = 0.0, best_h = 0.0;
  for (const EnvelopeSample& s : env) {
    EXPECT_LE(s.max_speed_ft_s, dash.speed_ft_s * (1.0 + kMaxSpeedTolerance))
        << "altitude " << s.altitude_ft << " ft";
    if (s.max_speed_ft_s > best) {
      best = s.max_speed_ft_s;
      best_h = s.altitude_ft;
    }
  }
  EXPECT_GE(best, dash.speed_ft_s * (1.0 - kScanNearDashTolerance))
      << "fastest scanned altitude " << best_h << " ft, dash altitude " << dash.altitude_ft;
}

TEST_P(Envelope, DashPointQuantitiesAreConsistent) {
  DashPoint dash;
  ASSERT_NO_FATAL_FAILURE(FindDash(&dash));
  const Atmosphere& atm = Atmosphere::Standard1976();
  const double v = dash.speed_ft_s, h = dash.altitude_ft;
  EXPECT_NEAR(dash.energy_ft, h + v * v / (2.0 * kGravityFtPerS2),
              kRecomputeTolerance * dash.energy_ft);
  EXPECT_NEAR(dash.mach, v / atm.SpeedOfSound(h), kRecomputeTolerance * dash.mach);
  const double q = 0.5 * std::exp(atm.LnDensity(h)) * v * v;
  EXPECT_NEAR(dash.cl, aircraft_->weight_lbf() / (q * aircraft_->wing_area_ft2()),
              kRecomputeTolerance * dash.cl);
  EXPECT_GE(h, aircraft_->limits().terrain_altitude_ft);
  EXPECT_GT(dash.newton_iterations, 0);
}

TEST_P(Envelope, DashCostatesHaveNegativeLambdaEAndZeroLambdaH) {
  DashPoint dash;
  ASSERT_NO_FATAL_FAILURE(FindDash(&dash));
  EXPECT_LT(dash.lambda_e, 0.0);
  EXPECT_EQ(dash.lambda_h, 0.0);
  // C_L = lambda_gamma g / (2 K lambda_E V^2) > 0 needs lambda_gamma < 0.
  EXPECT_LT(dash.lambda_gamma, 0.0);
}

TEST_P(Envelope, LevelFlightEnvelopeMinSpeedIsBelowMaxSpeedAndMaxSpeedHasTEqualD) {
  const std::vector<EnvelopeSample> env = LevelFlightEnvelope(*aircraft_, kEnvelopeSamples);
  ASSERT_FALSE(env.empty());
  const double w = aircraft_->weight_lbf();
  for (size_t i = 0; i < env.size(); ++i) {
    const EnvelopeSample& s = env[i];
    EXPECT_GT(s.min_speed_ft_s, 0.0) << "altitude " << s.altitude_ft;
    EXPECT_LE(s.min_speed_ft_s, s.max_speed_ft_s) << "altitude " << s.altitude_ft;
    EXPECT_LE(std::abs(LevelExcessThrustLbf(*aircraft_, s.max_speed_ft_s, s.altitude_ft)) / w,
              kEnvelopeExcessThrustTolerance)
        << "altitude " << s.altitude_ft;
    EXPECT_LT(LevelExcessThrustLbf(*aircraft_, s.max_speed_ft_s * (1.0 + kAboveMaxSpeedOffset),
                                   s.altitude_ft),
              0.0)
        << "altitude " << s.altitude_ft;
    if (i > 0) {
      EXPECT_GT(s.altitude_ft, env[i - 1].altitude_ft);
    }
  }
}

// Every altitude at which some admissible level-flight speed (C_L = W/(q S) <=
// C_Lmax, Mach within the aerodynamic data) has T > D belongs to the envelope.
TEST_P(Envelope, LevelFlightEnvelopeCoversEveryAltitudeWithPositiveExcessThrust) {
  const std::vector<EnvelopeSample> env = LevelFlightEnvelope(*aircraft_, kEnvelopeSamples);
  const Atmosphere& atm = Atmosphere::Standard1976();
  const double h_lo = aircraft_->limits().terrain_altitude_ft;
  const double h_hi = aircraft_->thrust_lattice().y().back();
  const double spacing = (h_hi - h_lo) / (kEnvelopeSamples - 1);
  const double mach_top = aircraft_->cd0_spline().x().back();
  for (double h = h_lo; h <= h_hi; h += kCoverageAltitudeStep_ft) {
    const double a = atm.SpeedOfSound(h), rho = std::exp(atm.LnDensity(h));
    double fastest = -1.0;  // fastest admissible speed with T > D found at h
    for (double mach = kCoverageMachStep; mach <= mach_top; mach += kCoverageMachStep) {
      const double v = mach * a;
      const double cl = aircraft_->weight_lbf() / (0.5 * rho * v * v * aircraft_->wing_area_ft2());
      if (cl <= aircraft_->ClMax(mach) && LevelExcessThrustLbf(*aircraft_, v, h) > 0.0) {
        fastest = v;
      }
    }
    if (fastest < 0.0) continue;
    const auto nearest = std::min_element(
        env.begin(), env.end(), [h](const EnvelopeSample& x, const EnvelopeSample& y) {
          return std::abs(x.altitude_ft - h) < std::abs(y.altitude_ft - h);
        });
    ASSERT_NE(nearest, env.end()) << "empty envelope";
    EXPECT_LE(std::abs(nearest->altitude_ft - h), spacing)
        << "level flight at " << h << " ft, " << fastest << " ft/s has T > D, but the nearest "
        << "envelope sample is at " << nearest->altitude_ft << " ft";
  }
}

TEST_P(Envelope, LevelFlightEnvelopeReachesAboveTheDashAltitude) {
  DashPoint dash;
  ASSERT_NO_FATAL_FAILURE(FindDash(&dash));
  const std::vector<EnvelopeSample> env = LevelFlightEnvelope(*aircraft_, kEnvelopeSamples);
  ASSERT_FALSE(env.empty());
  EXPECT_LE(env.front().altitude_ft, dash.altitude_ft);
  EXPECT_GE(env.back().altitude_ft, dash.altitude_ft);
}

TEST_P(Envelope, EnergyClimbScheduleMaximizesSpecificExcessPowerAtFixedEnergy) {
  DashPoint dash;
  ASSERT_NO_FATAL_FAILURE(FindDash(&dash));
  const std::vector<EnergyClimbPoint> sched =
      EnergyClimbSchedule(*aircraft_, kClimbMinEnergy_ft, dash.energy_ft, kClimbPoints);
  ASSERT_EQ(static_cast<int>(sched.size()), kClimbPoints);
  const double terrain = aircraft_->limits().terrain_altitude_ft;
  const Atmosphere& atm = Atmosphere::Standard1976();
  for (const EnergyClimbPoint& p : sched) {
    SCOPED_TRACE(::testing::Message() << "E = " << p.energy_ft << " ft, h = " << p.altitude_ft);
    const double e = p.energy_ft;
    auto ps = [&](double h) {
      return SpecificExcessPowerFtS(*aircraft_, std::sqrt(2.0 * kGravityFtPerS2 * (e - h)), h);
    };
    EXPECT_NEAR(p.altitude_ft + p.speed_ft_s * p.speed_ft_s / (2.0 * kGravityFtPerS2), e,
                kRecomputeTolerance * e);
    EXPECT_NEAR(p.mach, p.speed_ft_s / atm.SpeedOfSound(p.altitude_ft),
                kRecomputeTolerance * p.mach);
    EXPECT_NEAR(p.specific_excess_power_ft_s, ps(p.altitude_ft),
                kRecomputeTolerance * std::abs(p.specific_excess_power_ft_s));
    EXPECT_GE(p.altitude_ft, terrain);
    EXPECT_LT(ps(p.altitude_ft + kClimbAltitudeOffset_ft), p.specific_excess_power_ft_s);
    if (p.altitude_ft - kClimbAltitudeOffset_ft >= terrain) {
      EXPECT_LT(ps(p.altitude_ft - kClimbAltitudeOffset_ft), p.specific_excess_power_ft_s);
    }
  }
}

INSTANTIATE_TEST_SUITE_P(Aircraft, Envelope, ::testing::Values("f4", "seed-interceptor"),
                         AircraftTestName);

TEST(SeedInterceptorEnvelope, DashPointExistsBelowTheMach24Fairing) {
  const Aircraft& aircraft = LoadAircraft("seed-interceptor");
  const absl::StatusOr<DashPoint> dash = FindDashPoint(aircraft);
  ASSERT_TRUE(dash.ok()) << dash.status();
  EXPECT_LT(dash->mach, kInterceptorMachBound);
  // Level flight with T > D exists at kInterceptorFastLevel (Mach ~2.27), so
  // the dash is at least that fast.
  ASSERT_GT(LevelExcessThrustLbf(aircraft, kInterceptorFastLevelSpeed_ft_s,
                                 kInterceptorFastLevelAltitude_ft),
            0.0);
  EXPECT_GT(dash->speed_ft_s, kInterceptorFastLevelSpeed_ft_s);
}

}  // namespace
}  // namespace gtgen::core
