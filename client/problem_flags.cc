#include "client/problem_flags.h"

#include <sstream>

namespace gtgen::client {

core::ProblemOptions ProblemFlags::ApplyTo(core::ProblemOptions options) const {
  if (final_time_s) options.final_time_s = *final_time_s;
  if (grid_points) options.grid_points = *grid_points;
  if (table_tolerance) options.table_tolerance = *table_tolerance;
  if (max_grid_points) options.max_grid_points = *max_grid_points;
  if (delta_h_ft) options.delta_h_ft = *delta_h_ft;
  if (delta_gamma_rad) options.delta_gamma_rad = *delta_gamma_rad;
  if (integration_rtol) options.integration_rtol = *integration_rtol;
  if (heading_to_go_deg) options.heading_to_go_deg = *heading_to_go_deg;
  if (delta_psi_rad) options.delta_psi_rad = *delta_psi_rad;
  if (start_rule) options.start_rule = *core::StartRuleFromName(*start_rule);
  if (variable_mass) options.variable_mass = true;
  if (no_reuse_nominal) options.reuse_nominal = false;
  return options;
}

bool ProblemFlags::Any() const {
  return final_time_s || grid_points || table_tolerance || max_grid_points || delta_h_ft ||
         delta_gamma_rad || integration_rtol || heading_to_go_deg || delta_psi_rad || start_rule ||
         variable_mass || no_reuse_nominal;
}

namespace {

std::string Text(double v) {
  std::ostringstream s;
  s << v;
  return s.str();
}

// The default tolerance as its flag is written.
std::string ToleranceText(const core::TableTolerance& t) {
  return "h=" + Text(t.h_ft) + ",gamma=" + Text(t.gamma_rad) + ",cl=" + Text(t.cl) +
         ",gain=" + Text(t.gain_fraction);
}

// --table-tolerance: checked by core::ParseTableTolerance, its message kept.
CLI::Validator ToleranceList() {
  return CLI::Validator(
      [](std::string& text) -> std::string {
        auto t = core::ParseTableTolerance(text);
        return t.ok() ? "" : std::string(t.status().message());
      },
      "", "tolerance");
}

}  // namespace

void AddProblemFlags(CLI::App* app, ProblemFlags* given, bool with_reuse_nominal) {
  const core::ProblemOptions d;  // the core's defaults, shown in --help
  const std::string g = "Problem options";
  app->add_option("--final-time", given->final_time_s, "final time of the nominal [s]")
      ->type_name("S")->default_str("automatic: final load factor within 1 % of 1")
      ->check(cli::Number())->group(g);
  app->add_option("--grid", given->grid_points,
                  "a fixed energy grid of N points, uniform in ln(energy-to-go)")
      ->type_name("N")->default_str("the error-controlled grid (--table-tolerance)")
      ->check(cli::Integer(-1000000000L, 1000000000L))->group(g);
  app->add_option_function<std::string>(
         "--table-tolerance",
         [given](const std::string& text) {
           given->table_tolerance = *core::ParseTableTolerance(text);
         },
         "error-controlled grid: the splines' largest error between knots (h [ft], gamma "
         "[rad], cl, gain [fraction of the gain])")
      ->type_name("h=FT,gamma=RAD,cl=C,gain=F")->default_str(ToleranceText(d.table_tolerance))
      ->check(ToleranceList())->group(g);
  app->add_option("--max-grid-points", given->max_grid_points,
                  "error-controlled grid: at most N points")
      ->type_name("N")->default_str(std::to_string(d.max_grid_points))
      ->check(cli::Integer(-1000000000L, 1000000000L))->group(g);
  app->add_option("--delta-h", given->delta_h_ft, "altitude perturbation of the neighbor solves [ft]")
      ->type_name("FT")->default_str(Text(d.delta_h_ft))->check(cli::Number())->group(g);
  app->add_option("--delta-gamma", given->delta_gamma_rad,
                  "path-angle perturbation of the neighbor solves [rad]")
      ->type_name("RAD")->default_str(Text(d.delta_gamma_rad))->check(cli::Number())->group(g);
  app->add_option("--rtol", given->integration_rtol, "CVODES relative tolerance of every arc")
      ->type_name("R")->default_str(Text(d.integration_rtol))->check(cli::Number())->group(g);
  app->add_option_function<std::string>(
         "--heading-to-go-deg",
         [given](const std::string& text) { given->heading_to_go_deg = cli::ParseList(text); },
         "headings-to-go of a 3-D lattice, comma-separated [deg] (e.g. 0,15,30)")
      ->type_name("DEG,...")->default_str("0 (symmetric flight)")->check(cli::NumberList())
      ->group(g);
  app->add_option("--delta-psi", given->delta_psi_rad,
                  "heading perturbation of the lattice's neighbor solves [rad]")
      ->type_name("RAD")->default_str(Text(d.delta_psi_rad))->check(cli::Number())->group(g);
  app->add_option("--start-rule", given->start_rule,
                  "a 3-D lattice member's start altitude: symmetric_nominal (h*(e) at every "
                  "heading) or energy_turn (h*(e) shifted by the energy-turn altitude's change "
                  "with heading)")
      ->type_name("RULE")->default_str(core::StartRuleName(d.start_rule))
      ->check(CLI::IsMember({"symmetric_nominal", "energy_turn"}))->group(g);
  app->add_flag("--variable-mass", given->variable_mass,
                "weight as a state, dW/dt = -T/Isp (needs the aircraft's specific_impulse_s); "
                "default: constant weight")
      ->disable_flag_override()->group(g);
  if (with_reuse_nominal) {
    app->add_flag("--no-reuse-nominal", given->no_reuse_nominal,
                  "solve the nominal again even if an earlier job of the same aircraft, rtol, "
                  "final time and mass model has it")
        ->disable_flag_override()->group(g);
  }
}

}  // namespace gtgen::client
