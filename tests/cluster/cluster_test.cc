// Issue 3, "Done means": a real coordinator and two real workers started by
// deploy/local-cluster.sh on a free loopback port; a small F-4 job (a fixed
// grid, and the default error-controlled grid on a loose tolerance) watched to
// DONE; both workers solved tasks; `gtgen query` at several energies-to-go
// equals core::RunLocal with the same options to 1e-9 relative; `gtgen export
// --format json` is the same table.
#include <sqlite3.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "tests/testing/shell.h"
#include <grpcpp/grpcpp.h>
#include <nlohmann/json.hpp>

#include "core/aircraft.h"
#include "core/gain_table.h"
#include "core/grid_refinement.h"
#include "core/neighbor_solve.h"
#include "core/nominal_solve.h"
#include "core/problem_options.h"
#include "core/result_json.h"
#include "core/run_local.h"
#include "core/table_reduction.h"
#include "proto/gtgen.grpc.pb.h"

namespace gtgen {
namespace {

constexpr double kRelativeTolerance = 1e-9;
constexpr int kGridPoints = 6;
// A loose interpolation tolerance: the error-controlled grid with few knots.
constexpr char kLooseTableTolerance[] = "h=200,gamma=0.02,cl=0.01,gain=0.1";
constexpr auto kJobTimeout = std::chrono::minutes(20);

const std::string kScript = std::string(GTGEN_SOURCE_DIR) + "/deploy/local-cluster.sh";
const std::string kGtgen = std::string(GTGEN_BINARY_DIR) + "/client/gtgen";

using ::gtgen::testing::Shell;
using ::gtgen::testing::ShellRun;

void ExpectRelativelyNear(double actual, double expected, const std::string& what) {
  const double scale = std::max(std::abs(expected), std::abs(actual));
  EXPECT_LE(std::abs(actual - expected), kRelativeTolerance * scale + 1e-300)
      << what << ": cluster " << actual << " vs local " << expected;
}

// A gain_points row: column name -> value (nullopt: NULL).
using StoredRow = std::map<std::string, std::optional<double>>;

// The gain_points rows of `job_id` in the database file `path` (read-only,
// beside the running coordinator; WAL readers do not block it).
std::vector<StoredRow> GainPointRows(const std::string& path, const std::string& job_id) {
  std::vector<StoredRow> rows;
  sqlite3* db = nullptr;
  EXPECT_EQ(sqlite3_open_v2(path.c_str(), &db, SQLITE_OPEN_READONLY, nullptr), SQLITE_OK) << path;
  sqlite3_stmt* st = nullptr;
  const std::string sql = "SELECT * FROM gain_points WHERE job_id = " + job_id;
  EXPECT_EQ(sqlite3_prepare_v2(db, sql.c_str(), -1, &st, nullptr), SQLITE_OK) << sqlite3_errmsg(db);
  while (st != nullptr && sqlite3_step(st) == SQLITE_ROW) {
    StoredRow row;
    for (int c = 0; c < sqlite3_column_count(st); ++c) {
      const std::string name = sqlite3_column_name(st, c);
      if (name == "job_id") continue;
      row[name] = sqlite3_column_type(st, c) == SQLITE_NULL
                      ? std::nullopt
                      : std::optional<double>(sqlite3_column_double(st, c));
    }
    rows.push_back(std::move(row));
  }
  sqlite3_finalize(st);
  sqlite3_close(db);
  return rows;
}

// Issue 16: each `gains` entry of the document is one stored row, field by
// field by name (the entry's `index` is the row's grid_index; a null field a
// NULL column), and each column of the row is a field of the entry.
void ExpectRowsAreTheGainsEntries(const std::vector<StoredRow>& rows, const nlohmann::json& gains) {
  ASSERT_EQ(rows.size(), gains.size());
  for (const nlohmann::json& entry : gains) {
    const double grid = entry.at("grid_index").get<double>();
    const double heading = entry.at("heading_index").get<double>();
    const std::string where = "grid point " + entry.at("grid_index").dump() + ", heading index " +
                              entry.at("heading_index").dump();
    const StoredRow* row = nullptr;
    for (const StoredRow& r : rows) {
      if (r.at("grid_index") == grid && r.at("heading_index") == heading) row = &r;
    }
    ASSERT_NE(row, nullptr) << where << ": no row";
    for (const auto& [key, field] : entry.items()) {
      const std::string column = key == "index" ? "grid_index" : key;
      ASSERT_EQ(row->count(column), 1u) << where << ": field " << key << " has no column";
      const std::optional<double>& value = row->at(column);
      if (field.is_null()) {
        EXPECT_FALSE(value.has_value()) << where << ": " << key << " is null, the column "
                                        << value.value_or(0.0);
      } else {
        ASSERT_TRUE(value.has_value()) << where << ": " << key << " = " << field << ", NULL stored";
        EXPECT_EQ(*value, field.get<double>()) << where << ": " << key;
      }
    }
    for (const auto& [column, value] : *row) {
      EXPECT_TRUE(entry.contains(column) || (column == "grid_index" && entry.contains("index")))
          << where << ": column " << column << " is not a field of the entry";
    }
  }
}

class ClusterTest : public ::testing::Test {
 protected:
  void SetUp() override {
    char pattern[] = "/tmp/gtgen_cluster_XXXXXX";
    ASSERT_NE(mkdtemp(pattern), nullptr);
    dir_ = pattern;
    env_ = "GTGEN_CLUSTER_DIR='" + dir_ + "' GTGEN_BUILD_DIR='" + GTGEN_BINARY_DIR +
           "' GTGEN_PORT=0 ";
    const ShellRun start = Shell(env_ + "bash '" + kScript + "' start 2>&1");
    ASSERT_EQ(start.exit_code, 0) << start.out;
    std::ifstream address_file(dir_ + "/address");
    std::getline(address_file, address_);
    ASSERT_FALSE(address_.empty()) << start.out;
    const ShellRun status = Shell(env_ + "bash '" + kScript + "' status 2>&1");
    ASSERT_EQ(status.exit_code, 0) << status.out;
  }

  void TearDown() override {
    const ShellRun stop = Shell(env_ + "bash '" + kScript + "' stop 2>&1");
    EXPECT_EQ(stop.exit_code, 0) << stop.out;
    if (HasFailure()) {
      for (const char* log : {"coordinator.log", "worker-1.log", "worker-2.log"}) {
        std::ifstream f(dir_ + "/" + log);
        std::string text((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
        if (text.size() > 4000) text = "..." + text.substr(text.size() - 4000);
        std::cerr << "---- " << log << "\n" << text << "\n";
      }
    }
    std::filesystem::remove_all(dir_);
  }

  ShellRun Gtgen(const std::string& args) {
    return Shell("GTGEN_COORDINATOR=" + address_ + " '" + kGtgen + "' " + args);
  }

  nlohmann::json ExpectJobMatchesLocalRun(const std::string& submit_flags,
                                          const core::ProblemOptions& options);
  void CompareWithLocal(const std::string& job, const core::GainTable& local,
                        nlohmann::json* document);

  std::string dir_, env_, address_;
};

// Submits an F-4 job with `submit_flags` through the CLI, as a user does,
// runs the same job in process with `options`, and checks that the two tables
// agree (watched to DONE by both workers, queries at the knots and between
// them, the exported document's grid points). Returns the exported document.
nlohmann::json ClusterTest::ExpectJobMatchesLocalRun(const std::string& submit_flags,
                                                     const core::ProblemOptions& options) {
  const ShellRun submitted = Gtgen("submit --aircraft f4 " + submit_flags + " --json");
  EXPECT_EQ(submitted.exit_code, 0) << submitted.out;
  if (submitted.exit_code != 0) return {};
  const std::string job = nlohmann::json::parse(submitted.out).at("job_id").get<std::string>();

  // Meanwhile the same job in process.
  auto aircraft = core::Aircraft::Load("f4");
  EXPECT_TRUE(aircraft.ok()) << aircraft.status();
  if (!aircraft.ok()) return {};
  auto local = core::RunLocal(*aircraft, options, 1);
  EXPECT_TRUE(local.ok()) << local.status();
  if (!local.ok()) return {};
  nlohmann::json document;
  CompareWithLocal(job, *local, &document);
  return document;
}

void ClusterTest::CompareWithLocal(const std::string& job, const core::GainTable& local_table,
                                   nlohmann::json* document) {
  const core::GainTable* local = &local_table;

  // Watch to the end through the stream.
  auto stub = v1::GainTableService::NewStub(
      grpc::CreateChannel(address_, grpc::InsecureChannelCredentials()));
  v1::WatchJobRequest watch;
  watch.set_job_id(job);
  grpc::ClientContext ctx;
  ctx.set_deadline(std::chrono::system_clock::now() + kJobTimeout);
  auto reader = stub->WatchJob(&ctx, watch);
  v1::JobStatus status, last;
  while (reader->Read(&status)) last = status;
  ASSERT_TRUE(reader->Finish().ok());
  ASSERT_EQ(last.state(), v1::JOB_STATE_DONE) << last.reason();
  EXPECT_EQ(last.tasks_failed(), 0);
  EXPECT_EQ(last.tasks_done(), last.tasks_total());

  // Both workers solved tasks.
  ASSERT_EQ(last.workers_size(), 2) << last.DebugString();
  EXPECT_GT(last.workers(0).tasks_done(), 0);
  EXPECT_GT(last.workers(1).tasks_done(), 0);

  const ShellRun status_json = Gtgen("status " + job + " --json");
  ASSERT_EQ(status_json.exit_code, 0);
  EXPECT_EQ(nlohmann::json::parse(status_json.out)["state"], "DONE");

  // Query at grid points and between them; compare with the local table.
  const double lo = local->min_energy_to_go_ft(), hi = local->max_energy_to_go_ft();
  std::vector<double> energies = {lo, hi};
  for (double f : {0.1, 0.37, 0.5, 0.81}) energies.push_back(lo * std::pow(hi / lo, f));
  for (const auto& p : local->points()) energies.push_back(p.energy_to_go_ft);
  for (double e : energies) {
    char arg[64];
    std::snprintf(arg, sizeof(arg), "%.17g", e);
    const ShellRun q = Gtgen(std::string("query ") + job + " --energy-to-go " + arg + " --json");
    ASSERT_EQ(q.exit_code, 0) << "energy_to_go_ft=" << arg << ": " << q.out;
    const nlohmann::json j = nlohmann::json::parse(q.out);
    auto expected = local->Query(e);
    ASSERT_TRUE(expected.ok()) << expected.status();
    const std::string at = std::string(" at energy_to_go_ft=") + arg;
    ExpectRelativelyNear(j["energy_ft"], expected->energy_ft, "energy_ft" + at);
    ExpectRelativelyNear(j["h_ft"], expected->h_ft, "h_ft" + at);
    ExpectRelativelyNear(j["gamma_rad"], expected->gamma_rad, "gamma_rad" + at);
    ExpectRelativelyNear(j["cl"], expected->cl, "cl" + at);
    ExpectRelativelyNear(j["dcl_dh_per_ft"], expected->dcl_dh_per_ft, "dcl_dh_per_ft" + at);
    ExpectRelativelyNear(j["dcl_dgamma_per_rad"], expected->dcl_dgamma_per_rad,
                         "dcl_dgamma_per_rad" + at);
    ExpectRelativelyNear(j["exact_dcl_dh_per_ft"], expected->exact_dcl_dh_per_ft,
                         "exact_dcl_dh_per_ft" + at);
    ExpectRelativelyNear(j["exact_dcl_dgamma_per_rad"], expected->exact_dcl_dgamma_per_rad,
                         "exact_dcl_dgamma_per_rad" + at);
  }

  // Outside the table: OUT_OF_RANGE with the range in the message.
  const ShellRun outside = Gtgen("query " + job + " --energy-to-go " + std::to_string(hi * 10) + " 2>&1");
  EXPECT_NE(outside.exit_code, 0);
  EXPECT_THAT(outside.out, ::testing::HasSubstr("OUT_OF_RANGE"));

  // The exported document is the local table.
  const std::string out = dir_ + "/table.json";
  const ShellRun exported = Gtgen("export " + job + " --format json --out '" + out + "'");
  ASSERT_EQ(exported.exit_code, 0) << exported.out;
  std::ifstream file(out);
  *document = nlohmann::json::parse(file);
  auto table = core::GainTable::FromJson(*document);
  ASSERT_TRUE(table.ok()) << table.status();
  ASSERT_EQ(table->points().size(), local->points().size());
  for (size_t i = 0; i < table->points().size(); ++i) {
    const auto& a = table->points()[i];
    const auto& b = local->points()[i];
    const std::string at = " at grid point " + std::to_string(i);
    ExpectRelativelyNear(a.energy_to_go_ft, b.energy_to_go_ft, "energy_to_go_ft" + at);
    ExpectRelativelyNear(a.h_ft, b.h_ft, "h_ft" + at);
    ExpectRelativelyNear(a.gamma_rad, b.gamma_rad, "gamma_rad" + at);
    ExpectRelativelyNear(a.cl, b.cl, "cl" + at);
    ExpectRelativelyNear(a.dcl_dh_per_ft, b.dcl_dh_per_ft, "dcl_dh_per_ft" + at);
    ExpectRelativelyNear(a.dcl_dgamma_per_rad, b.dcl_dgamma_per_rad, "dcl_dgamma_per_rad" + at);
  }
  // The grid's record (rule, knots, passes) is the local one's.
  const nlohmann::json grid = document->value("energy_grid", nlohmann::json::object());
  const nlohmann::json local_grid =
      local->metadata().value("energy_grid", nlohmann::json::object());
  EXPECT_EQ(grid.value("rule", ""), local_grid.value("rule", "?"));
  EXPECT_EQ(grid.value("points", -1), local_grid.value("points", -2));
  EXPECT_EQ(grid.value("passes", 0), local_grid.value("passes", 0));
}

TEST_F(ClusterTest, SmallF4JobMatchesLocalRun) {
  core::ProblemOptions options;
  options.grid_points = kGridPoints;
  const nlohmann::json table =
      ExpectJobMatchesLocalRun("--grid " + std::to_string(kGridPoints), options);
  ASSERT_FALSE(table.is_null());
  EXPECT_EQ(table.at("energy_grid").at("rule"), "fixed");
}

// The default rule, the error-controlled grid (issue 15), chosen by the
// worker that solves the nominal, on a loose tolerance so that it stays small
// (19 knots after 4 passes on the F-4): the same knots and splines as the
// local run, to 1e-9, and the same record of the grid.
TEST_F(ClusterTest, SmallF4ToleranceGridJobMatchesLocalRun) {
  core::ProblemOptions options;
  options.grid_points = 0;
  auto tolerance = core::ParseTableTolerance(kLooseTableTolerance);
  ASSERT_TRUE(tolerance.ok()) << tolerance.status();
  options.table_tolerance = *tolerance;
  const nlohmann::json table = ExpectJobMatchesLocalRun(
      std::string("--table-tolerance ") + kLooseTableTolerance, options);
  ASSERT_FALSE(table.is_null());
  const nlohmann::json& grid = table.at("energy_grid");
  EXPECT_EQ(grid.at("rule"), "tolerance");
  EXPECT_EQ(grid.at("tolerance_met"), true) << grid.dump(1);
  EXPECT_GT(grid.at("passes").get<int>(), 1) << "the grid was not refined: " << grid.dump(1);
  EXPECT_GT(grid.at("points").get<int>(), core::kInitialIntervals + 1);
  EXPECT_DOUBLE_EQ(grid.at("tolerance").at("h_ft").get<double>(), tolerance->h_ft);
}

// A later job of the same aircraft and nominal problem takes the stored
// nominal path (core::ReuseNominal in the worker) instead of solving it: on
// another grid its table is the table of a cold solve bit for bit, and
// --no-reuse-nominal solves from cold.
TEST_F(ClusterTest, LaterJobReusesTheStoredNominalWithIdenticalGains) {
  auto run = [&](const std::string& flags) -> std::string {
    const ShellRun submitted = Gtgen("submit --aircraft f4 " + flags + " --json");
    EXPECT_EQ(submitted.exit_code, 0) << submitted.out;
    if (submitted.exit_code != 0) return "";
    const std::string job = nlohmann::json::parse(submitted.out).at("job_id").get<std::string>();
    const ShellRun watched = Gtgen("watch " + job + " 2>&1");
    EXPECT_EQ(watched.exit_code, 0) << watched.out;
    return job;
  };
  auto exported = [&](const std::string& job) {
    const std::string out = dir_ + "/table-" + job + ".json";
    const ShellRun e = Gtgen("export " + job + " --format json --out '" + out + "'");
    EXPECT_EQ(e.exit_code, 0) << e.out;
    std::ifstream file(out);
    return nlohmann::json::parse(file);
  };
  const std::string first = run("--grid 4");
  const std::string reused = run("--grid 5");
  const std::string cold = run("--grid 5 --no-reuse-nominal");
  ASSERT_FALSE(first.empty() || reused.empty() || cold.empty());
  const nlohmann::json a = exported(first), b = exported(reused), c = exported(cold);
  EXPECT_EQ(a["nominal"]["reused_from"], "");
  EXPECT_EQ(b["nominal"]["reused_from"], "job " + first);
  EXPECT_EQ(b["nominal"]["solves"], 0);
  EXPECT_EQ(c["nominal"]["reused_from"], "");
  EXPECT_GT(c["nominal"]["solves"].get<int>(), 0);
  ASSERT_EQ(b["gains"].size(), 5u);
  EXPECT_TRUE(b["gains"] == c["gains"]) << "reused and cold tables differ";
  EXPECT_TRUE(b["splines"] == c["splines"]);
  EXPECT_EQ(b["liftoff_energy_ft"], a["liftoff_energy_ft"]);
  EXPECT_EQ(b["range_ft"], c["range_ft"]);
}

// A 3-D job (issue 16) on the two-worker cluster: the heading chains, then
// their members' neighbor tasks planned as each chain is stored; the table
// equals `gtgen local`'s, queried between knots in energy and between
// lattice headings, at negative headings by mirror symmetry, and
// OUT_OF_RANGE beyond the lattice's covered heading.
TEST_F(ClusterTest, SmallF4LatticeJobMatchesLocalRun) {
  constexpr int kLatticeGrid = 6;
  const std::string headings = "0,5,10";
  const ShellRun submitted = Gtgen("submit --aircraft f4 --grid " + std::to_string(kLatticeGrid) +
                                   " --heading-to-go-deg " + headings + " --json");
  ASSERT_EQ(submitted.exit_code, 0) << submitted.out;
  const std::string job = nlohmann::json::parse(submitted.out).at("job_id").get<std::string>();
  auto aircraft = core::Aircraft::Load("f4");
  ASSERT_TRUE(aircraft.ok()) << aircraft.status();
  core::ProblemOptions options;
  options.grid_points = kLatticeGrid;
  options.heading_to_go_deg = {0.0, 5.0, 10.0};
  auto local = core::RunLocal(*aircraft, options, 1);
  ASSERT_TRUE(local.ok()) << local.status();
  ASSERT_NE(local->lattice(), nullptr);

  const auto deadline = std::chrono::steady_clock::now() + kJobTimeout;
  nlohmann::json status;
  while (std::chrono::steady_clock::now() < deadline) {
    const ShellRun s = Gtgen("status " + job + " --json");
    ASSERT_EQ(s.exit_code, 0) << s.out;
    status = nlohmann::json::parse(s.out);
    if (status["state"] != "RUNNING" && status["state"] != "QUEUED") break;
    std::this_thread::sleep_for(std::chrono::milliseconds(500));
  }
  ASSERT_EQ(status["state"], "DONE") << status.dump(1);

  const auto& pts = local->points();
  for (size_t i = 0; i + 1 < pts.size(); ++i) {
    const double e = std::sqrt(pts[i].energy_to_go_ft * pts[i + 1].energy_to_go_ft);
    const double covered = local->lattice()->CoveredHeadingDeg(e);
    for (double psi : {0.0, 0.5 * covered, -0.5 * covered, covered}) {
      char arg[128];
      std::snprintf(arg, sizeof(arg), " --energy-to-go %.17g --heading-to-go-deg %.17g", e, psi);
      const ShellRun q = Gtgen("query " + job + arg + " --json");
      ASSERT_EQ(q.exit_code, 0) << arg << ": " << q.out;
      const nlohmann::json j = nlohmann::json::parse(q.out);
      auto expected = local->Query(e, psi);
      ASSERT_TRUE(expected.ok()) << expected.status();
      const std::string at = arg;
      ExpectRelativelyNear(j["cl"], expected->cl, "cl" + at);
      ExpectRelativelyNear(j["dcl_dh_per_ft"], expected->dcl_dh_per_ft, "dcl_dh_per_ft" + at);
      ExpectRelativelyNear(j["u_v"], expected->u_v, "u_v" + at);
      ExpectRelativelyNear(j["u_h"], expected->u_h, "u_h" + at);
      ExpectRelativelyNear(j["mu_rad"], expected->mu_rad, "mu_rad" + at);
      ExpectRelativelyNear(j["dmu_dpsi_rad_per_rad"], expected->dmu_dpsi_rad_per_rad,
                           "dmu_dpsi_rad_per_rad" + at);
      ExpectRelativelyNear(j["exact_dmu_dpsi_rad_per_rad"], expected->exact_dmu_dpsi_rad_per_rad,
                           "exact_dmu_dpsi_rad_per_rad" + at);
    }
  }
  // Beyond the covered heading near the dash point: OUT_OF_RANGE naming it.
  char arg[128];
  std::snprintf(arg, sizeof(arg), " --energy-to-go %.17g --heading-to-go-deg 10",
                pts.back().energy_to_go_ft);
  const ShellRun outside = Gtgen("query " + job + arg + " 2>&1");
  EXPECT_NE(outside.exit_code, 0);
  EXPECT_THAT(outside.out, ::testing::HasSubstr("heading_to_go_deg"));
  // The exported document's lattice is the local one.
  const std::string out = dir_ + "/lattice.json";
  ASSERT_EQ(Gtgen("export " + job + " --format json --out '" + out + "'").exit_code, 0);
  std::ifstream file(out);
  auto table = core::GainTable::FromJson(nlohmann::json::parse(file));
  ASSERT_TRUE(table.ok()) << table.status();
  ASSERT_NE(table->lattice(), nullptr);
  EXPECT_EQ(table->lattice()->points().size(), local->lattice()->points().size());
  EXPECT_EQ(table->metadata()["lattice"]["points"], local->metadata()["lattice"]["points"]);
  // The database carries the same fields as the document's `gains`.
  std::ifstream again(out);
  const nlohmann::json document = nlohmann::json::parse(again);
  ExpectRowsAreTheGainsEntries(GainPointRows(dir_ + "/gtgen.db", job), document.at("gains"));
}

}  // namespace
}  // namespace gtgen
