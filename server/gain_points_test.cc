#include "server/gain_points.h"

#include <gtest/gtest.h>

namespace gtgen::server {
namespace {

TEST(GainPoints, AGridPointBecomesItsRowFieldForField) {
  core::GridPoint p;
  p.index = 7;
  p.energy_ft = 1;
  p.energy_to_go_ft = 2;
  p.time_s = 3;
  p.h_ft = 4;
  p.gamma_rad = 5;
  p.cl = 6;
  p.dcl_dh_per_ft = 7;
  p.dcl_dgamma_per_rad = 8;
  p.agreement_digits_h = 9;
  p.agreement_digits_gamma = 10;
  p.exact_dcl_dh_per_ft = 11;
  p.exact_dcl_dgamma_per_rad = 12;
  const storage::GainPointRecord g = ToGainPointRecord(p, /*heading_index=*/2, 30.0);
  EXPECT_EQ(g.heading_index, 2);
  EXPECT_EQ(g.grid_index, 7);
  EXPECT_EQ(g.heading_to_go_deg, 30.0);
  EXPECT_EQ(g.energy_ft, 1);
  EXPECT_EQ(g.energy_to_go_ft, 2);
  EXPECT_EQ(g.time_s, 3);
  EXPECT_EQ(g.h_ft, 4);
  EXPECT_EQ(g.gamma_rad, 5);
  EXPECT_EQ(g.cl, 6);
  EXPECT_EQ(g.dcl_dh_per_ft, 7);
  EXPECT_EQ(g.dcl_dgamma_per_rad, 8);
  EXPECT_EQ(g.agreement_digits_h, 9);
  EXPECT_EQ(g.agreement_digits_gamma, 10);
  EXPECT_EQ(g.exact_dcl_dh_per_ft, 11);
  EXPECT_EQ(g.exact_dcl_dgamma_per_rad, 12);
}

}  // namespace
}  // namespace gtgen::server
