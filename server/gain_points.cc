#include "server/gain_points.h"

namespace gtgen::server {

storage::GainPointRecord ToGainPointRecord(const core::GridPoint& point, int heading_index,
                                           double heading_to_go_deg) {
  storage::GainPointRecord g;
  g.heading_index = heading_index;
  g.grid_index = point.index;
  g.heading_to_go_deg = heading_to_go_deg;
  g.energy_ft = point.energy_ft;
  g.energy_to_go_ft = point.energy_to_go_ft;
  g.time_s = point.time_s;
  g.h_ft = point.h_ft;
  g.gamma_rad = point.gamma_rad;
  g.cl = point.cl;
  g.dcl_dh_per_ft = point.dcl_dh_per_ft;
  g.dcl_dgamma_per_rad = point.dcl_dgamma_per_rad;
  g.agreement_digits_h = point.agreement_digits_h;
  g.agreement_digits_gamma = point.agreement_digits_gamma;
  g.exact_dcl_dh_per_ft = point.exact_dcl_dh_per_ft;
  g.exact_dcl_dgamma_per_rad = point.exact_dcl_dgamma_per_rad;
  return g;
}

}  // namespace gtgen::server
