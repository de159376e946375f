// The in-process commands of gtgen: local, envelope, simulate.
#include <cstdio>
#include <fstream>
#include <iostream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "absl/strings/str_cat.h"
#include "client/commands.h"
#include "client/flags.h"
#include "core/aircraft.h"
#include "core/envelope.h"

namespace gtgen::client {

namespace {

int Fail(const absl::Status& status) {
  std::cerr << "gtgen: " << status.message() << "\n";
  return 1;
}

}  // namespace

int RunEnvelope(const std::vector<std::string>& args) {
  auto flags = Flags::Parse(args, {"aircraft", "samples"}, {"json"});
  if (!flags.ok()) return Fail(flags.status());
  auto aircraft = core::Aircraft::Load(flags->Get("aircraft").value_or("f4"));
  if (!aircraft.ok()) return Fail(aircraft.status());
  auto samples = flags->GetInt("samples", 40);
  if (!samples.ok()) return Fail(samples.status());
  auto dash = core::FindDashPoint(*aircraft);
  if (!dash.ok()) return Fail(dash.status());
  nlohmann::json out;
  out["aircraft"] = aircraft->name();
  out["dash"] = {{"energy_ft", dash->energy_ft},     {"altitude_ft", dash->altitude_ft},
                 {"speed_ft_s", dash->speed_ft_s},   {"mach", dash->mach},
                 {"cl", dash->cl},                   {"lambda_e", dash->lambda_e},
                 {"lambda_h", dash->lambda_h},       {"lambda_gamma", dash->lambda_gamma},
                 {"newton_iterations", dash->newton_iterations}};
  nlohmann::json env = nlohmann::json::array();
  for (const auto& s : core::LevelFlightEnvelope(*aircraft, *samples)) {
    env.push_back({{"altitude_ft", s.altitude_ft},
                   {"min_speed_ft_s", s.min_speed_ft_s},
                   {"max_speed_ft_s", s.max_speed_ft_s}});
  }
  out["envelope"] = env;
  nlohmann::json climb = nlohmann::json::array();
  const double e_lo = aircraft->limits().terrain_altitude_ft + 2000.0;
  for (const auto& p : core::EnergyClimbSchedule(*aircraft, e_lo, dash->energy_ft, *samples)) {
    climb.push_back({{"energy_ft", p.energy_ft},
                     {"altitude_ft", p.altitude_ft},
                     {"speed_ft_s", p.speed_ft_s},
                     {"mach", p.mach},
                     {"specific_excess_power_ft_s", p.specific_excess_power_ft_s}});
  }
  out["energy_climb"] = climb;
  if (flags->Has("json")) {
    std::cout << out.dump(2) << "\n";
  } else {
    std::printf("dash point: E = %.1f ft, h = %.1f ft, V = %.2f ft/s, M = %.4f\n",
                dash->energy_ft, dash->altitude_ft, dash->speed_ft_s, dash->mach);
  }
  return 0;
}

int RunLocal(const std::vector<std::string>&) {
  std::cerr << "gtgen local: not built yet\n";
  return 1;
}

int RunSimulate(const std::vector<std::string>&) {
  std::cerr << "gtgen simulate: not built yet\n";
  return 1;
}

}  // namespace gtgen::client
