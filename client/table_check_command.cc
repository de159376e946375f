// gtgen check-table: a table's splines against the exact values of its own
// nominal between the knots (issue 15). The nominal is rebuilt from the table
// document (its stored solution, aircraft and integration tolerance); at
// --points energies-to-go uniform in the table's spline coordinate, none a
// knot, h*, gamma*, C_L* are taken on the nominal and the gains from the
// implicit-function theorem (core/exact_gains.h), and compared with the
// table's splines (the gains' splines through the central quotients). Exit
// code 0 whether or not the table meets its tolerance; the output says.
#include <cstdio>
#include <fstream>
#include <iostream>
#include <map>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "absl/strings/str_cat.h"
#include "client/commands.h"
#include "client/table_file.h"
#include "client/flags.h"
#include "core/aircraft.h"
#include "core/gain_table.h"
#include "core/grid_refinement.h"

namespace gtgen::client {

namespace {

struct CheckTableFlags {
  std::string table;
  int points = 200;
  bool json = false;
};

int CheckTable(const CheckTableFlags& flags) {
  const int* count = &flags.points;
  const std::string* path = &flags.table;
  auto file = ReadTableFile(flags.table);
  if (!file.ok()) return Fail(file.status());
  const core::GainTable* table = &file->table;
  const core::Aircraft* aircraft = &file->aircraft;
  const nlohmann::json& doc = table->metadata();  // the document but its gains and splines
  auto error = core::CheckTableAgainstNominal(*aircraft, *table, *count, nullptr);
  if (!error.ok()) return Fail(error.status());
  // The tolerance the table was made for, else the defaults.
  core::TableTolerance tol;
  if (doc.contains("energy_grid") && doc["energy_grid"].contains("tolerance")) {
    auto t = core::TableToleranceFromJson(doc["energy_grid"]["tolerance"]);
    if (t.ok()) tol = *t;
  }
  const double ratio = error->WorstRatio(tol);
  const std::string rule = doc.contains("energy_grid")
                               ? doc["energy_grid"].value("rule", std::string("fixed"))
                               : std::string("fixed");
  const nlohmann::json out = {
      {"table", *path},
      {"rule", rule},
      {"points", static_cast<int>(table->points().size())},
      {"spline_variable", table->axis().Describe()},
      {"check_points", *count},
      {"interpolation_error",
       {{"h_ft", error->h_ft},
        {"gamma_rad", error->gamma_rad},
        {"cl", error->cl},
        {"dcl_dh_fraction", error->dcl_dh_fraction},
        {"dcl_dgamma_fraction", error->dcl_dgamma_fraction},
        {"at_energy_to_go_ft",
         std::vector<double>(error->at_energy_to_go_ft, error->at_energy_to_go_ft + 5)}}},
      {"tolerance", core::ToJson(tol)},
      {"worst_ratio", ratio},
      {"within_tolerance", ratio <= 1.0}};
  if (flags.json) {
    std::cout << out.dump(2) << "\n";
  } else {
    std::printf("%s: %s grid, %d points, splines in %s\n", path->c_str(), rule.c_str(),
                static_cast<int>(table->points().size()), table->axis().Describe().c_str());
    std::printf("largest error at %d energies between the knots (tolerance):\n", *count);
    std::printf("  h*          %10.4g ft   (%g)  at energy-to-go %.6g ft\n", error->h_ft, tol.h_ft,
                error->at_energy_to_go_ft[0]);
    std::printf("  gamma*      %10.4g rad  (%g)  at %.6g ft\n", error->gamma_rad, tol.gamma_rad,
                error->at_energy_to_go_ft[1]);
    std::printf("  C_L*        %10.4g      (%g)  at %.6g ft\n", error->cl, tol.cl,
                error->at_energy_to_go_ft[2]);
    std::printf("  dC_L/dh     %10.4g of the gain (%g)  at %.6g ft\n", error->dcl_dh_fraction,
                tol.gain_fraction, error->at_energy_to_go_ft[3]);
    std::printf("  dC_L/dgamma %10.4g of the gain (%g)  at %.6g ft\n", error->dcl_dgamma_fraction,
                tol.gain_fraction, error->at_energy_to_go_ft[4]);
    std::printf("worst error / tolerance %.3g: %s\n", ratio,
                ratio <= 1.0 ? "within tolerance" : "OUTSIDE tolerance");
  }
  return 0;
}

}  // namespace

Command CheckTableCommand() {
  return {"check-table", "a table's splines against the exact values of its nominal between knots",
          [](CLI::App* app) -> CommandMain {
            auto f = std::make_shared<CheckTableFlags>();
            app->add_option("--table", f->table, "a table file (gtgen local --out, gtgen export)")
                ->type_name("FILE")->required();
            app->add_option("--points", f->points,
                            "energies-to-go checked, uniform in the spline coordinate, none a knot")
                ->type_name("N")->check(cli::Integer(1, 100000))->capture_default_str();
            AddJsonFlag(app, &f->json, "print the errors as JSON (else a text summary)");
            return [f] { return CheckTable(*f); };
          }};
}

}  // namespace gtgen::client
