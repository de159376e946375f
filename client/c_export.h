// The C99 export of a symmetric gain table (gtgen export --format c, issue
// 17): a self-contained pair gtgen_table.h / gtgen_table.c for on-board code.
//
// The .c holds the spline knots (the table's coordinate of energy-to-go,
// core/energy_axis.h) and per function the values, first and second
// derivatives at the knots as `static const double` arrays, printed with 17
// significant digits (they read back bit for bit), and evaluates exactly as
// core::CubicSpline does: the interval by binary search (upper bound), then
//   f = ((c3 t + c2) t + d_i) t + y_i,  t = s - s_i, c2 = m_i / 2,
//   c3 = (m_{i+1} - m_i) / (6 (s_{i+1} - s_i)),
// so gtgen_eval reproduces `gtgen query` to round-off. Only log() (and for
// nothing else exp()) of libm is used; no allocation, no mutable globals.
//
//   int gtgen_eval(double energy_ft, double out[5]): out = {C_L* [1], h* [ft],
//     gamma* [rad], dC_L/dh [1/ft], dC_L/dgamma [1/rad]}; 0 inside the
//     table's range, GTGEN_BELOW_RANGE / GTGEN_ABOVE_RANGE outside (out then
//     holds the values at the nearest end), GTGEN_NOT_FINITE for NaN (out NaN).
//   double gtgen_guided_cl(double energy_ft, double h_ft, double gamma_rad):
//     the report's law (2-32) with the functions held at the nearest end of
//     the table's range, the gains clamped to +-GTGEN_MAX_ABS_DCL_DH_PER_FT
//     and +-GTGEN_MAX_ABS_DCL_DGAMMA_PER_RAD (report §2.8.2: "setting an
//     upper limit on the magnitudes of the gains"), and C_L to +-GTGEN_CL_MAX.
//
// The gain limits are kGainLimitFactor x the largest magnitude of each gain
// at the knots (the spline passes through the knots, so inside the table they
// bind only on a spline excursion beyond that); GTGEN_CL_MAX is the largest
// C_Lmax(M) of the aircraft's table (the flight computer may clamp tighter at
// the actual Mach, as gtgen simulate does).
//
// A 3-D table (core/gain_lattice.h) exports the lattice's columns (one
// natural spline per heading-to-go and function) and evaluates as
// GainLattice does: the column values at the energy, splined in heading over
// the mirrored headings by the same natural-spline solve (on the stack), the
// answer at psi < 0 by parity. Its functions are the lift vector u = (u_v,
// u_h), h*, gamma* and the six quotient lift gains:
//   int gtgen_eval(double energy_ft, double heading_to_go_deg, double out[10])
//     (GTGEN_HEADING_RANGE beyond the heading covered at that energy),
//   void gtgen_guided_lift(energy_ft, heading_to_go_rad, h_ft, gamma_rad, u[2]),
//   double gtgen_guided_cl(energy_ft, heading_to_go_rad, h_ft, gamma_rad) = |u|,
// |u| bounded by GTGEN_CL_MAX (sqrt as exp(log(.)/2): libm's log and exp only).
// Thread-safe: pure functions.
#ifndef GTGEN_CLIENT_C_EXPORT_H_
#define GTGEN_CLIENT_C_EXPORT_H_

#include <string>

#include "absl/status/statusor.h"
#include "client/table_file.h"

namespace gtgen::client {

inline constexpr double kGainLimitFactor = 1.5;

struct CExport {
  std::string header;  // gtgen_table.h
  std::string source;  // gtgen_table.c
};

// `job_id` (empty for a local table) goes in the files' comment. Errors are
// those of making the splines again (INVALID_ARGUMENT for non-finite values).
absl::StatusOr<CExport> ExportC(const TableFile& file, const std::string& job_id);

}  // namespace gtgen::client

#endif  // GTGEN_CLIENT_C_EXPORT_H_
