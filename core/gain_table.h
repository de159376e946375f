// The gain table: the five functions stored on board (DESIGN.md §5),
//   C_L*(E), h*(E), gamma*(E), dC_L/dh(E), dC_L/dgamma(E),
// at the grid points and as natural cubic splines in s = ln(E_d - E) [ln ft]
// (or the log-linear coordinate of energy_axis.h, recorded in the table),
// with the agreement digits of the one-sided quotients and the exact gains.
// The guidance law is
//   C_L = C_L*(E) + dC_L/dh(E) (h - h*(E)) + dC_L/dgamma(E) (gamma - gamma*(E)).
// Thread-safe: immutable after construction.
#ifndef GTGEN_CORE_GAIN_TABLE_H_
#define GTGEN_CORE_GAIN_TABLE_H_

#include <memory>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "absl/status/statusor.h"
#include "core/energy_axis.h"
#include "core/gain_lattice.h"
#include "core/envelope.h"
#include "core/spline.h"

namespace gtgen::core {

struct GridPoint {
  int index = 0;
  double energy_ft = 0.0;
  double energy_to_go_ft = 0.0;
  double time_s = 0.0;              // on the nominal
  double h_ft = 0.0;
  double gamma_rad = 0.0;
  double cl = 0.0;
  double dcl_dh_per_ft = 0.0;       // central difference quotient
  double dcl_dgamma_per_rad = 0.0;
  double agreement_digits_h = 0.0;  // -log10 |q+ - q-| / |q| of the one-sided quotients
  double agreement_digits_gamma = 0.0;
  double exact_dcl_dh_per_ft = 0.0;       // implicit-function theorem
  double exact_dcl_dgamma_per_rad = 0.0;
};

// One query answer: the five functions and the two exact gains interpolated.
struct GainQuery {
  double energy_to_go_ft = 0.0;
  double heading_to_go_deg = 0.0;
  double energy_ft = 0.0;
  double h_ft = 0.0;
  double gamma_rad = 0.0;
  double cl = 0.0;
  double dcl_dh_per_ft = 0.0;
  double dcl_dgamma_per_rad = 0.0;
  double exact_dcl_dh_per_ft = 0.0;
  double exact_dcl_dgamma_per_rad = 0.0;
  double agreement_digits_h = 0.0;      // at the nearest grid point
  double agreement_digits_gamma = 0.0;
  // A 3-D table's answer (gain_lattice.h): the lift vector, mu and the
  // heading gains, and every function of the lattice; the fields above are
  // then the lattice's C_L and its gains at this heading (at heading-to-go 0
  // exactly the symmetric table's). Unset for a symmetric table.
  bool lattice = false;
  double u_v = 0.0, u_h = 0.0, mu_rad = 0.0;
  double dcl_dpsi_per_rad = 0.0;
  double dmu_dh_rad_per_ft = 0.0, dmu_dgamma_rad_per_rad = 0.0, dmu_dpsi_rad_per_rad = 0.0;
  double exact_dcl_dpsi_per_rad = 0.0;
  double exact_dmu_dh_rad_per_ft = 0.0, exact_dmu_dgamma_rad_per_rad = 0.0,
         exact_dmu_dpsi_rad_per_rad = 0.0;
  double agreement_digits_psi = 0.0;  // at the nearest lattice point (NaN: not applicable)
  LatticeQuery values;
};

// A lattice point's C_L view: cl = |u|, the C_L gains from the central
// quotients and the exact gains (gain_lattice.h ToPolar), its agreement
// digits of h and gamma (NaN as 0).
GridPoint SymmetricView(const LatticePoint& p);

nlohmann::json DashPointToJson(const DashPoint& dash);
nlohmann::json GridPointToJson(const GridPoint& point);
// Throws nlohmann::json exceptions on missing keys (callers catch them);
// the gain fields default to 0 when absent (a nominal's grid has none yet).
GridPoint GridPointFromJsonOrThrow(const nlohmann::json& j);
absl::StatusOr<DashPoint> DashPointFromJson(const nlohmann::json& j);

class GainTable {
 public:
  GainTable() = default;
  // Builds the splines; INVALID_ARGUMENT if fewer than 3 points or the
  // energies-to-go are not strictly decreasing along the grid. The splines'
  // variable is metadata["energy_grid"]["axis"] (energy_axis.h; issue 15),
  // s = ln(energy_to_go_ft) when absent (tables before it, fixed grids).
  static absl::StatusOr<GainTable> Create(const DashPoint& dash, std::vector<GridPoint> points,
                                          nlohmann::json metadata);
  // A 3-D table: the symmetric table `points` (the lattice's psi = 0 column)
  // and the lattice (gain_lattice.h; its points and metadata["lattice"]).
  static absl::StatusOr<GainTable> CreateWithLattice(const DashPoint& dash,
                                                     std::vector<GridPoint> points,
                                                     nlohmann::json metadata,
                                                     std::vector<LatticePoint> lattice_points);

  // Spline evaluation at energy-to-go [ft]; OUT_OF_RANGE (message gives the
  // valid range in ft) outside [min, max] grid energy-to-go, or for a heading-to-go
  // outside the table's (0 deg for a symmetric table; for a 3-D table the
  // lattice's covered range at that energy-to-go, negative by mirror symmetry).
  absl::StatusOr<GainQuery> Query(double energy_to_go_ft, double heading_to_go_deg = 0.0) const;

  // The guidance law's C_L at (energy_ft, h_ft, gamma_rad). Outside the
  // table's energy-to-go range the five functions are held at the nearest end
  // (no extrapolation of the gains). Not clamped to C_Lmax (the caller's job).
  double GuidanceCl(double energy_ft, double h_ft, double gamma_rad) const;

  // The same table with other metadata (its splines' variable and ends kept).
  absl::StatusOr<GainTable> WithMetadata(nlohmann::json metadata) const;
  // A 3-D table's lattice, or null.
  const GainLattice* lattice() const { return lattice_.get(); }
  const DashPoint& dash() const { return dash_; }
  const std::vector<GridPoint>& points() const { return points_; }
  double min_energy_to_go_ft() const;
  double max_energy_to_go_ft() const;
  // Everything else of the document (aircraft, options, nominal summary, solve
  // statistics): kept as JSON so the file and the export are the same document.
  const nlohmann::json& metadata() const { return metadata_; }
  // The splines' independent variable (issue 15).
  const EnergyAxis& axis() const { return axis_; }
  // Their end conditions (metadata["energy_grid"]["spline_ends"]; natural
  // when absent).
  SplineEnds spline_ends() const { return ends_; }

  // The table document (`gtgen local --out`, `gtgen export --format json`).
  nlohmann::json ToJson() const;
  static absl::StatusOr<GainTable> FromJson(const nlohmann::json& j);
  // One header line and one row per grid point.
  std::string ToCsv() const;

 private:
  DashPoint dash_;
  std::vector<GridPoint> points_;
  nlohmann::json metadata_;
  EnergyAxis axis_;
  SplineEnds ends_ = SplineEnds::kNatural;
  // Splines in axis_.Coordinate(energy_to_go_ft), knots increasing.
  CubicSpline cl_, h_, gamma_, dcl_dh_, dcl_dgamma_, exact_dh_, exact_dgamma_;
  std::shared_ptr<const GainLattice> lattice_;
  static void FillLatticeFields(const LatticeQuery& lq, GainQuery* q);
  void NearestLatticeDigits(double energy_to_go_ft, double heading_to_go_deg, GainQuery* q) const;
};

}  // namespace gtgen::core

#endif  // GTGEN_CORE_GAIN_TABLE_H_
