// The HTML report of a gain table (gtgen report, issue 17): one
// self-contained page, DIR/index.html, with inline SVG plots (svg_plot.h) and
// nothing loaded from the network:
//   - the level-flight envelope in the h-V plane with the energy-climb
//     schedule, the dash point and the nominal path (report Fig. 2.27);
//   - h*, gamma*, the load factor and C_L* against energy (Figs. 2.19-2.22);
//   - both gains against energy and against ln(energy-to-go): the grid
//     points (the central quotients and the exact gains), the splines between
//     them, and the agreement digits per point (Figs. 2.36-2.39);
//   - closed-loop trajectories from disturbed altitudes against the nominal
//     and the optimal path from the same state, with the range deficits
//     (core/simulate.h; Figs. 2.42-2.46);
//   - for a 3-D table the gains per heading-to-go as a family of curves;
//   - the job's parameters, solve statistics, timings, the interpolation
//     error, and failures with their diagnostics.
// Thread-safe: pure functions (WriteReport writes files).
#ifndef GTGEN_CLIENT_REPORT_H_
#define GTGEN_CLIENT_REPORT_H_

#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "absl/status/statusor.h"
#include "client/table_file.h"

namespace gtgen::client {

struct ReportInput {
  std::string title;                 // "job 7", "table f4.json"
  const TableFile* table = nullptr;  // null: no table (a failed or unfinished job)
  nlohmann::json job;                // the job's status (gtgen status --json), or null
  std::string failure;               // why there is no table, or the job's failure reason
};

struct ReportOptions {
  // Starts of the closed-loop checks: altitude offsets from the nominal [ft].
  std::vector<double> altitude_offsets_ft = {1000.0, 5000.0, 15000.0, -5000.0};
  int envelope_samples = 40;  // altitudes of the envelope and energies of the climb schedule
  int curve_samples = 240;    // spline evaluations per curve
};

// What the page found that its caller says besides (gtgen report: on stderr
// and in its --json output).
struct ReportFindings {
  struct LargeDeficit {
    double altitude_offset_ft = 0.0;  // [ft] the closed-loop run's start
    double deficit_fraction = 0.0;    // of the optimal range
    std::string warning;              // client/closed_loop_warning.h's line
  };
  // Closed-loop runs whose range deficit exceeds core::kLargeRangeDeficitFraction.
  std::vector<LargeDeficit> large_range_deficits;
};

// The page. Closed-loop runs that fail are listed with their error (the page
// is still written); an unreadable table is the caller's error. A run with a
// large range deficit gets a warning on the page and in *findings (if not null).
std::string RenderReport(const ReportInput& input, const ReportOptions& options,
                         ReportFindings* findings = nullptr);

// Creates `dir` (and parents) and writes dir/index.html. NOT_FOUND /
// PERMISSION_DENIED naming --out on failure.
absl::Status WriteReport(const std::string& dir, const std::string& html);

}  // namespace gtgen::client

#endif  // GTGEN_CLIENT_REPORT_H_
