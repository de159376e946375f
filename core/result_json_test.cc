#include "core/result_json.h"

#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

namespace gtgen::core {
namespace {

// A neighbor result whose every field the reduction reads is its own value.
NeighborResult SampleResult() {
  NeighborResult r;
  r.task.grid_index = 11;
  r.task.heading_index = 1;
  r.task.perturbation = Perturbation::kMinusPsi;
  r.system = SystemKind::kTurning;
  r.report.termination = Termination::kConverged;
  r.report.iterations = 4;
  r.report.residual_norm = 1.25e-13;
  r.report.message = "a \"quoted\" message with } and ] and \\ inside";
  NeighborAttempt a;
  a.strategy = "newton";
  a.solves = 2;
  a.fraction_reached = 1.0;
  a.report = r.report;
  r.attempts = {a};
  r.solution.node_times_s = {0.0, 10.5, 21.0};  // two arcs: a node at the start of each
  for (int k = 0; k < 2; ++k) {
    r.solution.nodes.push_back(Eigen::VectorXd::Constant(SystemDimension(SystemKind::kTurning),
                                                         0.5 * k + 0.125));
  }
  r.cl0 = 0.4375;
  r.u_v0 = 0.375;
  r.u_h0 = -0.0625;
  r.wall_s = 0.0078125;
  r.exact_dcl_dh_per_ft = -2.5e-5;
  r.exact_dcl_dgamma_per_rad = -0.75;
  return r;
}

// The names of perturbations and terminations read back to their values
// (the documents and the wire's summaries use these lookups); any other name
// is none.
TEST(ResultJson, NamesReadBackToTheirValuesAndNoOtherNameDoes) {
  for (int k = 0; k < kPerturbationCount; ++k) {
    const auto p = static_cast<Perturbation>(k);
    EXPECT_EQ(PerturbationFromName(PerturbationName(p)), p) << PerturbationName(p);
  }
  for (int t = 0; t <= static_cast<int>(Termination::kCancelled); ++t) {
    const auto termination = static_cast<Termination>(t);
    EXPECT_EQ(TerminationFromName(TerminationName(termination)), termination)
        << TerminationName(termination);
  }
  for (const char* other : {"", "unknown", "PLUS_H", "plus_h ", "converged\n"}) {
    EXPECT_FALSE(PerturbationFromName(other).has_value()) << other;
    EXPECT_FALSE(TerminationFromName(other).has_value()) << other;
  }
}

TEST(ResultJson, ATopLevelMemberIsCutWhereverItStands) {
  const nlohmann::json doc = {{"a", 1},
                              {"solution", {{"nodes", {{1, 2}, {3, 4}}}, {"s", "x}]\"{"}}},
                              {"z", {{"solution", 5}}}};
  // nlohmann orders keys: a, solution, z (a middle member).
  auto cut = WithoutTopLevelMember(doc.dump(), "solution");
  ASSERT_TRUE(cut.has_value());
  nlohmann::json expected = doc;
  expected.erase("solution");
  EXPECT_EQ(nlohmann::json::parse(*cut), expected);
  // First and last members, with spaces; a nested key of the same name stays.
  for (const char* text : {R"( { "solution" : [1, {"b": "]"}] , "k": {"solution": 2} } )",
                           R"({"k": {"solution": 2}, "solution": "a \" string"})",
                           R"({"solution": null})"}) {
    SCOPED_TRACE(text);
    auto out = WithoutTopLevelMember(text, "solution");
    ASSERT_TRUE(out.has_value());
    nlohmann::json want = nlohmann::json::parse(text);
    want.erase("solution");
    EXPECT_EQ(nlohmann::json::parse(*out), want);
  }
  EXPECT_FALSE(WithoutTopLevelMember(R"({"k": {"solution": 2}})", "solution").has_value());
  EXPECT_FALSE(WithoutTopLevelMember("[1, 2]", "solution").has_value());
  EXPECT_FALSE(WithoutTopLevelMember(R"({"solution": [1, 2)", "solution").has_value());
  EXPECT_FALSE(WithoutTopLevelMember("", "solution").has_value());
}

// What the reduction reads of a result is what the whole document says,
// every field but the solution's nodes.
TEST(ResultJson, AResultReadForTheReductionIsTheDocumentWithoutItsNodes) {
  const NeighborResult r = SampleResult();
  const std::string text = ToJson(r).dump();
  auto whole = NeighborResultFromJson(nlohmann::json::parse(text), SystemKind::kConstantWeight);
  ASSERT_TRUE(whole.ok()) << whole.status();
  auto read = NeighborResultForReduction(text, SystemKind::kConstantWeight);
  ASSERT_TRUE(read.ok()) << read.status();
  EXPECT_TRUE(read->solution.nodes.empty());
  EXPECT_TRUE(read->solution.node_times_s.empty());
  EXPECT_EQ(whole->solution.nodes.size(), 2u);
  // Every other field, through the document: equal to the whole read's.
  NeighborResult with_nodes = *read;
  with_nodes.solution = whole->solution;
  EXPECT_EQ(ToJson(with_nodes).dump(), ToJson(*whole).dump());
  EXPECT_EQ(read->task.perturbation, Perturbation::kMinusPsi);
  EXPECT_EQ(read->report.message, r.report.message);
  EXPECT_EQ(read->u_h0, r.u_h0);
  // The job's system is still checked; a document that is not a result is refused.
  EXPECT_EQ(NeighborResultForReduction(text, SystemKind::kVariableMass).status().code(),
            absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(NeighborResultForReduction("not json", std::nullopt).status().code(),
            absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(NeighborResultForReduction(R"({"task": {}})", std::nullopt).status().code(),
            absl::StatusCode::kInvalidArgument);
}

// A converged result is stored without its solution; both readers read that
// document as the whole one, but for the (empty) solution.
TEST(ResultJson, AConvergedResultsRecordIsItsDocumentWithoutTheSolution) {
  const NeighborResult r = SampleResult();
  const std::string text = ToJson(r).dump();
  const std::string record = ConvergedNeighborRecord(text);
  EXPECT_LT(record.size(), text.size());
  nlohmann::json expected = nlohmann::json::parse(text);
  expected.erase("solution");
  EXPECT_EQ(nlohmann::json::parse(record), expected);
  // Nothing more to cut: unchanged (also text that is not a JSON object).
  EXPECT_EQ(ConvergedNeighborRecord(record), record);
  EXPECT_EQ(ConvergedNeighborRecord("[1, 2]"), "[1, 2]");
  EXPECT_EQ(ConvergedNeighborRecord(R"({"opaque": 7})"), R"({"opaque": 7})");

  auto whole = NeighborResultFromJson(nlohmann::json::parse(text), SystemKind::kConstantWeight);
  ASSERT_TRUE(whole.ok()) << whole.status();
  auto read = NeighborResultFromJson(nlohmann::json::parse(record), SystemKind::kConstantWeight);
  ASSERT_TRUE(read.ok()) << read.status();
  auto reduced = NeighborResultForReduction(record, SystemKind::kConstantWeight);
  ASSERT_TRUE(reduced.ok()) << reduced.status();
  for (const NeighborResult* got : {&*read, &*reduced}) {
    EXPECT_TRUE(got->solution.nodes.empty());
    EXPECT_TRUE(got->solution.node_times_s.empty());
    NeighborResult with_nodes = *got;
    with_nodes.solution = whole->solution;
    EXPECT_EQ(ToJson(with_nodes).dump(), ToJson(*whole).dump());
  }
  EXPECT_EQ(NeighborResultForReduction("[1, 2]", std::nullopt).status().code(),
            absl::StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace gtgen::core
