// The 3-D gain lattice (issue 16, DESIGN-3D.md "Gains"): the stored functions
// of a lattice point (energy-to-go e_i, heading-to-go psi_j), in the lift
// vector u = (u_v, u_h) = C_L (cos mu, sin mu), and their splines.
//
// Stored per point: u_v*, u_h*, h* [ft], gamma* [rad], and the six lift gains
// d(u_v, u_h)/d(h [ft], gamma [rad], psi [rad]) as central difference
// quotients and as exact (implicit-function) gains. C_L, mu and their gains
// are derived for display: C_L = |u|, mu = atan2(u_h, u_v),
//   dC_L = (u_v du_v + u_h du_h) / C_L,   dmu = (u_v du_h - u_h du_v) / C_L^2.
//
// Splines: per heading column, natural cubic splines in the energy axis's
// coordinate (energy_axis.h) over the column's points; at a query the column
// values are splined in psi on the mirrored knots (-psi_J .. 0 .. psi_J, each
// function extended by its parity in psi: even u_v, h, gamma, du_v/dh,
// du_v/dgamma, du_h/dpsi; odd u_h, du_v/dpsi, du_h/dh, du_h/dgamma). On a
// rectangle of points this is the tensor-product (bicubic) spline
// interpolant; the mirror makes it even or odd across psi = 0 as the
// functions are. The lattice is clipped above psi_max(e) (heading_lattice.h):
// column j holds its points from the largest energy-to-go down to its first
// missing point; a query at energy-to-go e may use the columns 0..J(e) that
// all cover e, and answers |psi| <= psi_J(e). A query at psi < 0 answers by
// mirror symmetry.
// Thread-safe: immutable after construction.
#ifndef GTGEN_CORE_GAIN_LATTICE_H_
#define GTGEN_CORE_GAIN_LATTICE_H_

#include <array>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "absl/status/statusor.h"
#include "core/energy_axis.h"
#include "core/spline.h"

namespace gtgen::core {

// The functions of a lattice point, in this order in LatticePoint::values.
enum LatticeFunction : int {
  kLatUv = 0,          // u_v* [1]
  kLatUh,              // u_h* [1]
  kLatH,               // h* [ft]
  kLatGamma,           // gamma* [rad]
  kLatDuvDh,           // du_v/dh [1/ft]   (central quotients)
  kLatDuvDgamma,       // du_v/dgamma [1/rad]
  kLatDuvDpsi,         // du_v/dpsi [1/rad]
  kLatDuhDh,
  kLatDuhDgamma,
  kLatDuhDpsi,
  kLatExactDuvDh,      // the same six, exact (implicit-function theorem)
  kLatExactDuvDgamma,
  kLatExactDuvDpsi,
  kLatExactDuhDh,
  kLatExactDuhDgamma,
  kLatExactDuhDpsi,
  kLatFunctionCount,
};
// JSON names of the functions ("u_v", "u_h", "h_ft", ..., "exact_du_h_dpsi_per_rad").
const char* LatticeFunctionName(int f);

// C_L and mu gains derived from a point's lift and lift gains.
struct PolarGains {
  double cl = 0.0, mu_rad = 0.0;
  std::array<double, 3> dcl{};  // dC_L/d(h [1/ft], gamma [1/rad], psi [1/rad])
  std::array<double, 3> dmu{};  // dmu/d(h [rad/ft], gamma [rad/rad], psi [rad/rad])
};
// From u = (values[u_v], values[u_h]) and the lift gains starting at
// `first_gain` (kLatDuvDh or kLatExactDuvDh).
PolarGains ToPolar(const std::array<double, kLatFunctionCount>& values, int first_gain);

struct LatticePoint {
  int grid_index = 0;
  int heading_index = 0;
  double heading_to_go_deg = 0.0;
  double energy_ft = 0.0;
  double energy_to_go_ft = 0.0;
  double time_s = 0.0;  // on the nominal
  std::array<double, kLatFunctionCount> values{};
  // -log10 of the relative difference of the one-sided quotients, the worst
  // over the gains of that perturbation; NaN where not applicable (every
  // gain of it zero by symmetry: psi = 0).
  double agreement_digits_h = 0.0;
  double agreement_digits_gamma = 0.0;
  double agreement_digits_psi = 0.0;
};
// Every field of the point, the derived C_L / mu ones included (the `gains`
// entries of a 3-D table; NaN digits as null).
nlohmann::json LatticePointToJson(const LatticePoint& p);
// Reads the stored fields (the derived ones are recomputed); throws
// nlohmann::json exceptions on missing keys (callers catch them).
LatticePoint LatticePointFromJsonOrThrow(const nlohmann::json& j);

// One answer of the lattice at (energy-to-go, heading-to-go).
struct LatticeQuery {
  std::array<double, kLatFunctionCount> values{};
  PolarGains quotients;  // from the central quotients
  PolarGains exact;      // from the exact gains
};

class GainLattice {
 public:
  GainLattice() = default;
  // `headings_deg`: the lattice's headings (strictly increasing from 0);
  // `points`: the lattice points (any order); the energy-to-go of grid point
  // i is `grid_energy_to_go_ft[i]` (strictly decreasing). A column holds its
  // points from grid point 0 down to its first missing one; a column of fewer
  // than kMinColumnPoints is left out, and so are the columns after it.
  // INVALID_ARGUMENT for points outside the grid or headings, or duplicates.
  static absl::StatusOr<GainLattice> Create(std::vector<double> headings_deg,
                                            std::vector<double> grid_energy_to_go_ft,
                                            std::vector<LatticePoint> points, EnergyAxis axis);
  static constexpr int kMinColumnPoints = 3;

  // OUT_OF_RANGE (naming the range) outside the energy-to-go range or beyond
  // the covered heading-to-go at that energy-to-go.
  absl::StatusOr<LatticeQuery> Query(double energy_to_go_ft, double heading_to_go_deg) const;
  // The largest |heading-to-go| [deg] answered at this energy-to-go (0 outside).
  double CoveredHeadingDeg(double energy_to_go_ft) const;
  // The guidance law's lift vector at state (E, h, gamma, psi = heading-to-go
  // [rad]): u* + du/dh (h - h*) + du/dgamma (gamma - gamma*), the functions
  // read at the state's (energy-to-go, psi), held at the nearest covered
  // point outside the lattice (no extrapolation). Not bounded (the caller's job).
  std::array<double, 2> GuidanceLift(double dash_energy_ft, double energy_ft, double h_ft,
                                     double gamma_rad, double psi_rad) const;

  const std::vector<double>& headings_deg() const { return headings_deg_; }
  const std::vector<LatticePoint>& points() const { return points_; }
  // Columns used by the splines (a prefix of the headings).
  int columns() const { return static_cast<int>(columns_.size()); }
  // Points of column j used by the splines (grid points 0..n-1).
  int column_points(int j) const { return static_cast<int>(columns_[j].energy_to_go_ft.size()); }
  // {"headings_deg", "columns": [{"heading_to_go_deg", "points", "energy_to_go_ft": [lo, hi],
  //  "knots", per function {"values", "second_derivatives"}}]}.
  nlohmann::json SplinesToJson() const;

 private:
  struct Column {
    double heading_deg = 0.0;
    std::vector<double> energy_to_go_ft;  // grid order (decreasing)
    double min_energy_to_go_ft = 0.0, max_energy_to_go_ft = 0.0;
    std::array<CubicSpline, kLatFunctionCount> splines;
  };
  std::vector<double> headings_deg_;
  std::vector<double> grid_energy_to_go_ft_;
  std::vector<LatticePoint> points_;
  EnergyAxis axis_;
  std::vector<Column> columns_;
  // Columns 0..J covering energy-to-go e (J = -1 outside the table).
  int CoveringColumns(double energy_to_go_ft) const;
  LatticeQuery Evaluate(double energy_to_go_ft, double abs_psi_deg, int last_column) const;
};

}  // namespace gtgen::core

#endif  // GTGEN_CORE_GAIN_LATTICE_H_
