// gtgen climb: the minimum-time climb (Bryson's F-4 problem by default) by
// indirect multiple shooting with free final time (core/climb.h).
#include <cstdlib>
#include <iostream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "client/commands.h"
#include "client/flags.h"
#include "common/cli.h"
#include "core/aircraft.h"
#include "core/climb.h"
#include "core/result_json.h"
#include "core/units.h"

namespace gtgen::client {

namespace {

struct ClimbFlags {
  bool min_time = false;
  std::string aircraft;
  core::ClimbProblem problem = core::BrysonMinTimeClimb();
  bool initial_weight_given = false;
  bool constant_mass = false;
  bool no_terrain_arc = false;
  core::ClimbOptions options;
  int path_every = 1;
  bool json = false;
};

int Climb(const ClimbFlags& flags) {
  if (!flags.min_time) {
    return Fail(absl::InvalidArgumentError(
        "--min-time: required (the minimum-time climb is the only climb problem so far)"));
  }
  auto aircraft = core::Aircraft::Load(flags.aircraft);
  if (!aircraft.ok()) return Fail(aircraft.status());
  core::ClimbProblem p = flags.problem;
  if (!flags.initial_weight_given) p.initial_weight_lbf = aircraft->weight_lbf();
  p.variable_mass = !flags.constant_mass;
  p.terrain_arc = !flags.no_terrain_arc;
  const core::ClimbOptions& o = flags.options;
  const int* every = &flags.path_every;

  auto r = core::SolveMinTimeClimb(*aircraft, p, o);
  if (!r.ok()) return Fail(r.status());
  nlohmann::json j;
  j["aircraft"] = aircraft->name();
  j["problem"] = {{"initial_altitude_ft", p.initial_altitude_ft},
                  {"initial_speed_ft_s", p.initial_speed_ft_s},
                  {"initial_path_angle_rad", p.initial_path_angle_rad},
                  {"initial_weight_lbf", p.initial_weight_lbf},
                  {"final_altitude_ft", p.final_altitude_ft},
                  {"final_speed_ft_s", p.final_speed_ft_s},
                  {"final_path_angle_rad", p.final_path_angle_rad},
                  {"variable_mass", p.variable_mass},
                  {"terrain_arc", p.terrain_arc},
                  {"model", "point mass, flat earth, g 32.174 ft/s^2, thrust along the path, "
                            "C_L bounded by C_Lmax, US 1976 atmosphere, no Mach fairing"}};
  j["converged"] = r->converged;
  j["message"] = r->message;
  j["final_time_s"] = r->final_time_s;
  j["terrain_run_s"] = r->terrain_run_s;
  j["final_weight_lbf"] = r->final_weight_lbf;
  j["fuel_used_lbf"] = p.initial_weight_lbf - r->final_weight_lbf;
  j["energy_state_time_s"] = r->energy_state_time_s;
  j["guess_time_s"] = r->guess_time_s;
  // A stage's shooting solve: the report of the tables' documents
  // (core/result_json.h) and the line search's record.
  auto report_json = [](const core::SolveReport& report) {
    nlohmann::json out = core::ToJson(report);
    out["worst_residual"] = report.worst_residual;
    out["damping_history"] = report.damping_history;
    out["step_history"] = report.step_history;
    out["rejected_trials"] = report.rejected_trials;
    return out;
  };
  nlohmann::json stages = nlohmann::json::array();
  for (const core::ClimbStage& st : r->stages) {
    stages.push_back({{"name", st.name},
                      {"iterations", st.iterations},
                      {"residual_norm", st.residual_norm},
                      {"converged", st.converged},
                      {"note", st.note},
                      {"report", report_json(st.report)}});
  }
  nlohmann::json effects = nlohmann::json::array();
  for (const auto& [name, dt] : r->model_effects) {
    effects.push_back({{"variant", name}, {"delta_final_time_s", dt}});
  }
  j["model_effects_first_order"] = effects;
  j["sensitivities"] = {{"dtf_dv0_s_per_ft_s", r->initial_lambda_speed},
                        {"dtf_dw0_s_per_lbf", r->initial_lambda_weight}};
  j["checks"] = {{"hamiltonian_max_deviation", r->hamiltonian_max_deviation},
                 {"min_altitude_ft", r->min_altitude_ft},
                 {"max_altitude_ft", r->max_altitude_ft},
                 {"max_speed_ft_s", r->max_speed_ft_s},
                 {"max_mach", r->max_mach},
                 {"min_cl", r->min_cl},
                 {"max_cl", r->max_cl}};
  j["solve"] = {{"nodes", o.nodes},
                {"stages", stages},
                {"rtol", o.rtol},
                {"tolerance", o.tolerance},
                {"iterations", r->iterations},
                {"residual_norm", r->residual_norm},
                {"residual_history", r->residual_history},
                {"worst_residual", r->worst_residual},
                {"rhs_evaluations", r->rhs_evaluations},
                {"jacobian_evaluations", r->jacobian_evaluations},
                {"integration_steps", r->integration_steps},
                {"wall_s", r->wall_s},
                {"report", report_json(r->report)}};
  nlohmann::json path = nlohmann::json::array();
  for (size_t i = 0; i < r->path.size(); ++i) {
    if (i % *every != 0 && i + 1 != r->path.size()) continue;
    const core::ClimbSample& s = r->path[i];
    path.push_back({{"t_s", s.time_s},
                    {"h_ft", s.altitude_ft},
                    {"v_ft_s", s.speed_ft_s},
                    {"gamma_rad", s.path_angle_rad},
                    {"w_lbf", s.weight_lbf},
                    {"mach", s.mach},
                    {"cl", s.cl},
                    {"load_factor", s.load_factor}});
  }
  j["path"] = path;
  if (flags.json) {
    std::cout << j.dump(1) << "\n";
  } else {
    std::cout << absl::StrFormat(
        "%s: minimum-time climb %s\n  final time %.4f s (level run %.2f s; energy-state "
        "approximation %.1f s)\n  fuel %.1f lbf; max Mach %.3f; altitude %.0f..%.0f ft; |H + 1| <= %.2g\n  "
        "%d iterations, residual %.2g, %.2f s\n",
        aircraft->name(), r->message, r->final_time_s, r->terrain_run_s, r->energy_state_time_s,
        p.initial_weight_lbf - r->final_weight_lbf, r->max_mach, r->min_altitude_ft,
        r->max_altitude_ft, r->hamiltonian_max_deviation, r->iterations, r->residual_norm,
        r->wall_s);
    for (const auto& [name, dt] : r->model_effects) {
      std::cout << absl::StrFormat("  first-order effect on t_f: %+.3f s  %s\n", dt, name);
    }
  }
  // Not converged: the operation failed (exit code 1, common/cli.h).
  return r->converged ? cli::kExitOk : cli::kExitFailed;
}

}  // namespace

Command ClimbCommand() {
  return {"climb", "the minimum-time climb (Bryson's F-4 problem by default)",
          [](CLI::App* app) -> CommandMain {
            auto f = std::make_shared<ClimbFlags>();
            app->add_flag("--min-time", f->min_time,
                          "the minimum-time climb (required: the only climb problem so far)")
                ->disable_flag_override();
            AddAircraftFlag(app, &f->aircraft);
            core::ClimbProblem& p = f->problem;
            auto number = [&](const std::string& name, double* field, const std::string& unit,
                              const std::string& what) {
              return app->add_option(name, *field, what)->type_name(unit)->check(cli::Number())
                  ->capture_default_str();
            };
            number("--initial-altitude", &p.initial_altitude_ft, "FT", "initial altitude [ft]");
            number("--initial-speed", &p.initial_speed_ft_s, "FT/S", "initial speed [ft/s]");
            number("--initial-weight", &p.initial_weight_lbf, "LBF", "initial weight [lbf]")
                ->default_str("the aircraft's weight")
                ->each([f](const std::string&) { f->initial_weight_given = true; });
            number("--final-altitude", &p.final_altitude_ft, "FT", "final altitude [ft]");
            number("--final-speed", &p.final_speed_ft_s, "FT/S", "final speed [ft/s]");
            app->add_flag("--constant-mass", f->constant_mass,
                          "constant weight (default: weight as a state, dW/dt = -T/Isp)")
                ->disable_flag_override();
            app->add_flag("--no-terrain-arc", f->no_terrain_arc,
                          "no constrained arc on the terrain limit at the start")
                ->disable_flag_override();
            app->add_option("--nodes", f->options.nodes, "multiple-shooting arcs (the first solve)")
                ->type_name("N")->check(cli::Integer(-1000000000L, 1000000000L))
                ->capture_default_str();
            app->add_option("--rtol", f->options.rtol, "CVODES relative tolerance, in [1e-14, 1e-6]")
                ->type_name("R")
                ->check(CLI::Validator(
                    [](std::string& text) -> std::string {
                      char* end = nullptr;
                      const double v = std::strtod(text.c_str(), &end);
                      return !text.empty() && *end == '\0' && v >= 1e-14 && v <= 1e-6
                                 ? ""
                                 : "'" + text + "': must be in [1e-14, 1e-6]";
                    },
                    "", "rtol"))
                ->capture_default_str();
            app->add_option("--path-every", f->path_every, "print every K-th point of the path")
                ->type_name("K")->check(cli::Integer(1, 1000000000L))->capture_default_str();
            AddJsonFlag(app, &f->json, "print the solution as JSON (else a summary)");
            return [f] { return Climb(*f); };
          }};
}

}  // namespace gtgen::client
