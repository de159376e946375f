#include "server/gain_points.h"

#include <cmath>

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

storage::LatticeGainFields ToLatticeGainFields(const core::LatticePoint& point) {
  const auto& v = point.values;
  storage::LatticeGainFields f;
  f.u_v = v[core::kLatUv];
  f.u_h = v[core::kLatUh];
  f.du_v_dh_per_ft = v[core::kLatDuvDh];
  f.du_v_dgamma_per_rad = v[core::kLatDuvDgamma];
  f.du_v_dpsi_per_rad = v[core::kLatDuvDpsi];
  f.du_h_dh_per_ft = v[core::kLatDuhDh];
  f.du_h_dgamma_per_rad = v[core::kLatDuhDgamma];
  f.du_h_dpsi_per_rad = v[core::kLatDuhDpsi];
  f.exact_du_v_dh_per_ft = v[core::kLatExactDuvDh];
  f.exact_du_v_dgamma_per_rad = v[core::kLatExactDuvDgamma];
  f.exact_du_v_dpsi_per_rad = v[core::kLatExactDuvDpsi];
  f.exact_du_h_dh_per_ft = v[core::kLatExactDuhDh];
  f.exact_du_h_dgamma_per_rad = v[core::kLatExactDuhDgamma];
  f.exact_du_h_dpsi_per_rad = v[core::kLatExactDuhDpsi];
  const core::PolarGains q = core::ToPolar(v, core::kLatDuvDh);
  const core::PolarGains e = core::ToPolar(v, core::kLatExactDuvDh);
  f.mu_rad = q.mu_rad;
  f.dcl_dpsi_per_rad = q.dcl[2];
  f.dmu_dh_rad_per_ft = q.dmu[0];
  f.dmu_dgamma_rad_per_rad = q.dmu[1];
  f.dmu_dpsi_rad_per_rad = q.dmu[2];
  f.exact_dcl_dpsi_per_rad = e.dcl[2];
  f.exact_dmu_dh_rad_per_ft = e.dmu[0];
  f.exact_dmu_dgamma_rad_per_rad = e.dmu[1];
  f.exact_dmu_dpsi_rad_per_rad = e.dmu[2];
  f.agreement_digits_psi = point.agreement_digits_psi;
  return f;
}

std::vector<storage::GainPointRecord> GainPointRecords(const core::GainTable& table) {
  std::vector<storage::GainPointRecord> out;
  const std::vector<core::GridPoint>& symmetric = table.points();
  if (table.lattice() == nullptr) {
    for (const core::GridPoint& p : symmetric) out.push_back(ToGainPointRecord(p, 0, 0.0));
    return out;
  }
  for (const core::LatticePoint& lp : table.lattice()->points()) {
    const bool heading_zero = lp.heading_index == 0 && lp.grid_index >= 0 &&
                              lp.grid_index < static_cast<int>(symmetric.size());
    storage::GainPointRecord g =
        ToGainPointRecord(heading_zero ? symmetric[lp.grid_index] : core::SymmetricView(lp),
                          lp.heading_index, lp.heading_to_go_deg);
    if (!heading_zero) {
      // Not applicable stays so (SymmetricView gives 0 for the symmetric reader).
      g.agreement_digits_h = lp.agreement_digits_h;
      g.agreement_digits_gamma = lp.agreement_digits_gamma;
    }
    g.lattice = ToLatticeGainFields(lp);
    out.push_back(std::move(g));
  }
  return out;
}

}  // namespace gtgen::server
