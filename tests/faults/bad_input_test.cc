// Bad input: each case is a SubmitJobRequest sent over real gRPC to a
// coordinator running the production validation (server::CoreJobNumerics, so
// core::ValidateOptions and core::Aircraft::FromDocument), and must answer
// INVALID_ARGUMENT with a message naming the field, leaving every table of
// the database as it was. Queries of unknown jobs answer NOT_FOUND. A few
// cases go through the `gtgen` client commands as well. Last, a job whose one
// neighbor solve fails every attempt of the retry ladder must end FAILED with
// the attempts in its status.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <functional>
#include <iterator>
#include <limits>
#include <nlohmann/json.hpp>
#include <thread>

#include "absl/strings/str_cat.h"
#include "client/commands.h"
#include "core/aircraft.h"
#include "core/neighbor_solve.h"
#include "core/nominal_solve.h"
#include "core/problem_options.h"
#include "core/result_json.h"
#include "core/run_local.h"
#include "core/table_reduction.h"
#include "proto/conversion.h"
#include "server/core_job_numerics.h"
#include "server/service.h"
#include "tests/faults/faults_testing.h"
#include "worker/core_solver.h"
#include "worker/worker.h"

namespace gtgen::faults {
namespace {

using ::testing::HasSubstr;
using ::testing::Not;

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kInf = std::numeric_limits<double>::infinity();

struct BadInput {
  std::string name;
  std::function<void(v1::SubmitJobRequest*)> mutate;  // applied to a valid f4 request
  std::string field;                                  // must appear in the message
};

// gtest prints the case by name, not as bytes.
void PrintTo(const BadInput& c, std::ostream* os) { *os << c.name; }

// The f4 data as a user's own document (so that files can be broken).
v1::AircraftDocument F4Document() {
  auto doc = core::Aircraft::BuiltinDocument("f4");
  EXPECT_TRUE(doc.ok()) << doc.status();
  return proto::ToProto(*doc);
}

std::function<void(v1::SubmitJobRequest*)> Json(std::function<void(nlohmann::json*)> edit) {
  return [edit](v1::SubmitJobRequest* r) {
    *r->mutable_aircraft()->mutable_document() = F4Document();
    nlohmann::json j = nlohmann::json::parse(r->aircraft().document().aircraft_json());
    edit(&j);
    r->mutable_aircraft()->mutable_document()->set_aircraft_json(j.dump());
  };
}

// Replaces `from` by `to` (first occurrence) in the file `file` of the document.
std::function<void(v1::SubmitJobRequest*)> Csv(const std::string& file, const std::string& from,
                                               const std::string& to) {
  return [=](v1::SubmitJobRequest* r) {
    *r->mutable_aircraft()->mutable_document() = F4Document();
    auto& files = *r->mutable_aircraft()->mutable_document()->mutable_files();
    ASSERT_TRUE(files.count(file)) << file;
    std::string& text = files[file];
    const size_t at = text.find(from);
    ASSERT_NE(at, std::string::npos) << file << ": no '" << from << "'";
    text.replace(at, from.size(), to);
  };
}

std::function<void(v1::SubmitJobRequest*)> File(const std::string& file, const std::string& text) {
  return [=](v1::SubmitJobRequest* r) {
    *r->mutable_aircraft()->mutable_document() = F4Document();
    (*r->mutable_aircraft()->mutable_document()->mutable_files())[file] = text;
  };
}

std::vector<BadInput> Cases() {
  using R = v1::SubmitJobRequest;
  return {
      // Problem options.
      {"FinalTimeNaN", [](R* r) { r->mutable_options()->set_final_time_s(kNaN); }, "final_time_s"},
      {"FinalTimeInf", [](R* r) { r->mutable_options()->set_final_time_s(kInf); }, "final_time_s"},
      {"FinalTimeZero", [](R* r) { r->mutable_options()->set_final_time_s(0); }, "final_time_s"},
      {"FinalTimeNegative", [](R* r) { r->mutable_options()->set_final_time_s(-10); },
       "final_time_s"},
      // grid_points 0 (or unset) is the error-controlled grid: its own options.
      {"GridCapTooSmall", [](R* r) { r->mutable_options()->set_max_grid_points(3); },
       "max_grid_points"},
      {"TableToleranceNegative",
       [](R* r) { r->mutable_options()->mutable_table_tolerance()->set_h_ft(-1.0); },
       "table_tolerance"},
      {"TableToleranceNaN",
       [](R* r) {
         r->mutable_options()->mutable_table_tolerance()->set_cl(
             std::numeric_limits<double>::quiet_NaN());
       },
       "table_tolerance"},
      {"GridOne", [](R* r) { r->mutable_options()->set_grid_points(1); }, "grid_points"},
      {"GridNegative", [](R* r) { r->mutable_options()->set_grid_points(-5); }, "grid_points"},
      {"GridAbsurd", [](R* r) { r->mutable_options()->set_grid_points(1000000); }, "grid_points"},
      {"GridIntMax",
       [](R* r) { r->mutable_options()->set_grid_points(std::numeric_limits<int32_t>::max()); },
       "grid_points"},
      {"DeltaHZero", [](R* r) { r->mutable_options()->set_delta_h_ft(0); }, "delta_h_ft"},
      {"DeltaHNegative", [](R* r) { r->mutable_options()->set_delta_h_ft(-0.05); }, "delta_h_ft"},
      {"DeltaHNaN", [](R* r) { r->mutable_options()->set_delta_h_ft(kNaN); }, "delta_h_ft"},
      {"DeltaHInf", [](R* r) { r->mutable_options()->set_delta_h_ft(kInf); }, "delta_h_ft"},
      {"DeltaGammaZero", [](R* r) { r->mutable_options()->set_delta_gamma_rad(0); },
       "delta_gamma_rad"},
      {"DeltaGammaNegative", [](R* r) { r->mutable_options()->set_delta_gamma_rad(-1e-4); },
       "delta_gamma_rad"},
      {"DeltaGammaNaN", [](R* r) { r->mutable_options()->set_delta_gamma_rad(kNaN); },
       "delta_gamma_rad"},
      {"RtolNaN", [](R* r) { r->mutable_options()->set_integration_rtol(kNaN); },
       "integration_rtol"},
      {"RtolHuge", [](R* r) { r->mutable_options()->set_integration_rtol(0.5); },
       "integration_rtol"},
      {"RtolZero", [](R* r) { r->mutable_options()->set_integration_rtol(0); }, "integration_rtol"},
      {"VariableMassWithoutSpecificImpulse",
       [](R* r) {
         r->mutable_aircraft()->set_builtin_name("seed-interceptor");
         r->mutable_options()->set_variable_mass(true);
       },
       "specific_impulse_s"},
      {"HeadingNaN", [](R* r) { r->mutable_options()->add_heading_to_go_deg(kNaN); },
       "heading_to_go_deg"},
      {"HeadingTooMany",
       [](R* r) {
         for (int i = 0; i < 1000; ++i) r->mutable_options()->add_heading_to_go_deg(0);
       },
       "heading_to_go_deg"},
      // Which aircraft.
      {"UnknownBuiltin", [](R* r) { r->mutable_aircraft()->set_builtin_name("no-such-aircraft"); },
       "no-such-aircraft"},
      {"EmptyBuiltin", [](R* r) { r->mutable_aircraft()->set_builtin_name(""); }, "builtin_name"},
      {"NoAircraft", [](R* r) { r->clear_aircraft(); }, "aircraft"},
      // aircraft.json.
      {"BadJson",
       [](R* r) {
         *r->mutable_aircraft()->mutable_document() = F4Document();
         r->mutable_aircraft()->mutable_document()->set_aircraft_json("{\"name\": \"x\", ");
       },
       "not valid JSON"},
      {"JsonNotAnObject",
       [](R* r) {
         *r->mutable_aircraft()->mutable_document() = F4Document();
         r->mutable_aircraft()->mutable_document()->set_aircraft_json("[1, 2]");
       },
       "aircraft.json"},
      {"EmptyJson",
       [](R* r) {
         *r->mutable_aircraft()->mutable_document() = F4Document();
         r->mutable_aircraft()->mutable_document()->set_aircraft_json("");
       },
       "aircraft_json"},
      {"WeightZero", Json([](nlohmann::json* j) { (*j)["weight_lb"] = 0.0; }), "weight_lb"},
      {"WeightNegative", Json([](nlohmann::json* j) { (*j)["weight_lb"] = -42000.0; }),
       "weight_lb"},
      {"WeightNotANumber", Json([](nlohmann::json* j) { (*j)["weight_lb"] = "heavy"; }),
       "weight_lb"},
      {"WeightMissing", Json([](nlohmann::json* j) { j->erase("weight_lb"); }), "weight_lb"},
      {"WingAreaZero", Json([](nlohmann::json* j) { (*j)["wing_area_ft2"] = 0.0; }),
       "wing_area_ft2"},
      {"WingAreaNegative", Json([](nlohmann::json* j) { (*j)["wing_area_ft2"] = -530.0; }),
       "wing_area_ft2"},
      {"WingAreaMissing", Json([](nlohmann::json* j) { j->erase("wing_area_ft2"); }),
       "wing_area_ft2"},
      {"MachMaxNegative", Json([](nlohmann::json* j) { (*j)["limits"]["mach_max"] = -1.8; }),
       "mach_max"},
      {"TableNotInFiles",
       [](R* r) {
         *r->mutable_aircraft()->mutable_document() = F4Document();
         r->mutable_aircraft()->mutable_document()->mutable_files()->erase("cd0.csv");
       },
       "cd0.csv"},
      // The CSV tables.
      {"NaNInCd0", Csv("cd0.csv", "0.4,0.013", "0.4,nan"), "cd0.csv"},
      {"InfInThrust", Csv("thrust.csv", "24200", "inf"), "thrust.csv"},
      {"NonIncreasingMachInCd0", Csv("cd0.csv", "0.8,0.013", "0.3,0.013"), "cd0.csv"},
      {"RepeatedMachInClMax", Csv("cl_max.csv", "0.8,", "0.4,"), "cl_max.csv"},
      {"NonIncreasingMachHeaderInThrust", Csv("thrust.csv", "M0.4,", "M0.1,"), "thrust.csv"},
      {"NonIncreasingAltitudeInThrust", Csv("thrust.csv", "\n10000,", "\n4000,"), "thrust.csv"},
      {"WrongColumnCountInThrust", Csv("thrust.csv", ",28000,", ","), "thrust.csv"},
      {"NonNumericCellInDrag", Csv("induced_drag_factor.csv", "0.1569767442", "abc"),
       "induced_drag_factor.csv"},
      {"EmptyCellInCd0", Csv("cd0.csv", "0.4,0.013", "0.4,"), "cd0.csv"},
      {"EmptyCd0File", File("cd0.csv", ""), "cd0.csv"},
      {"Cd0TooSmallForASpline", File("cd0.csv", "mach,cd0\n0,0.013\n0.9,0.014\n"), "cd0.csv"},
      {"ThrustTooSmallForASpline",
       File("thrust.csv", "altitude_ft,M0.0,M0.9,M1.8\n0,24200,30000,36000\n"), "thrust.csv"},
      {"Cd0WrongHeader", File("cd0.csv", "speed,cd0\n0,0.013\n0.4,0.013\n0.9,0.014\n"), "cd0.csv"},
      // Signs the core parser lets through; checked by server::CoreJobNumerics.
      {"NegativeCd0", Csv("cd0.csv", "0.4,0.013", "0.4,-5"), "cd0.csv"},
      {"NegativeInducedDrag", Csv("induced_drag_factor.csv", "0.1569767442", "-0.15"),
       "induced_drag_factor.csv"},
      {"ZeroClMax", Csv("cl_max.csv", "1.200786525", "0"), "cl_max.csv"},
      {"NegativeThrust", Csv("thrust.csv", "24200", "-24200"), "thrust.csv"},
      // Sizes.
      {"OversizeRequest", File("padding.csv", std::string(17u << 20, 'x')), "request"},
      {"OversizeFile", File("cd0.csv", std::string(5u << 20, '0')), "cd0.csv"},
      {"OversizeAircraftJson",
       [](R* r) {
         *r->mutable_aircraft()->mutable_document() = F4Document();
         auto* d = r->mutable_aircraft()->mutable_document();
         d->set_aircraft_json(d->aircraft_json() + std::string(2u << 20, ' '));
       },
       "aircraft_json"},
      {"TooManyFiles",
       [](R* r) {
         *r->mutable_aircraft()->mutable_document() = F4Document();
         for (int i = 0; i < 100; ++i) {
           (*r->mutable_aircraft()->mutable_document()->mutable_files())[absl::StrCat(
               "extra", i, ".csv")] = "a,b\n";
         }
       },
       "files"},
      {"FileNameWithSlash", File("../cd0.csv", "mach,cd0\n"), "files"},
      // Files the aircraft does not read would only be stored, cached and
      // sent to every worker (issue 19).
      {"UnreferencedFile", File("notes.csv", "not a table of this aircraft\n"), "notes.csv"},
      {"UnreferencedLargeFile", File("padding.csv", std::string(3u << 20, 'x')), "padding.csv"},
  };
}

class BadInputTest : public ::testing::TestWithParam<BadInput> {
 protected:
  void SetUp() override {
    server::ServerConfig config;
    config.db_path = dir_.Path("gtgen.db");
    config.listen = "127.0.0.1:0";
    auto server =
        server::CoordinatorServer::Start(config, std::make_unique<server::CoreJobNumerics>());
    ASSERT_TRUE(server.ok()) << server.status();
    server_ = std::move(*server);
    stub_ = v1::GainTableService::NewStub(grpc::CreateCustomChannel(
        server_->address(), grpc::InsecureChannelCredentials(), BigMessages()));
  }
  void TearDown() override {
    if (server_) server_->Shutdown();
  }

  grpc::Status Submit(const v1::SubmitJobRequest& request, v1::SubmitJobResponse* out) {
    grpc::ClientContext c;
    SetDeadline(&c, 30000);
    return stub_->SubmitJob(&c, request, out);
  }

  static v1::SubmitJobRequest Valid() {
    v1::SubmitJobRequest r;
    r.mutable_aircraft()->set_builtin_name("f4");
    r.mutable_options()->set_grid_points(4);
    return r;
  }

  TempDir dir_;
  std::unique_ptr<server::CoordinatorServer> server_;
  std::unique_ptr<v1::GainTableService::Stub> stub_;
};

TEST_P(BadInputTest, IsInvalidArgumentNamingTheFieldAndStoresNothing) {
  // One valid job first, so that "unchanged" is not just "empty".
  v1::SubmitJobResponse first;
  ASSERT_TRUE(Submit(Valid(), &first).ok());
  const auto before = DbFingerprint(dir_.Path("gtgen.db"));
  ASSERT_EQ(before.at("jobs"), 1);

  v1::SubmitJobRequest request = Valid();
  GetParam().mutate(&request);
  ASSERT_FALSE(::testing::Test::HasFatalFailure());
  v1::SubmitJobResponse response;
  const grpc::Status s = Submit(request, &response);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << s.error_message();
  EXPECT_THAT(s.error_message(), HasSubstr(GetParam().field));
  EXPECT_LT(s.error_message().size(), 400u) << "messages stay one short line";
  EXPECT_EQ(s.error_message().find('\n'), std::string::npos) << s.error_message();
  EXPECT_TRUE(response.job_id().empty());
  EXPECT_EQ(DbFingerprint(dir_.Path("gtgen.db")), before);
  std::cerr << "  " << GetParam().name << ": " << s.error_message() << "\n";
}

INSTANTIATE_TEST_SUITE_P(Table, BadInputTest, ::testing::ValuesIn(Cases()),
                         [](const ::testing::TestParamInfo<BadInput>& info) {
                           return info.param.name;
                         });

TEST(BadInputTableTest, HasAtLeastThirtyCases) { EXPECT_GE(Cases().size(), 30u); }

using BadInputServiceTest = BadInputTest;

TEST_F(BadInputServiceTest, TheUnmodifiedRequestsAreValid) {
  // The table's base requests pass, so each case fails for its own reason.
  v1::SubmitJobResponse response;
  EXPECT_TRUE(Submit(Valid(), &response).ok());
  v1::SubmitJobRequest document = Valid();
  *document.mutable_aircraft()->mutable_document() = F4Document();
  const grpc::Status s = Submit(document, &response);
  EXPECT_TRUE(s.ok()) << s.error_message();
  v1::SubmitJobRequest other = Valid();
  other.mutable_aircraft()->set_builtin_name("seed-interceptor");
  const grpc::Status t = Submit(other, &response);
  EXPECT_TRUE(t.ok()) << t.error_message();
  EXPECT_EQ(DbFingerprint(dir_.Path("gtgen.db")).at("jobs"), 3);
}

TEST_F(BadInputServiceTest, UnknownJobsAreNotFound) {
  v1::SubmitJobResponse created;
  ASSERT_TRUE(Submit(Valid(), &created).ok());
  const auto before = DbFingerprint(dir_.Path("gtgen.db"));
  for (const std::string id : {"424242", "0", "-1", "abc", "", "1x", "99999999999999999999"}) {
    SCOPED_TRACE("job id '" + id + "'");
    {
      v1::GetJobRequest r;
      r.set_job_id(id);
      v1::JobStatus out;
      grpc::ClientContext c;
      SetDeadline(&c);
      EXPECT_EQ(stub_->GetJob(&c, r, &out).error_code(), grpc::StatusCode::NOT_FOUND);
    }
    {
      v1::QueryGainsRequest r;
      r.set_job_id(id);
      r.set_energy_to_go_ft(1000);
      v1::GainPoint out;
      grpc::ClientContext c;
      SetDeadline(&c);
      EXPECT_EQ(stub_->QueryGains(&c, r, &out).error_code(), grpc::StatusCode::NOT_FOUND);
    }
    {
      v1::ExportTableRequest r;
      r.set_job_id(id);
      r.set_format(v1::EXPORT_FORMAT_JSON);
      v1::ExportTableResponse out;
      grpc::ClientContext c;
      SetDeadline(&c);
      EXPECT_EQ(stub_->ExportTable(&c, r, &out).error_code(), grpc::StatusCode::NOT_FOUND);
    }
    {
      v1::CancelJobRequest r;
      r.set_job_id(id);
      v1::JobStatus out;
      grpc::ClientContext c;
      SetDeadline(&c);
      EXPECT_EQ(stub_->CancelJob(&c, r, &out).error_code(), grpc::StatusCode::NOT_FOUND);
    }
    {
      v1::WatchJobRequest r;
      r.set_job_id(id);
      grpc::ClientContext c;
      SetDeadline(&c);
      auto reader = stub_->WatchJob(&c, r);
      v1::JobStatus out;
      EXPECT_FALSE(reader->Read(&out));
      EXPECT_EQ(reader->Finish().error_code(), grpc::StatusCode::NOT_FOUND);
    }
  }
  {
    v1::GetJobRequest r;
    r.set_job_id("424242");
    v1::JobStatus out;
    grpc::ClientContext c;
    SetDeadline(&c);
    EXPECT_EQ(stub_->GetJob(&c, r, &out).error_message(), "job 424242 not found");
  }
  EXPECT_EQ(DbFingerprint(dir_.Path("gtgen.db")), before);
}

TEST_F(BadInputServiceTest, ThroughTheClientCommands) {
  const std::string address = server_->address();
  struct Case {
    std::string command;
    std::vector<std::string> args;
    std::string expect;
    int exit_code;  // the convention's (common/cli.h), whichever side found the mistake
  };
  const int kUsage = cli::kExitUsage, kNotFound = cli::kExitNotFound;
  const std::vector<Case> cases = {
      {"submit", {"--grid", "1"}, "gtgen submit: INVALID_ARGUMENT: grid_points", kUsage},
      {"submit", {"--max-grid-points", "3"}, "gtgen submit: INVALID_ARGUMENT: max_grid_points",
       kUsage},
      {"submit", {"--grid", "5000000"}, "gtgen submit: INVALID_ARGUMENT: grid_points", kUsage},
      {"submit", {"--final-time", "0"}, "gtgen submit: INVALID_ARGUMENT: options.final_time_s",
       kUsage},
      {"submit", {"--final-time", "-3"}, "gtgen submit: INVALID_ARGUMENT: options.final_time_s",
       kUsage},
      {"submit", {"--delta-h", "0"}, "gtgen submit: INVALID_ARGUMENT: delta_h_ft", kUsage},
      {"submit", {"--delta-gamma", "-1"}, "gtgen submit: INVALID_ARGUMENT: delta_gamma_rad",
       kUsage},
      {"submit", {"--rtol", "1"}, "gtgen submit: INVALID_ARGUMENT: integration_rtol", kUsage},
      // Found by the client before any call: the same exit code.
      {"submit", {"--grid", "abc"}, "gtgen submit: --grid: 'abc'", kUsage},
      {"submit", {}, "gtgen submit: INVALID_ARGUMENT: say which job: --aircraft", kUsage},
      {"status", {"424242"}, "gtgen status: NOT_FOUND: job 424242 not found", kNotFound},
      {"query", {"424242", "--energy-to-go", "100"}, "gtgen query: NOT_FOUND", kNotFound},
  };
  for (const Case& c : cases) {
    std::vector<std::string> args = c.args;
    args.insert(args.end(), {"--coordinator", address});
    ::testing::internal::CaptureStderr();
    const int rc = client::RunServiceCommand(c.command, args);
    const std::string err = ::testing::internal::GetCapturedStderr();
    EXPECT_EQ(rc, c.exit_code) << c.command << " " << (c.args.empty() ? "" : c.args[0]) << ": "
                               << err;
    EXPECT_THAT(err, HasSubstr(c.expect));
    EXPECT_EQ(std::count(err.begin(), err.end(), '\n'), 1) << err;
  }
  EXPECT_EQ(DbFingerprint(dir_.Path("gtgen.db")).at("jobs"), 0);
}

// A neighbor solve whose retry ladder fails (issue 4): the job ends FAILED,
// no table is stored and `gtgen status` names the grid point, the
// perturbation, the attempts and the last attempt's diagnostics.
class LadderFailingSolver : public worker::TaskSolver {
 public:
  absl::StatusOr<std::string> Solve(const v1::Task& task, const v1::JobContext& context) override {
    auto payload = nlohmann::json::parse(task.payload_json(), nullptr, false);
    if (task.kind() != v1::TASK_KIND_NEIGHBOR || payload.is_discarded()) {
      return core_.Solve(task, context);
    }
    auto neighbor = core::NeighborTaskFromJson(payload);
    auto nominal = core::NominalResultFromJson(
        nlohmann::json::parse(context.nominal_result_json(), nullptr, false));
    if (!neighbor.ok() || !nominal.ok() ||
        neighbor->grid_index != static_cast<int>(nominal->grid.size()) - 1 ||
        neighbor->perturbation != core::Perturbation::kMinusH) {
      return core_.Solve(task, context);
    }
    // The last grid point (energy-to-go ~4 ft) 1000 ft below the nominal:
    // no extremal exists there, and one iteration per solve keeps it
    // fast. A real ladder, not a made-up document.
    auto aircraft = core::Aircraft::FromDocument(proto::FromProto(context.aircraft()));
    auto options =
        core::ProblemOptionsFromJson(nlohmann::json::parse(context.options_json(), nullptr, false));
    if (!aircraft.ok() || !options.ok()) return absl::InternalError("test solver: bad context");
    options->delta_h_ft = 1000.0;
    core::NeighborSolveOptions solve_options;
    solve_options.max_iterations = 1;
    const core::NeighborResult r =
        core::SolveNeighbor(*aircraft, *options, *nominal, *neighbor, solve_options);
    injected = core::ToJson(r);
    return injected.dump();
  }
  worker::CoreSolver core_;
  nlohmann::json injected;  // the failed result, once sent
};

TEST_F(BadInputServiceTest, UnconvergedNeighborFailsTheJobWithItsAttemptsInTheStatus) {
  LadderFailingSolver solver;
  worker::WorkerOptions options;
  options.lease_wait_ms = 300;
  options.verbose = false;
  options.threads = 2;
  worker::Worker w(grpc::CreateCustomChannel(server_->address(), grpc::InsecureChannelCredentials(),
                                             BigMessages()),
                   &solver, options);
  std::thread run([&] { EXPECT_TRUE(w.Run().ok()); });
  v1::SubmitJobResponse submitted;
  ASSERT_TRUE(Submit(Valid(), &submitted).ok());
  v1::WatchJobRequest watch;
  watch.set_job_id(submitted.job_id());
  v1::JobStatus status, last;
  {
    grpc::ClientContext c;
    SetDeadline(&c, 240000);
    auto reader = stub_->WatchJob(&c, watch);
    while (reader->Read(&status)) last = status;
    EXPECT_TRUE(reader->Finish().ok());
  }
  w.Stop();
  run.join();
  ASSERT_EQ(last.state(), v1::JOB_STATE_FAILED) << last.reason();
  ASSERT_TRUE(solver.injected.is_object());
  const auto& attempts = solver.injected.at("attempts");
  ASSERT_EQ(attempts.size(), static_cast<size_t>(core::kMaxNeighborAttempts));
  const auto& report = solver.injected.at("report");
  EXPECT_NE(report.at("termination"), "converged");
  const int k = Valid().options().grid_points() - 1;
  for (const std::string& part :
       {absl::StrCat("grid point ", k, " "), std::string("minus_h"),
        absl::StrCat("after ", core::kMaxNeighborAttempts, " attempts"),
        std::string("(chord, perturbation_continuation, dense_mesh_continuation)"),
        absl::StrCat("after ", report.at("iterations").get<int>(), " iterations"),
        absl::StrCat("worst node ", report.at("worst_node").get<int>())}) {
    EXPECT_THAT(last.reason(), HasSubstr(part));
  }
  // `gtgen status` prints the same reason; no table was stored.
  ::testing::internal::CaptureStdout();
  const int rc = client::RunServiceCommand(
      "status", {submitted.job_id(), "--coordinator", server_->address()});
  const std::string out = ::testing::internal::GetCapturedStdout();
  EXPECT_EQ(rc, 0);
  EXPECT_THAT(out, HasSubstr("reason:"));
  EXPECT_THAT(out, HasSubstr(absl::StrCat("after ", core::kMaxNeighborAttempts, " attempts")));
  // `gtgen watch` of the FAILED job: exit 1, the operation failed (issue 20).
  ::testing::internal::CaptureStdout();
  const int watched = client::RunServiceCommand(
      "watch", {submitted.job_id(), "--coordinator", server_->address()});
  const std::string watch_out = ::testing::internal::GetCapturedStdout();
  EXPECT_EQ(watched, cli::kExitFailed) << watch_out;
  EXPECT_THAT(watch_out, HasSubstr("FAILED"));
  // `gtgen report` of the FAILED job (issue 17): a page with its state and reason.
  const std::string report_dir = dir_.Path("report");
  EXPECT_EQ(client::RunServiceCommand("report", {submitted.job_id(), "--coordinator",
                                                 server_->address(), "--out", report_dir}),
            0);
  std::ifstream page(report_dir + "/index.html");
  const std::string html((std::istreambuf_iterator<char>(page)), std::istreambuf_iterator<char>());
  EXPECT_THAT(html, HasSubstr("<section id=\"failures\">"));
  EXPECT_THAT(html, HasSubstr(absl::StrCat("job ", submitted.job_id(), " is FAILED: ")));
  EXPECT_THAT(html, HasSubstr(absl::StrCat("after ", core::kMaxNeighborAttempts, " attempts")));
  EXPECT_THAT(html, Not(HasSubstr("class=\"plot\"")));
  const auto counts = DbFingerprint(dir_.Path("gtgen.db"));
  EXPECT_EQ(counts.at("gain_points"), 0);
  EXPECT_EQ(counts.at("spline_tables"), 0);
}

}  // namespace
}  // namespace gtgen::faults
