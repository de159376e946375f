// Golden files: every table the project makes, compared with the documents
// written by the code before the generic-core restructuring (tests/data/golden,
// generated at 7c418a3 with the commands in tests/data/golden/README.md).
//
// Gain tables (gtgen local): every number of the table document within
// kTableRelTol relative (1e-12, the bound for operation-order changes;
// bit-identical is the expectation), every string and boolean equal, except
// the wall-clock fields named in kTimingKeys. The minimum-time climbs
// (gtgen climb): the solution's scalars within kClimbRelTol (1e-9 relative).
#include <cmath>
#include <fstream>
#include <set>
#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "core/aircraft.h"
#include "core/climb.h"
#include "core/neighbor_solve.h"
#include "core/nominal_solve.h"
#include "core/problem_options.h"
#include "core/result_json.h"
#include "core/run_local.h"
#include "core/table_reduction.h"

namespace gtgen {
namespace {

constexpr double kTableRelTol = 1e-12;
constexpr double kClimbRelTol = 1e-9;
// Wall-clock times: the only fields that differ from run to run.
const std::set<std::string> kTimingKeys = {"wall_s"};

nlohmann::json ReadGolden(const std::string& name) {
  std::ifstream in(std::string(GTGEN_SOURCE_DIR) + "/tests/data/golden/" + name);
  EXPECT_TRUE(in.good()) << name;
  return nlohmann::json::parse(in);
}

bool NumbersAgree(double a, double b, double rel_tol) {
  if (a == b) return true;
  return std::abs(a - b) <= rel_tol * std::max(std::abs(a), std::abs(b));
}

// Recursive comparison; each difference is reported with its JSON path.
void ExpectSameDocument(const nlohmann::json& got, const nlohmann::json& want,
                        const std::string& path, double rel_tol, int* differences) {
  if (*differences > 20) return;  // enough to see what went wrong
  if (want.is_number() && got.is_number()) {
    if (!NumbersAgree(got.get<double>(), want.get<double>(), rel_tol)) {
      ++*differences;
      ADD_FAILURE() << path << ": " << got.get<double>() << " != golden " << want.get<double>();
    }
    return;
  }
  if (want.type() != got.type()) {
    ++*differences;
    ADD_FAILURE() << path << ": type " << got.type_name() << " != golden " << want.type_name();
    return;
  }
  if (want.is_object()) {
    for (auto it = want.begin(); it != want.end(); ++it) {
      if (kTimingKeys.count(it.key())) continue;
      if (!got.contains(it.key())) {
        ++*differences;
        ADD_FAILURE() << path << "/" << it.key() << ": missing";
        continue;
      }
      ExpectSameDocument(got.at(it.key()), it.value(), path + "/" + it.key(), rel_tol,
                         differences);
    }
    return;
  }
  if (want.is_array()) {
    if (want.size() != got.size()) {
      ++*differences;
      ADD_FAILURE() << path << ": " << got.size() << " elements != golden " << want.size();
      return;
    }
    for (size_t i = 0; i < want.size(); ++i) {
      ExpectSameDocument(got[i], want[i], path + "/" + std::to_string(i), rel_tol, differences);
    }
    return;
  }
  if (want != got) {
    ++*differences;
    ADD_FAILURE() << path << ": " << got.dump() << " != golden " << want.dump();
  }
}

// The table of the golden file's aircraft and options, made again.
void ExpectTableMatchesGolden(const std::string& file, int threads) {
  const nlohmann::json golden = ReadGolden(file);
  auto aircraft = core::Aircraft::Load(golden.at("aircraft").at("name").get<std::string>());
  ASSERT_TRUE(aircraft.ok()) << aircraft.status();
  auto options = core::ProblemOptionsFromJson(golden.at("options"));
  ASSERT_TRUE(options.ok()) << options.status();
  auto table = core::RunLocal(*aircraft, *options, threads);
  ASSERT_TRUE(table.ok()) << table.status();
  int differences = 0;
  ExpectSameDocument(table->ToJson(), golden, file, kTableRelTol, &differences);
  EXPECT_EQ(differences, 0);
}

TEST(GoldenTables, F4DefaultTableIsUnchanged) { ExpectTableMatchesGolden("f4_grid40.json", 2); }

TEST(GoldenTables, F4VariableMassTableIsUnchanged) {
  ExpectTableMatchesGolden("f4_variable_mass_grid8.json", 2);
}

TEST(GoldenTables, SeedInterceptorTableIsUnchanged) {
  ExpectTableMatchesGolden("seed_interceptor_grid8.json", 2);
}

void ExpectClimbMatchesGolden(const std::string& file) {
  const nlohmann::json golden = ReadGolden(file);
  auto aircraft = core::Aircraft::Load("f4");
  ASSERT_TRUE(aircraft.ok()) << aircraft.status();
  core::ClimbProblem p = core::BrysonMinTimeClimb();
  p.initial_weight_lbf = aircraft->weight_lbf();
  p.variable_mass = golden.at("problem").at("variable_mass").get<bool>();
  p.terrain_arc = golden.at("problem").at("terrain_arc").get<bool>();
  auto r = core::SolveMinTimeClimb(*aircraft, p);
  ASSERT_TRUE(r.ok()) << r.status();
  ASSERT_TRUE(r->converged) << r->message;
  const struct {
    const char* name;
    double got, want;
  } checks[] = {
      {"final_time_s", r->final_time_s, golden.at("final_time_s").get<double>()},
      {"terrain_run_s", r->terrain_run_s, golden.at("terrain_run_s").get<double>()},
      {"final_weight_lbf", r->final_weight_lbf, golden.at("final_weight_lbf").get<double>()},
      {"energy_state_time_s", r->energy_state_time_s,
       golden.at("energy_state_time_s").get<double>()},
      {"guess_time_s", r->guess_time_s, golden.at("guess_time_s").get<double>()},
      {"dtf_dv0_s_per_ft_s", r->initial_lambda_speed,
       golden.at("sensitivities").at("dtf_dv0_s_per_ft_s").get<double>()},
      {"dtf_dw0_s_per_lbf", r->initial_lambda_weight,
       golden.at("sensitivities").at("dtf_dw0_s_per_lbf").get<double>()},
      {"max_mach", r->max_mach, golden.at("checks").at("max_mach").get<double>()},
  };
  for (const auto& c : checks) {
    EXPECT_TRUE(NumbersAgree(c.got, c.want, kClimbRelTol))
        << file << ": " << c.name << " " << c.got << " != golden " << c.want << " (relative "
        << std::abs(c.got - c.want) / std::abs(c.want) << ")";
  }
  const nlohmann::json& effects = golden.at("model_effects_first_order");
  ASSERT_EQ(r->model_effects.size(), effects.size());
  for (size_t i = 0; i < effects.size(); ++i) {
    EXPECT_TRUE(NumbersAgree(r->model_effects[i].second,
                             effects[i].at("delta_final_time_s").get<double>(), 1e-6))
        << r->model_effects[i].first;
  }
}

TEST(GoldenClimbs, F4MinimumTimeClimbIsUnchanged) {
  ExpectClimbMatchesGolden("climb_f4_variable_mass.json");
}

TEST(GoldenClimbs, F4ConstantMassMinimumTimeClimbIsUnchanged) {
  ExpectClimbMatchesGolden("climb_f4_constant_mass.json");
}

}  // namespace
}  // namespace gtgen
