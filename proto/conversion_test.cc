#include "proto/conversion.h"

#include <gtest/gtest.h>

#include "core/result_json.h"

namespace gtgen::proto {
namespace {

// A neighbor result's summary is what its document says (the coordinator
// stores it as the solution row without reading the document).
TEST(Conversion, ANeighborResultsSummaryIsReadFromItsDocument) {
  core::NeighborResult result;
  result.task.grid_index = 17;
  result.task.heading_index = 2;
  result.task.perturbation = core::Perturbation::kPlusGamma;
  result.system = core::SystemKind::kTurning;
  result.report.termination = core::Termination::kMaxIterations;
  result.report.iterations = 9;
  result.report.residual_norm = 3.5e-7;
  result.wall_s = 0.0125;
  result.cl0 = 0.4125;
  result.u_v0 = 0.375;
  result.u_h0 = -0.0625;
  result.exact_dcl_dh_per_ft = 1.0 / 3.0;
  result.exact_dcl_dgamma_per_rad = -2.0 / 7.0;
  result.exact_dcl_dw_per_lbf = 1e-300;
  result.solution.node_times_s = {0.0, 1.0};
  result.solution.nodes.push_back(Eigen::VectorXd::Zero(
      core::SystemDimension(core::SystemKind::kTurning)));
  const v1::ResultSummary direct = ToResultSummary(result);
  EXPECT_EQ(direct.grid_index(), 17);
  EXPECT_EQ(direct.heading_index(), 2);
  EXPECT_EQ(direct.perturbation(), "plus_gamma");
  EXPECT_FALSE(direct.converged());
  EXPECT_EQ(direct.termination(), core::TerminationName(core::Termination::kMaxIterations));
  EXPECT_EQ(direct.iterations(), 9);
  EXPECT_EQ(direct.residual_norm(), 3.5e-7);
  EXPECT_EQ(direct.solve_wall_s(), 0.0125);
  // What the reduction reads, bit for bit.
  ASSERT_TRUE(direct.has_reduction());
  EXPECT_EQ(direct.reduction().system(), "turning");
  EXPECT_EQ(direct.reduction().cl0(), result.cl0);
  EXPECT_EQ(direct.reduction().u_v0(), result.u_v0);
  EXPECT_EQ(direct.reduction().u_h0(), result.u_h0);
  EXPECT_EQ(direct.reduction().exact_dcl_dh_per_ft(), result.exact_dcl_dh_per_ft);
  EXPECT_EQ(direct.reduction().exact_dcl_dgamma_per_rad(), result.exact_dcl_dgamma_per_rad);
  EXPECT_EQ(direct.reduction().exact_dcl_dw_per_lbf(), result.exact_dcl_dw_per_lbf);
  const std::optional<v1::ResultSummary> read = ResultSummaryOfDocument(core::ToJson(result).dump());
  ASSERT_TRUE(read.has_value());
  EXPECT_EQ(read->SerializeAsString(), direct.SerializeAsString());
  // Not a neighbor result: none.
  EXPECT_FALSE(ResultSummaryOfDocument("not json").has_value());
  EXPECT_FALSE(ResultSummaryOfDocument(R"({"grid_points": 2})").has_value());
  core::HeadingChainResult chain;
  EXPECT_FALSE(ResultSummaryOfDocument(core::ToJson(chain).dump()).has_value());
}

TEST(Conversion, UnsetOptionsKeepCoreDefaults) {
  const core::ProblemOptions defaults;
  const core::ProblemOptions o = FromProto(v1::ProblemOptions());
  EXPECT_EQ(o.grid_points, defaults.grid_points);
  EXPECT_EQ(o.delta_h_ft, defaults.delta_h_ft);
  EXPECT_EQ(o.delta_gamma_rad, defaults.delta_gamma_rad);
  EXPECT_EQ(o.integration_rtol, defaults.integration_rtol);
  EXPECT_EQ(o.final_time_s, defaults.final_time_s);
  EXPECT_EQ(o.heading_to_go_deg, defaults.heading_to_go_deg);
  EXPECT_FALSE(o.variable_mass);
  EXPECT_TRUE(o.reuse_nominal);
  EXPECT_EQ(o.start_rule, defaults.start_rule);
}

TEST(Conversion, OptionsRoundTrip) {
  core::ProblemOptions o;
  o.final_time_s = 250.5;
  o.grid_points = 6;
  o.delta_h_ft = 0.1;
  o.delta_gamma_rad = 2e-7;
  o.integration_rtol = 1e-10;
  o.heading_to_go_deg = {0.0, 30.0};
  o.start_rule = core::StartRule::kEnergyTurn;
  o.variable_mass = true;
  o.reuse_nominal = false;
  const core::ProblemOptions back = FromProto(ToProto(o));
  EXPECT_TRUE(back.variable_mass);
  EXPECT_FALSE(back.reuse_nominal);
  EXPECT_EQ(back.final_time_s, o.final_time_s);
  EXPECT_EQ(back.grid_points, o.grid_points);
  EXPECT_EQ(back.delta_h_ft, o.delta_h_ft);
  EXPECT_EQ(back.delta_gamma_rad, o.delta_gamma_rad);
  EXPECT_EQ(back.integration_rtol, o.integration_rtol);
  EXPECT_EQ(back.heading_to_go_deg, o.heading_to_go_deg);
  EXPECT_EQ(back.start_rule, core::StartRule::kEnergyTurn);
}

TEST(Conversion, StatusCodesAndMessagesCrossUnchanged) {
  const absl::Status s = absl::OutOfRangeError("energy_to_go_ft=5 outside [10, 20] ft");
  const grpc::Status g = ToGrpcStatus(s);
  EXPECT_EQ(g.error_code(), grpc::StatusCode::OUT_OF_RANGE);
  EXPECT_EQ(g.error_message(), s.message());
  EXPECT_EQ(FromGrpcStatus(g), s);
  EXPECT_TRUE(ToGrpcStatus(absl::OkStatus()).ok());
}

TEST(Conversion, JobStateNamesRoundTrip) {
  for (v1::JobState s : {v1::JOB_STATE_QUEUED, v1::JOB_STATE_RUNNING, v1::JOB_STATE_DONE,
                         v1::JOB_STATE_FAILED, v1::JOB_STATE_CANCELLED}) {
    auto back = JobStateFromName(JobStateName(s));
    ASSERT_TRUE(back.ok());
    EXPECT_EQ(*back, s);
  }
  EXPECT_FALSE(JobStateFromName("DONE?").ok());
}

TEST(Conversion, AircraftDocumentRoundTrip) {
  core::AircraftDocument d{"{\"name\":\"x\"}", {{"cd0.csv", "mach,cd0\n0,0.02\n"}}};
  const core::AircraftDocument back = FromProto(ToProto(d));
  EXPECT_EQ(back.json, d.json);
  EXPECT_EQ(back.files, d.files);
}

TEST(Conversion, AGainQueryFillsEveryFieldOfTheWireGainPointByName) {
  core::GainQuery q;
  q.energy_to_go_ft = 1;
  q.heading_to_go_deg = 2;
  q.energy_ft = 3;
  q.h_ft = 4;
  q.gamma_rad = 5;
  q.cl = 6;
  q.dcl_dh_per_ft = 7;
  q.dcl_dgamma_per_rad = 8;
  q.agreement_digits_h = 9;
  q.agreement_digits_gamma = 10;
  q.exact_dcl_dh_per_ft = 11;
  q.exact_dcl_dgamma_per_rad = 12;
  // A 3-D table's answer (field 13 is the bool `lattice`).
  q.lattice = true;
  q.u_v = 14;
  q.u_h = 15;
  q.mu_rad = 16;
  q.dcl_dpsi_per_rad = 17;
  q.dmu_dh_rad_per_ft = 18;
  q.dmu_dgamma_rad_per_rad = 19;
  q.dmu_dpsi_rad_per_rad = 20;
  q.exact_dcl_dpsi_per_rad = 21;
  q.exact_dmu_dh_rad_per_ft = 22;
  q.exact_dmu_dgamma_rad_per_rad = 23;
  q.exact_dmu_dpsi_rad_per_rad = 24;
  q.agreement_digits_psi = 25;
  const v1::GainPoint p = ToProto(q);
  // Each value went to the field of its name: the field numbers of
  // proto/gtgen.proto are 1..25 in this order.
  const google::protobuf::Descriptor* d = p.GetDescriptor();
  const google::protobuf::Reflection* r = p.GetReflection();
  ASSERT_EQ(d->field_count(), 25);
  for (int i = 0; i < d->field_count(); ++i) {
    const google::protobuf::FieldDescriptor* f = d->field(i);
    if (f->type() == google::protobuf::FieldDescriptor::TYPE_BOOL) {
      EXPECT_TRUE(r->GetBool(p, f)) << f->name();
      continue;
    }
    EXPECT_EQ(r->GetDouble(p, f), static_cast<double>(f->number())) << f->name();
  }
  EXPECT_EQ(p.exact_dcl_dgamma_per_rad(), 12);
  EXPECT_EQ(p.agreement_digits_h(), 9);
}

}  // namespace
}  // namespace gtgen::proto
