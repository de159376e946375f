#include "storage/store.h"

#include <sqlite3.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <functional>
#include <filesystem>
#include <limits>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

namespace gtgen::storage {
namespace {

constexpr int kMaxAttempts = 3;
constexpr int64_t kLeaseMs = 1000;

AircraftRecord TestAircraft() {
  return {"test-jet", R"({"name": "test-jet", "tables": {"cd0": "cd0.csv"}})",
          {{"cd0.csv", "mach,cd0\n0.2,0.02\n"}}};
}

std::unique_ptr<Store> OpenMemory() {
  auto store = Store::Open(":memory:");
  EXPECT_TRUE(store.ok()) << store.status();
  return std::move(*store);
}

int64_t CreateTestJob(Store* store, int64_t now_ms = 1000) {
  NewTask nominal;
  nominal.payload_json = R"({"heading_to_go_deg": 0})";
  auto id = store->CreateJob(TestAircraft(), R"({"grid_points": 2})", 11, {nominal}, now_ms);
  EXPECT_TRUE(id.ok()) << id.status();
  return *id;
}

SolutionRecord FakeSolution(const std::string& result_json, bool converged = true) {
  SolutionRecord s;
  s.converged = converged;
  s.termination = converged ? "converged" : "max_iterations";
  s.iterations = 3;
  s.residual_norm = 1e-12;
  s.wall_s = 0.25;
  s.result_json = result_json;
  return s;
}

std::vector<NewTask> NeighborTasks(int grid_points) {
  std::vector<NewTask> tasks;
  const char* names[] = {"center", "plus_h", "minus_h", "plus_gamma", "minus_gamma"};
  for (int g = 0; g < grid_points; ++g) {
    for (const char* p : names) {
      NewTask t;
      t.kind = TaskKind::kNeighbor;
      t.grid_index = g;
      t.perturbation = p;
      t.payload_json = std::string(R"({"grid_index": )") + std::to_string(g) + "}";
      tasks.push_back(t);
    }
  }
  return tasks;
}

int64_t CreateSharingJob(Store* store, const AircraftRecord& aircraft, const std::string& key,
                         bool waits, int64_t now_ms = 1000) {
  NewTask nominal;
  nominal.payload_json = R"({"heading_to_go_deg": 0})";
  auto id = store->CreateJob(aircraft, R"({"grid_points": 2})", 11, {nominal}, now_ms,
                             NominalSharing{key, waits});
  EXPECT_TRUE(id.ok()) << id.status();
  return *id;
}

TEST(Store, MemoryDatabaseIsAtCurrentSchemaVersion) {
  auto store = OpenMemory();
  auto version = store->SchemaVersion();
  ASSERT_TRUE(version.ok());
  EXPECT_EQ(*version, kSchemaVersion);
}

class TempDir : public ::testing::Test {
 protected:
  void SetUp() override {
    char pattern[] = "/tmp/gtgen_store_test_XXXXXX";
    ASSERT_NE(mkdtemp(pattern), nullptr);
    dir_ = pattern;
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }
  std::string Path(const std::string& name) const { return dir_ + "/" + name; }
  std::string dir_;
};

using StoreFile = TempDir;

TEST_F(StoreFile, ReopeningKeepsJobsAndUsesWal) {
  int64_t job_id = 0;
  {
    auto store = Store::Open(Path("gtgen.db"));
    ASSERT_TRUE(store.ok()) << store.status();
    job_id = CreateTestJob(store->get());
  }
  auto store = Store::Open(Path("gtgen.db"));
  ASSERT_TRUE(store.ok()) << store.status();
  auto job = (*store)->GetJob(job_id);
  ASSERT_TRUE(job.ok()) << job.status();
  EXPECT_EQ(job->state, JobState::kQueued);
  EXPECT_EQ(job->aircraft_name, "test-jet");
  EXPECT_TRUE(std::filesystem::exists(Path("gtgen.db-wal")));
}

// The gain_points table as schema versions 1 to 3 had it.
constexpr const char* kVersionThreeGainPoints = R"sql(
CREATE TABLE gain_points_v3 (
  job_id INTEGER NOT NULL REFERENCES jobs(id),
  heading_index INTEGER NOT NULL,
  grid_index INTEGER NOT NULL,
  heading_to_go_deg REAL NOT NULL,
  energy_ft REAL NOT NULL,
  energy_to_go_ft REAL NOT NULL,
  time_s REAL NOT NULL,
  h_ft REAL NOT NULL,
  gamma_rad REAL NOT NULL,
  cl REAL NOT NULL,
  dcl_dh_per_ft REAL NOT NULL,
  dcl_dgamma_per_rad REAL NOT NULL,
  agreement_digits_h REAL NOT NULL,
  agreement_digits_gamma REAL NOT NULL,
  exact_dcl_dh_per_ft REAL NOT NULL,
  exact_dcl_dgamma_per_rad REAL NOT NULL,
  PRIMARY KEY (job_id, heading_index, grid_index)
);
INSERT INTO gain_points_v3 SELECT job_id, heading_index, grid_index, heading_to_go_deg,
  energy_ft, energy_to_go_ft, time_s, h_ft, gamma_rad, cl, dcl_dh_per_ft, dcl_dgamma_per_rad,
  agreement_digits_h, agreement_digits_gamma, exact_dcl_dh_per_ft, exact_dcl_dgamma_per_rad
  FROM gain_points;
DROP TABLE gain_points;
ALTER TABLE gain_points_v3 RENAME TO gain_points;
)sql";

// The solutions columns schema 5 dropped, as versions 1 to 4 had them (the
// node data of each stored solution, here a fixed stand-in).
const std::vector<std::string> kVersionFourSolutions = {
    "ALTER TABLE solutions ADD COLUMN node_times_s_json TEXT NOT NULL DEFAULT '[0, 1]'",
    "ALTER TABLE solutions ADD COLUMN nodes_json TEXT NOT NULL DEFAULT '[[1, 2, 3, 4, 5, 6]]'"};

// Schema 8's tasks table (its state CHECK as comparisons) rebuilt as schema
// 7's (an IN list): the first step of every downgrade below schema 8.
const std::vector<std::string> kVersionEightTasks = {
    R"sql(CREATE TABLE tasks_v7 (
  id INTEGER PRIMARY KEY AUTOINCREMENT,
  job_id INTEGER NOT NULL REFERENCES jobs(id),
  kind TEXT NOT NULL CHECK (kind IN ('nominal','neighbor')),
  heading_index INTEGER NOT NULL,
  grid_index INTEGER NOT NULL,
  perturbation TEXT NOT NULL,
  payload_json TEXT NOT NULL,
  state TEXT NOT NULL CHECK (state IN ('QUEUED','LEASED','DONE','FAILED','CANCELLED')),
  attempts INTEGER NOT NULL DEFAULT 0,
  lease_owner TEXT NOT NULL DEFAULT '',
  lease_deadline_unix_ms INTEGER NOT NULL DEFAULT 0,
  error TEXT NOT NULL DEFAULT '',
  created_unix_ms INTEGER NOT NULL,
  updated_unix_ms INTEGER NOT NULL,
  UNIQUE (job_id, kind, heading_index, grid_index, perturbation)
))sql",
    "INSERT INTO tasks_v7 SELECT * FROM tasks",
    "DROP TABLE tasks",
    "ALTER TABLE tasks_v7 RENAME TO tasks",
    "CREATE INDEX tasks_by_state ON tasks(state, job_id, id)"};

// kVersionEightTasks followed by `more`.
std::vector<std::string> DowngradeBelowEight(std::vector<std::string> more) {
  std::vector<std::string> out = kVersionEightTasks;
  out.insert(out.end(), more.begin(), more.end());
  return out;
}

// What schema 7 dropped (tasks_by_job), put back: the next step of every
// downgrade below schema 7.
const char* const kVersionSevenIndex = "CREATE INDEX tasks_by_job ON tasks(job_id, state)";

// What schema 6 added (reduction_records), undone: the next step of every
// downgrade below schema 6.
const char* const kVersionSixReductions = "DROP TABLE reduction_records";

// Runs each statement of `sql` on the file `path`, outside the Store.
void ExecOnFile(const std::string& path, const std::vector<std::string>& sql) {
  sqlite3* db = nullptr;
  ASSERT_EQ(sqlite3_open(path.c_str(), &db), SQLITE_OK);
  for (const std::string& statement : sql) {
    char* error = nullptr;
    const int rc = sqlite3_exec(db, statement.c_str(), nullptr, nullptr, &error);
    EXPECT_EQ(rc, SQLITE_OK) << statement << ": " << (error ? error : "");
    sqlite3_free(error);
  }
  sqlite3_close(db);
}

// The number `sql` selects from the file `path` (outside the Store).
int64_t CountOnFile(const std::string& path, const std::string& sql) {
  sqlite3* db = nullptr;
  EXPECT_EQ(sqlite3_open(path.c_str(), &db), SQLITE_OK);
  sqlite3_stmt* st = nullptr;
  EXPECT_EQ(sqlite3_prepare_v2(db, sql.c_str(), -1, &st, nullptr), SQLITE_OK) << sql;
  int64_t n = -1;
  if (sqlite3_step(st) == SQLITE_ROW) n = sqlite3_column_int64(st, 0);
  sqlite3_finalize(st);
  sqlite3_close(db);
  return n;
}

// A job RUNNING (its nominal task leased) in `store`.
int64_t CreateRunningJob(Store* store) {
  const int64_t job_id = CreateTestJob(store);
  auto w = store->RegisterWorker("host", 1, 1, 1000);
  EXPECT_TRUE(w.ok()) << w.status();
  EXPECT_TRUE(store->LeaseTask(*w, 1100, kLeaseMs).ok());
  return job_id;
}

// A symmetric point, each field its own value.
GainPointRecord SymmetricPoint(int grid_index) {
  GainPointRecord p;
  p.heading_index = 0;
  p.grid_index = grid_index;
  double next = 100.0 * (grid_index + 1);
  for (auto& [name, value] : std::vector<std::pair<std::string, double*>>{
           {"heading_to_go_deg", &p.heading_to_go_deg}, {"energy_ft", &p.energy_ft},
           {"energy_to_go_ft", &p.energy_to_go_ft}, {"time_s", &p.time_s}, {"h_ft", &p.h_ft},
           {"gamma_rad", &p.gamma_rad}, {"cl", &p.cl}, {"dcl_dh_per_ft", &p.dcl_dh_per_ft},
           {"dcl_dgamma_per_rad", &p.dcl_dgamma_per_rad},
           {"agreement_digits_h", &p.agreement_digits_h},
           {"agreement_digits_gamma", &p.agreement_digits_gamma},
           {"exact_dcl_dh_per_ft", &p.exact_dcl_dh_per_ft},
           {"exact_dcl_dgamma_per_rad", &p.exact_dcl_dgamma_per_rad}}) {
    *value = (next += 0.5);
  }
  return p;
}

// A lattice point at heading index 1, each field its own value; no psi
// digits where `psi_applies` is false.
GainPointRecord LatticePoint(int grid_index, bool psi_applies) {
  GainPointRecord p = SymmetricPoint(grid_index);
  p.heading_index = 1;
  p.heading_to_go_deg = 15.0;
  LatticeGainFields f;
  double next = -7.0 * (grid_index + 1);
  for (double* v : {&f.u_v, &f.u_h, &f.mu_rad, &f.du_v_dh_per_ft, &f.du_v_dgamma_per_rad,
                    &f.du_v_dpsi_per_rad, &f.du_h_dh_per_ft, &f.du_h_dgamma_per_rad,
                    &f.du_h_dpsi_per_rad, &f.exact_du_v_dh_per_ft,
                    &f.exact_du_v_dgamma_per_rad, &f.exact_du_v_dpsi_per_rad,
                    &f.exact_du_h_dh_per_ft, &f.exact_du_h_dgamma_per_rad,
                    &f.exact_du_h_dpsi_per_rad, &f.dcl_dpsi_per_rad, &f.dmu_dh_rad_per_ft,
                    &f.dmu_dgamma_rad_per_rad, &f.dmu_dpsi_rad_per_rad,
                    &f.exact_dcl_dpsi_per_rad, &f.exact_dmu_dh_rad_per_ft,
                    &f.exact_dmu_dgamma_rad_per_rad, &f.exact_dmu_dpsi_rad_per_rad,
                    &f.agreement_digits_psi}) {
    *v = (next -= 0.25);
  }
  if (!psi_applies) f.agreement_digits_psi = std::numeric_limits<double>::quiet_NaN();
  p.lattice = f;
  return p;
}

// `got` has every column of `want`, the same value or both NULL.
void ExpectSameColumns(const GainPointRecord& got, const GainPointRecord& want) {
  const auto g = GainPointColumnValues(got), w = GainPointColumnValues(want);
  ASSERT_EQ(g.size(), w.size());
  for (size_t c = 0; c < g.size(); ++c) {
    EXPECT_EQ(g[c].first, w[c].first);
    EXPECT_EQ(g[c].second, w[c].second) << "point (" << want.heading_index << ", "
                                        << want.grid_index << "): " << w[c].first;
  }
  EXPECT_EQ(got.lattice.has_value(), want.lattice.has_value());
}

// Schema 4: a 3-D point's lattice fields and a symmetric point's NULLs are
// stored and read back, field by field; a field that does not apply is NULL.
TEST_F(StoreFile, GainPointsRoundTripWithTheirLatticeFieldsOrNull) {
  const std::string path = Path("points.db");
  int64_t job_id = 0;
  const GainPointRecord symmetric = SymmetricPoint(0);
  const GainPointRecord lattice = LatticePoint(1, /*psi_applies=*/true);
  GainPointRecord heading_zero = LatticePoint(2, /*psi_applies=*/false);
  heading_zero.heading_index = 0;
  heading_zero.agreement_digits_gamma = std::numeric_limits<double>::quiet_NaN();
  {
    auto store = Store::Open(path);
    ASSERT_TRUE(store.ok()) << store.status();
    job_id = CreateRunningJob(store->get());
    ASSERT_TRUE((*store)->FinishJob(job_id, "{}", {symmetric, lattice, heading_zero}, 2000).ok());
  }
  auto store = Store::Open(path);
  ASSERT_TRUE(store.ok()) << store.status();
  auto points = (*store)->GetGainPoints(job_id);
  ASSERT_TRUE(points.ok()) << points.status();
  ASSERT_EQ(points->size(), 3u);  // ordered by heading, then grid index
  ExpectSameColumns((*points)[0], symmetric);
  ExpectSameColumns((*points)[1], heading_zero);
  ExpectSameColumns((*points)[2], lattice);
  EXPECT_FALSE((*points)[0].lattice.has_value());
  ASSERT_TRUE((*points)[2].lattice.has_value());
  EXPECT_EQ((*points)[2].lattice->u_v, lattice.lattice->u_v);
  EXPECT_EQ((*points)[2].lattice->agreement_digits_psi, lattice.lattice->agreement_digits_psi);
  EXPECT_TRUE(std::isnan((*points)[1].lattice->agreement_digits_psi));
  EXPECT_TRUE(std::isnan((*points)[1].agreement_digits_gamma));
  store->reset();
  // NULL in the file, not a zero: every lattice column of the symmetric
  // point, the two digits that do not apply, nothing else.
  EXPECT_EQ(CountOnFile(path, "SELECT COUNT(*) FROM gain_points WHERE grid_index = 0 AND "
                              "u_v IS NULL AND mu_rad IS NULL AND agreement_digits_psi IS NULL "
                              "AND exact_dmu_dpsi_rad_per_rad IS NULL"),
            1);
  EXPECT_EQ(CountOnFile(path, "SELECT COUNT(*) FROM gain_points WHERE grid_index = 2 AND "
                              "agreement_digits_psi IS NULL AND agreement_digits_gamma IS NULL "
                              "AND u_v IS NOT NULL AND agreement_digits_h IS NOT NULL"),
            1);
  EXPECT_EQ(CountOnFile(path, "SELECT COUNT(*) FROM gain_points WHERE grid_index = 1 AND "
                              "agreement_digits_psi IS NOT NULL"),
            1);
}

// A database of schema version 3 (gain points without lattice fields, their
// digits NOT NULL) is migrated when opened: its points are kept as they were,
// with NULL lattice fields, and a 3-D job's points can be stored beside them.
TEST_F(StoreFile, AVersionThreeDatabaseIsMigratedKeepingItsGainPoints) {
  const std::string path = Path("v3.db");
  int64_t old_job = 0;
  const std::vector<GainPointRecord> old_points = {SymmetricPoint(0), SymmetricPoint(1)};
  {
    auto store = Store::Open(path);
    ASSERT_TRUE(store.ok()) << store.status();
    old_job = CreateRunningJob(store->get());
    ASSERT_TRUE((*store)->FinishJob(old_job, "{}", old_points, 2000).ok());
  }
  std::vector<std::string> downgrade =
      DowngradeBelowEight({kVersionSevenIndex, kVersionSixReductions});
  downgrade.insert(downgrade.end(), kVersionFourSolutions.begin(), kVersionFourSolutions.end());
  downgrade.push_back(kVersionThreeGainPoints);
  downgrade.push_back("PRAGMA user_version = 3");
  ExecOnFile(path, downgrade);
  ASSERT_EQ(CountOnFile(path, "SELECT COUNT(*) FROM pragma_table_info('gain_points')"), 16);
  ASSERT_EQ(CountOnFile(path, "SELECT COUNT(*) FROM pragma_table_info('solutions') WHERE "
                              "name IN ('nodes_json', 'node_times_s_json')"),
            2);
  auto store = Store::Open(path);
  ASSERT_TRUE(store.ok()) << store.status();
  EXPECT_EQ(*(*store)->SchemaVersion(), kSchemaVersion);
  auto points = (*store)->GetGainPoints(old_job);
  ASSERT_TRUE(points.ok()) << points.status();
  ASSERT_EQ(points->size(), old_points.size());
  for (size_t k = 0; k < old_points.size(); ++k) ExpectSameColumns((*points)[k], old_points[k]);
  const int64_t new_job = CreateRunningJob(store->get());
  const GainPointRecord lattice = LatticePoint(0, /*psi_applies=*/true);
  ASSERT_TRUE((*store)->FinishJob(new_job, "{}", {lattice}, 3000).ok());
  auto stored = (*store)->GetGainPoints(new_job);
  ASSERT_TRUE(stored.ok() && stored->size() == 1u) << stored.status();
  ExpectSameColumns((*stored)[0], lattice);
  store->reset();
  // Schema 5: the node columns are gone (the nodes are in result_json).
  EXPECT_EQ(CountOnFile(path, "SELECT COUNT(*) FROM pragma_table_info('solutions') WHERE "
                              "name IN ('nodes_json', 'node_times_s_json')"),
            0);
}

// A database of schema version 4 (solutions with their node data beside
// result_json) is migrated: the node columns are dropped, and every solution
// keeps its result document and summary.
TEST_F(StoreFile, AVersionFourDatabaseIsMigratedWithoutTheNodeColumns) {
  const std::string path = Path("v4.db");
  int64_t job_id = 0;
  {
    auto store = Store::Open(path);
    ASSERT_TRUE(store.ok()) << store.status();
    job_id = CreateTestJob(store->get());
    auto w = (*store)->RegisterWorker("host", 1, 1, 1000);
    auto nominal = (*store)->LeaseTask(*w, 1100, kLeaseMs);
    ASSERT_TRUE(nominal.ok() && nominal->has_value());
    ASSERT_TRUE((*store)->CompleteTask(*w, (*nominal)->id, FakeSolution(R"({"kept": 1})"), {}, 1200)
                    .ok());
  }
  std::vector<std::string> downgrade =
      DowngradeBelowEight({kVersionSevenIndex, kVersionSixReductions});
  downgrade.insert(downgrade.end(), kVersionFourSolutions.begin(), kVersionFourSolutions.end());
  downgrade.push_back("PRAGMA user_version = 4");
  ExecOnFile(path, downgrade);
  auto store = Store::Open(path);
  ASSERT_TRUE(store.ok()) << store.status();
  EXPECT_EQ(*(*store)->SchemaVersion(), kSchemaVersion);
  auto solutions = (*store)->GetSolutions(job_id);
  ASSERT_TRUE(solutions.ok()) << solutions.status();
  ASSERT_EQ(solutions->size(), 1u);
  EXPECT_EQ((*solutions)[0].solution.result_json, R"({"kept": 1})");
  EXPECT_EQ((*solutions)[0].solution.termination, "converged");
  EXPECT_EQ((*solutions)[0].solution.iterations, 3);
  store->reset();
  EXPECT_EQ(CountOnFile(path, "SELECT COUNT(*) FROM pragma_table_info('solutions') WHERE "
                              "name IN ('nodes_json', 'node_times_s_json')"),
            0);
}

// A neighbor solution's reduction record (schema 6) is stored with it, in
// its transaction, and read back by the reduction's load instead of its
// document (bytes as given, NULs included); a solution that did not converge
// is read with its document as well. A database of schema version 5 (no
// records) is migrated keeping every solution: its results load as before,
// with their documents and no record.
TEST_F(StoreFile, ReductionRecordsAreStoredApartAndAVersionFiveDatabaseKeepsItsSolutions) {
  const std::string path = Path("v5.db");
  int64_t job_id = 0;
  std::string w;
  const std::string record = std::string("\x08\x01\x00\x12\x03", 5) + "abc";
  {
    auto store = Store::Open(path);
    ASSERT_TRUE(store.ok()) << store.status();
    job_id = CreateTestJob(store->get());
    auto worker = (*store)->RegisterWorker("host", 1, 1, 1000);
    ASSERT_TRUE(worker.ok());
    w = *worker;
    auto nominal = (*store)->LeaseTask(w, 1100, kLeaseMs);
    ASSERT_TRUE(nominal.ok() && nominal->has_value());
    CompletionEffects plan;
    plan.new_tasks = NeighborTasks(1);  // 5 neighbor tasks
    ASSERT_TRUE(
        (*store)->CompleteTask(w, (*nominal)->id, FakeSolution(R"({"nominal": 1})"), plan, 1200).ok());
    // Two without a record (as before schema 6).
    for (int i = 0; i < 2; ++i) {
      auto t = (*store)->LeaseTask(w, 1300 + i, kLeaseMs);
      ASSERT_TRUE(t.ok() && t->has_value());
      ASSERT_TRUE((*store)->CompleteTask(w, (*t)->id, FakeSolution("{\"old\": " + std::to_string(i) + "}"),
                                         {}, 1400 + i)
                      .ok());
    }
  }
  ExecOnFile(path, DowngradeBelowEight(
                        {kVersionSevenIndex, kVersionSixReductions, "PRAGMA user_version = 5"}));
  ASSERT_EQ(CountOnFile(path, "SELECT COUNT(*) FROM sqlite_master WHERE name = 'reduction_records'"), 0);
  auto store = Store::Open(path);
  ASSERT_TRUE(store.ok()) << store.status();
  EXPECT_EQ(*(*store)->SchemaVersion(), kSchemaVersion);
  // The rest: two with a record (one not converged), one without.
  for (int i = 0; i < 3; ++i) {
    auto t = (*store)->LeaseTask(w, 1500 + i, kLeaseMs);
    ASSERT_TRUE(t.ok() && t->has_value());
    SolutionRecord s = FakeSolution("{\"new\": " + std::to_string(i) + "}", /*converged=*/i != 1);
    if (i < 2) s.reduction_record = record;
    auto done = (*store)->CompleteTasks(w, {TaskCompletion{(*t)->id, 0, s, nullptr}}, 1600 + i);
    ASSERT_TRUE(done.ok() && done->size() == 1u && (*done)[0].ok()) << done.status();
  }
  auto inputs = (*store)->LoadJobInputs(job_id);
  ASSERT_TRUE(inputs.ok()) << inputs.status();
  ASSERT_EQ(inputs->neighbor_tasks.size(), 5u);
  ASSERT_EQ(inputs->neighbor_reduction_record.size(), 5u);
  const std::vector<std::string> documents = {R"({"old": 0})", R"({"old": 1})", "",
                                              R"({"new": 1})", R"({"new": 2})"};
  const std::vector<std::string> records = {"", "", record, record, ""};
  const std::vector<bool> converged = {true, true, true, false, true};
  for (size_t i = 0; i < 5; ++i) {
    SCOPED_TRACE(i);
    EXPECT_EQ(inputs->neighbor_result_json[i], documents[i]);
    EXPECT_EQ(inputs->neighbor_reduction_record[i], records[i]);
    EXPECT_EQ(inputs->neighbor_converged[i], converged[i]);
  }
  // Every document is kept in solutions, the records beside them.
  auto solutions = (*store)->GetSolutions(job_id);
  ASSERT_TRUE(solutions.ok()) << solutions.status();
  ASSERT_EQ(solutions->size(), 6u);
  EXPECT_EQ((*solutions)[0].solution.result_json, R"({"nominal": 1})");
  EXPECT_EQ((*solutions)[1].solution.result_json, R"({"old": 0})");
  EXPECT_EQ((*solutions)[3].solution.result_json, R"({"new": 0})");
  EXPECT_EQ((*solutions)[3].solution.reduction_record, record);
  EXPECT_EQ((*solutions)[5].solution.reduction_record, "");
  EXPECT_EQ((*solutions)[1].solution.iterations, 3);
  store->reset();
  EXPECT_EQ(CountOnFile(path, "SELECT COUNT(*) FROM reduction_records"), 2);
}

// A database of schema version 7 (the tasks' state CHECK an IN list) is
// migrated when opened: the tasks table is rebuilt with every row as it was
// (the same ids and fields, the AUTOINCREMENT sequence kept), the solutions
// and records that refer to its rows still do, and the CHECK still refuses a
// state that is not one.
TEST_F(StoreFile, AVersionSevenDatabaseIsMigratedKeepingEveryTaskRow) {
  const std::string path = Path("v7.db");
  int64_t job_id = 0;
  std::string w;
  {
    auto store = Store::Open(path);
    ASSERT_TRUE(store.ok()) << store.status();
    job_id = CreateTestJob(store->get());
    auto worker = (*store)->RegisterWorker("host", 1, 1, 1000);
    ASSERT_TRUE(worker.ok());
    w = *worker;
    auto nominal = (*store)->LeaseTask(w, 1100, kLeaseMs);
    ASSERT_TRUE(nominal.ok() && nominal->has_value());
    CompletionEffects plan;
    plan.new_tasks = NeighborTasks(2);  // 10 neighbor tasks
    ASSERT_TRUE((*store)->CompleteTask(w, (*nominal)->id, FakeSolution("{}"), plan, 1200).ok());
    auto batch = (*store)->LeaseTasks(w, 1300, kLeaseMs, 4);
    ASSERT_TRUE(batch.ok() && batch->size() == 4u) << batch.status();
    SolutionRecord with_record = FakeSolution("{}");
    with_record.reduction_record = "record";
    auto done = (*store)->CompleteTasks(
        w, {TaskCompletion{(*batch)[0].id, 0, with_record, nullptr}}, 1400);
    ASSERT_TRUE(done.ok() && (*done)[0].ok()) << done.status();
  }
  const std::string all_rows =
      "SELECT group_concat(id || '|' || job_id || '|' || kind || '|' || heading_index || '|' || "
      "grid_index || '|' || perturbation || '|' || payload_json || '|' || state || '|' || "
      "attempts || '|' || lease_owner || '|' || lease_deadline_unix_ms || '|' || error || '|' || "
      "created_unix_ms || '|' || updated_unix_ms, ';') FROM (SELECT * FROM tasks ORDER BY id)";
  const auto rows_on_file = [&] {
    sqlite3* db = nullptr;
    EXPECT_EQ(sqlite3_open(path.c_str(), &db), SQLITE_OK);
    sqlite3_stmt* st = nullptr;
    EXPECT_EQ(sqlite3_prepare_v2(db, all_rows.c_str(), -1, &st, nullptr), SQLITE_OK);
    std::string out;
    if (sqlite3_step(st) == SQLITE_ROW) {
      out = reinterpret_cast<const char*>(sqlite3_column_text(st, 0));
    }
    sqlite3_finalize(st);
    sqlite3_close(db);
    return out;
  };
  std::vector<std::string> downgrade = kVersionEightTasks;
  downgrade.push_back("UPDATE sqlite_sequence SET seq = 500 WHERE name = 'tasks'");
  downgrade.push_back("PRAGMA user_version = 7");
  ExecOnFile(path, downgrade);
  ASSERT_EQ(CountOnFile(path, "SELECT COUNT(*) FROM sqlite_master WHERE name = 'tasks' AND "
                              "sql LIKE '%state IN (%'"),
            1);
  const std::string before = rows_on_file();
  ASSERT_FALSE(before.empty());

  auto store = Store::Open(path);
  ASSERT_TRUE(store.ok()) << store.status();
  EXPECT_EQ(*(*store)->SchemaVersion(), kSchemaVersion);
  EXPECT_EQ(rows_on_file(), before);
  EXPECT_EQ(CountOnFile(path, "SELECT COUNT(*) FROM sqlite_master WHERE name = 'tasks' AND "
                              "sql LIKE '%state IN (%'"),
            0);
  EXPECT_EQ(CountOnFile(path, "SELECT COUNT(*) FROM sqlite_master WHERE name = 'tasks_by_state'"),
            1);
  EXPECT_EQ(CountOnFile(path, "SELECT COUNT(*) FROM pragma_foreign_key_check"), 0);
  EXPECT_EQ(CountOnFile(path, "SELECT COUNT(*) FROM solutions s JOIN tasks t ON t.id = s.task_id"),
            2);
  EXPECT_EQ(CountOnFile(path, "SELECT COUNT(*) FROM reduction_records r JOIN tasks t ON "
                              "t.id = r.task_id"),
            1);
  auto job = (*store)->GetJob(job_id);
  ASSERT_TRUE(job.ok()) << job.status();
  EXPECT_EQ(job->tasks_total, 11);
  EXPECT_EQ(job->tasks_done, 2);
  EXPECT_EQ(job->tasks_running, 3);
  EXPECT_EQ(job->tasks_queued, 6);
  // The next task planned takes the next id of the kept sequence.
  const int64_t next_job = CreateTestJob(store->get());
  EXPECT_EQ(CountOnFile(path, "SELECT MIN(id) FROM tasks WHERE job_id = " +
                                  std::to_string(next_job)),
            501);
  // The CHECK still refuses a state that is not one.
  EXPECT_EQ(CountOnFile(path, "SELECT COUNT(*) FROM tasks WHERE state NOT IN ('QUEUED', "
                              "'LEASED', 'DONE', 'FAILED', 'CANCELLED')"),
            0);
  sqlite3* db = nullptr;
  ASSERT_EQ(sqlite3_open(path.c_str(), &db), SQLITE_OK);
  EXPECT_EQ(sqlite3_exec(db, "UPDATE tasks SET state = 'LOST' WHERE id = 1", nullptr, nullptr,
                         nullptr),
            SQLITE_CONSTRAINT);
  sqlite3_close(db);
  auto renewed = (*store)->LeaseTasks(w, 1500, kLeaseMs, 16);
  ASSERT_TRUE(renewed.ok()) << renewed.status();
  EXPECT_FALSE(renewed->empty());
}

// A database of schema version 6 (tasks indexed by job as well) is migrated
// when opened: the index goes, and the job's tasks are kept in their states
// (queued, leased, done), counted as before and leased on from where they were.
TEST_F(StoreFile, AVersionSixDatabaseIsMigratedKeepingItsTasksInTheirStates) {
  const std::string path = Path("v6.db");
  int64_t job_id = 0;
  std::string w;
  std::vector<int64_t> leased;
  {
    auto store = Store::Open(path);
    ASSERT_TRUE(store.ok()) << store.status();
    job_id = CreateTestJob(store->get());
    auto worker = (*store)->RegisterWorker("host", 1, 1, 1000);
    ASSERT_TRUE(worker.ok());
    w = *worker;
    auto nominal = (*store)->LeaseTask(w, 1100, kLeaseMs);
    ASSERT_TRUE(nominal.ok() && nominal->has_value());
    CompletionEffects plan;
    plan.new_tasks = NeighborTasks(4);  // 20 neighbor tasks
    ASSERT_TRUE((*store)->CompleteTask(w, (*nominal)->id, FakeSolution("{}"), plan, 1200).ok());
    auto batch = (*store)->LeaseTasks(w, 1300, kLeaseMs, 4);  // share 20 / 2 = 10: 4
    ASSERT_TRUE(batch.ok() && batch->size() == 4u) << batch.status();
    auto done = (*store)->CompleteTasks(
        w, {TaskCompletion{(*batch)[0].id, 0, FakeSolution("{}"), nullptr}}, 1400);
    ASSERT_TRUE(done.ok() && (*done)[0].ok()) << done.status();
    for (size_t i = 1; i < batch->size(); ++i) leased.push_back((*batch)[i].id);
  }
  ExecOnFile(path, DowngradeBelowEight({kVersionSevenIndex, "PRAGMA user_version = 6"}));
  ASSERT_EQ(CountOnFile(path, "SELECT COUNT(*) FROM sqlite_master WHERE name = 'tasks_by_job'"), 1);
  auto store = Store::Open(path);
  ASSERT_TRUE(store.ok()) << store.status();
  EXPECT_EQ(*(*store)->SchemaVersion(), kSchemaVersion);
  auto job = (*store)->GetJob(job_id);
  ASSERT_TRUE(job.ok()) << job.status();
  EXPECT_EQ(job->state, JobState::kRunning);
  EXPECT_EQ(job->tasks_total, 21);
  EXPECT_EQ(job->tasks_done, 2);  // the nominal and one neighbor task
  EXPECT_EQ(job->tasks_running, 3);
  EXPECT_EQ(job->tasks_queued, 16);
  // The leased ones stay the worker's; the next lease takes the oldest
  // queued tasks (16 / 2 = 8).
  auto renewed = (*store)->RenewLeases(w, leased, 1500, kLeaseMs);
  ASSERT_TRUE(renewed.ok()) << renewed.status();
  EXPECT_TRUE(renewed->empty());
  auto next = (*store)->LeaseTasks(w, 1600, kLeaseMs, 16);
  ASSERT_TRUE(next.ok()) << next.status();
  ASSERT_EQ(next->size(), 8u);
  EXPECT_EQ(next->front().id, leased.back() + 1);
  for (size_t i = 1; i < next->size(); ++i) EXPECT_EQ((*next)[i].id, (*next)[i - 1].id + 1);
  EXPECT_EQ((*store)->GetJob(job_id)->tasks_queued, 8);
  store->reset();
  EXPECT_EQ(CountOnFile(path, "SELECT COUNT(*) FROM sqlite_master WHERE name = 'tasks_by_job'"), 0);
  EXPECT_EQ(CountOnFile(path, "SELECT COUNT(*) FROM tasks"), 21);
  EXPECT_EQ(CountOnFile(path, "SELECT COUNT(*) FROM solutions"), 2);
}

// A database of schema version 1 (before jobs had a nominal key) is migrated
// when opened: its jobs keep their tasks and never wait for another nominal.
TEST_F(StoreFile, AVersionOneDatabaseIsMigrated) {
  int64_t old_job = 0;
  {
    auto store = Store::Open(Path("v1.db"));
    ASSERT_TRUE(store.ok()) << store.status();
    old_job = CreateTestJob(store->get());
  }
  {
    // Back to version 1: without what versions 2 to 6 changed.
    std::vector<std::string> downgrade =
        DowngradeBelowEight({kVersionSevenIndex, kVersionSixReductions});
    downgrade.insert(downgrade.end(), kVersionFourSolutions.begin(), kVersionFourSolutions.end());
    for (const char* sql : {kVersionThreeGainPoints, "ALTER TABLE jobs DROP COLUMN nominal_key",
                            "ALTER TABLE jobs DROP COLUMN waits_for_nominal",
                            "ALTER TABLE workers DROP COLUMN secret_sha256",
                            "PRAGMA user_version = 1"}) {
      downgrade.push_back(sql);
    }
    ExecOnFile(Path("v1.db"), downgrade);
  }
  auto store = Store::Open(Path("v1.db"));
  ASSERT_TRUE(store.ok()) << store.status();
  EXPECT_EQ(*(*store)->SchemaVersion(), kSchemaVersion);
  auto w = (*store)->RegisterWorker("a", 1, 1, 1000);
  // A new job of the same aircraft and "problem" as the old one's empty key
  // does not wait for it, nor the old one for the new.
  const int64_t fresh = CreateSharingJob(store->get(), TestAircraft(), "K", true);
  auto first = (*store)->LeaseTask(*w, 1100, kLeaseMs);
  ASSERT_TRUE(first.ok() && first->has_value()) << first.status();
  EXPECT_EQ((*first)->job_id, old_job);
  auto second = (*store)->LeaseTask(*w, 1100, kLeaseMs);
  ASSERT_TRUE(second.ok() && second->has_value()) << second.status();
  EXPECT_EQ((*second)->job_id, fresh);
}

TEST_F(StoreFile, NewerSchemaIsRefused) {
  {
    sqlite3* db = nullptr;
    ASSERT_EQ(sqlite3_open(Path("future.db").c_str(), &db), SQLITE_OK);
    ASSERT_EQ(sqlite3_exec(db, "PRAGMA user_version = 99", nullptr, nullptr, nullptr), SQLITE_OK);
    sqlite3_close(db);
  }
  auto store = Store::Open(Path("future.db"));
  ASSERT_FALSE(store.ok());
  EXPECT_EQ(store.status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_THAT(std::string(store.status().message()), ::testing::HasSubstr("99"));
}

TEST(Store, UnknownJobIsNotFound) {
  auto store = OpenMemory();
  auto job = store->GetJob(42);
  ASSERT_FALSE(job.ok());
  EXPECT_EQ(job.status().code(), absl::StatusCode::kNotFound);
  EXPECT_EQ(job.status().message(), "job 42 not found");
  EXPECT_EQ(store->CancelJob(42, 0).status().code(), absl::StatusCode::kNotFound);
  EXPECT_EQ(store->GetTable(42).status().code(), absl::StatusCode::kNotFound);
}

TEST(Store, AircraftIsStoredOnceAndLoadedBack) {
  auto store = OpenMemory();
  const int64_t a = CreateTestJob(store.get());
  const int64_t b = CreateTestJob(store.get());
  EXPECT_NE(a, b);
  auto context = store->LoadJobContext(b);
  ASSERT_TRUE(context.ok()) << context.status();
  EXPECT_EQ(context->aircraft.document_json, TestAircraft().document_json);
  EXPECT_EQ(context->aircraft.files, TestAircraft().files);
  EXPECT_EQ(context->options_json, R"({"grid_points": 2})");
  EXPECT_TRUE(context->nominal_result_json.empty());
}

// A 3-D job's lattice tasks go first to the worker that solved their grid
// point's heading chain (it keeps the members' arc matrices); a worker that
// solved none of the queued ones takes the oldest, as for any job.
TEST(Store, LatticeTasksGoFirstToTheWorkerThatSolvedTheirChain) {
  auto store = OpenMemory();
  ASSERT_GT(CreateTestJob(store.get()), 0);
  auto w1 = store->RegisterWorker("host-a", 11, 1, 1000);
  auto w2 = store->RegisterWorker("host-b", 12, 1, 1000);
  auto w3 = store->RegisterWorker("host-c", 13, 1, 1000);
  ASSERT_TRUE(w1.ok() && w2.ok() && w3.ok());
  auto nominal = store->LeaseTask(*w1, 2000, kLeaseMs);
  ASSERT_TRUE(nominal.ok() && nominal->has_value());
  CompletionEffects plan;
  for (int g = 0; g < 2; ++g) {
    NewTask chain;
    chain.kind = TaskKind::kNeighbor;
    chain.grid_index = g;
    chain.perturbation = "heading_chain";
    plan.new_tasks.push_back(chain);
  }
  plan.grid_json = R"({"energy_to_go_ft": [100, 10], "heading_to_go_deg": [0, 15]})";
  ASSERT_TRUE(store->CompleteTask(*w1, (*nominal)->id, FakeSolution("{}"), plan, 2100).ok());
  // Chain 0 to w1, chain 1 to w2; chain 1 finishes first, so its lattice
  // tasks are the older.
  auto c0 = store->LeaseTasks(*w1, 2200, kLeaseMs, 1);
  auto c1 = store->LeaseTasks(*w2, 2200, kLeaseMs, 1);
  ASSERT_TRUE(c0.ok() && c1.ok() && c0->size() == 1 && c1->size() == 1);
  ASSERT_EQ((*c0)[0].grid_index, 0);
  ASSERT_EQ((*c1)[0].grid_index, 1);
  auto members = [](int g) {
    CompletionEffects e;
    for (const char* p : {"plus_h", "minus_h", "plus_gamma", "minus_gamma", "plus_psi",
                          "minus_psi"}) {
      NewTask t;
      t.kind = TaskKind::kNeighbor;
      t.heading_index = 1;
      t.grid_index = g;
      t.perturbation = p;
      e.new_tasks.push_back(t);
    }
    for (const char* p : {"plus_psi", "minus_psi"}) {
      NewTask t;
      t.kind = TaskKind::kNeighbor;
      t.grid_index = g;
      t.perturbation = p;
      e.new_tasks.push_back(t);
    }
    return e;
  };
  ASSERT_TRUE(store->CompleteTask(*w2, (*c1)[0].id, FakeSolution("{}"), members(1), 2300).ok());
  ASSERT_TRUE(store->CompleteTask(*w1, (*c0)[0].id, FakeSolution("{}"), members(0), 2400).ok());
  // Three live workers, 16 queued: shares of 16 / 6 = 2.
  auto a = store->LeaseTasks(*w1, 3000, kLeaseMs, 16);
  auto b = store->LeaseTasks(*w2, 3000, kLeaseMs, 16);
  auto c = store->LeaseTasks(*w3, 3000, kLeaseMs, 16);
  ASSERT_TRUE(a.ok() && b.ok() && c.ok()) << a.status() << b.status() << c.status();
  ASSERT_FALSE(a->empty());
  ASSERT_FALSE(b->empty());
  ASSERT_FALSE(c->empty());
  for (const TaskRecord& t : *a) EXPECT_EQ(t.grid_index, 0) << t.perturbation;
  for (const TaskRecord& t : *b) EXPECT_EQ(t.grid_index, 1) << t.perturbation;
  // w3's: the oldest queued ones (grid point 1's, after those w2 took).
  int64_t oldest = std::numeric_limits<int64_t>::max();
  for (const TaskRecord& t : *b) oldest = std::min(oldest, t.id);
  for (const TaskRecord& t : *c) {
    EXPECT_EQ(t.grid_index, 1);
    EXPECT_GT(t.id, oldest);
  }
  // The leases of w1 and w2 drain their own points before the other's.
  std::vector<TaskRecord> all_a = *a;
  while (true) {
    auto more = store->LeaseTasks(*w1, 3100, kLeaseMs, 16);
    ASSERT_TRUE(more.ok()) << more.status();
    if (more->empty()) break;
    all_a.insert(all_a.end(), more->begin(), more->end());
  }
  int own = 0;
  for (const TaskRecord& t : all_a) {
    if (t.grid_index == 0) {
      ++own;
    } else {
      EXPECT_EQ(own, 8) << "w1 took a task of grid point 1 before all of its own";
    }
  }
  EXPECT_EQ(own, 8);
}

TEST(Store, FullLifecycleNominalNeighborsTable) {
  auto store = OpenMemory();
  const int64_t job_id = CreateTestJob(store.get());
  ASSERT_TRUE(store->RegisterWorker("host", 1, 1, 1000).ok());
  auto w1 = store->RegisterWorker("host-a", 11, 1, 1000);
  auto w2 = store->RegisterWorker("host-b", 12, 1, 1000);
  ASSERT_TRUE(w1.ok() && w2.ok());
  EXPECT_NE(*w1, *w2);

  auto lease = store->LeaseTask(*w1, 2000, kLeaseMs);
  ASSERT_TRUE(lease.ok() && lease->has_value()) << lease.status();
  EXPECT_EQ((*lease)->kind, TaskKind::kNominal);
  EXPECT_EQ((*lease)->attempts, 1);
  EXPECT_EQ((*lease)->lease_deadline_unix_ms, 2000 + kLeaseMs);
  // Only one task exists until the nominal is done.
  auto none = store->LeaseTask(*w2, 2000, kLeaseMs);
  ASSERT_TRUE(none.ok());
  EXPECT_FALSE(none->has_value());

  auto job = store->GetJob(job_id);
  ASSERT_TRUE(job.ok());
  EXPECT_EQ(job->state, JobState::kRunning);
  EXPECT_EQ(job->started_unix_ms, 2000);
  EXPECT_EQ(job->tasks_total, 11);
  EXPECT_EQ(job->tasks_running, 1);
  EXPECT_EQ(job->nominals_done_unix_ms, 0);  // the nominal is leased, not done

  CompletionEffects effects;
  effects.new_tasks = NeighborTasks(2);
  effects.grid_json = R"({"energy_to_go_ft": [100, 10], "heading_to_go_deg": [0]})";
  auto done = store->CompleteTask(*w1, (*lease)->id, FakeSolution(R"({"nominal": true})"),
                                  effects, 3000);
  ASSERT_TRUE(done.ok()) << done.status();
  EXPECT_EQ(done->outcome, CompleteOutcome::kAccepted);
  EXPECT_FALSE(done->job_ready_to_reduce);

  job = store->GetJob(job_id);
  ASSERT_TRUE(job.ok());
  EXPECT_EQ(job->tasks_total, 11);
  EXPECT_EQ(job->tasks_done, 1);
  EXPECT_EQ(job->grid_json, effects.grid_json);
  EXPECT_EQ(job->nominals_done_unix_ms, 3000);  // its completion

  auto context = store->LoadJobContext(job_id);
  ASSERT_TRUE(context.ok());
  ASSERT_EQ(context->nominal_result_json.size(), 1u);
  EXPECT_EQ(context->nominal_result_json[0], R"({"nominal": true})");

  // Two workers take turns on the ten neighbor tasks.
  bool ready = false;
  for (int i = 0; i < 10; ++i) {
    const std::string& worker = i % 2 ? *w2 : *w1;
    auto t = store->LeaseTask(worker, 4000 + i, kLeaseMs);
    ASSERT_TRUE(t.ok() && t->has_value());
    EXPECT_EQ((*t)->kind, TaskKind::kNeighbor);
    auto c = store->CompleteTask(worker, (*t)->id,
                                 FakeSolution("{\"i\": " + std::to_string(i) + "}", i != 3), {},
                                 5000 + i);
    ASSERT_TRUE(c.ok()) << c.status();
    ready = c->job_ready_to_reduce;
    EXPECT_EQ(ready, i == 9);
  }
  EXPECT_TRUE(ready);
  auto awaiting = store->JobsAwaitingReduce();
  ASSERT_TRUE(awaiting.ok());
  EXPECT_THAT(*awaiting, ::testing::ElementsAre(job_id));

  job = store->GetJob(job_id);
  ASSERT_TRUE(job.ok());
  EXPECT_EQ(job->tasks_done, 11);
  EXPECT_EQ(job->tasks_failed, 1);  // the one that did not converge
  EXPECT_NEAR(job->solve_wall_s, 11 * 0.25, 1e-12);
  EXPECT_EQ(job->nominals_done_unix_ms, 3000);  // not moved by the neighbor tasks
  ASSERT_EQ(job->workers.size(), 2u);
  EXPECT_EQ(job->workers[0].tasks_done + job->workers[1].tasks_done, 11);

  auto inputs = store->LoadJobInputs(job_id);
  ASSERT_TRUE(inputs.ok()) << inputs.status();
  ASSERT_EQ(inputs->neighbor_tasks.size(), 10u);
  EXPECT_EQ(inputs->neighbor_tasks[0].perturbation, "center");
  EXPECT_EQ(inputs->neighbor_result_json[4], "{\"i\": 4}");

  auto solutions = store->GetSolutions(job_id);
  ASSERT_TRUE(solutions.ok()) << solutions.status();
  ASSERT_EQ(solutions->size(), 11u);
  EXPECT_EQ((*solutions)[0].solution.result_json, R"({"nominal": true})");
  EXPECT_EQ((*solutions)[0].solution.iterations, 3);
  EXPECT_EQ((*solutions)[0].solution.residual_norm, 1e-12);

  // Every field a value of its own, to see each one stored and read back.
  GainPointRecord p;
  p.heading_index = 0;
  p.grid_index = 1;
  p.heading_to_go_deg = 2.5;
  p.energy_ft = 3.5;
  p.energy_to_go_ft = 10.0;
  p.time_s = 4.5;
  p.h_ft = 5.5;
  p.gamma_rad = 6.5;
  p.cl = 7.5;
  p.dcl_dh_per_ft = -1e-4;
  p.dcl_dgamma_per_rad = 8.5;
  p.agreement_digits_h = 9.5;
  p.agreement_digits_gamma = 10.5;
  p.exact_dcl_dh_per_ft = 11.5;
  p.exact_dcl_dgamma_per_rad = 12.5;
  ASSERT_TRUE(store->FinishJob(job_id, R"({"table": 1})", {p}, 9000).ok());
  job = store->GetJob(job_id);
  EXPECT_EQ(job->state, JobState::kDone);
  EXPECT_EQ(job->finished_unix_ms, 9000);
  auto table = store->GetTable(job_id);
  ASSERT_TRUE(table.ok());
  EXPECT_EQ(*table, R"({"table": 1})");
  auto points = store->GetGainPoints(job_id);
  ASSERT_TRUE(points.ok());
  ASSERT_EQ(points->size(), 1u);
  const GainPointRecord& q = (*points)[0];
  EXPECT_EQ(q.heading_index, p.heading_index);
  EXPECT_EQ(q.grid_index, p.grid_index);
  EXPECT_EQ(q.heading_to_go_deg, p.heading_to_go_deg);
  EXPECT_EQ(q.energy_ft, p.energy_ft);
  EXPECT_EQ(q.energy_to_go_ft, p.energy_to_go_ft);
  EXPECT_EQ(q.time_s, p.time_s);
  EXPECT_EQ(q.h_ft, p.h_ft);
  EXPECT_EQ(q.gamma_rad, p.gamma_rad);
  EXPECT_EQ(q.cl, p.cl);
  EXPECT_EQ(q.dcl_dh_per_ft, -1e-4);
  EXPECT_EQ(q.dcl_dgamma_per_rad, p.dcl_dgamma_per_rad);
  EXPECT_EQ(q.agreement_digits_h, p.agreement_digits_h);
  EXPECT_EQ(q.agreement_digits_gamma, p.agreement_digits_gamma);
  EXPECT_EQ(q.exact_dcl_dh_per_ft, p.exact_dcl_dh_per_ft);
  EXPECT_EQ(q.exact_dcl_dgamma_per_rad, p.exact_dcl_dgamma_per_rad);
  EXPECT_TRUE(store->JobsAwaitingReduce()->empty());
  EXPECT_EQ(store->CancelJob(job_id, 9500).status().code(),
            absl::StatusCode::kFailedPrecondition);
}

// With two heading-to-go values a job has two nominal tasks: its nominal
// phase ends when the second is done.
TEST(Store, NominalPhaseEndsWithTheLastNominalTask) {
  auto store = OpenMemory();
  NewTask first, second;
  first.payload_json = R"({"heading_to_go_deg": 0})";
  second.heading_index = 1;
  second.payload_json = R"({"heading_to_go_deg": 30})";
  auto job_id = store->CreateJob(TestAircraft(), R"({"grid_points": 2})", 22, {first, second}, 1000);
  ASSERT_TRUE(job_id.ok()) << job_id.status();
  auto w = store->RegisterWorker("host", 1, 1, 1000);
  ASSERT_TRUE(w.ok());
  auto a = store->LeaseTask(*w, 2000, kLeaseMs);
  auto b = store->LeaseTask(*w, 2000, kLeaseMs);
  ASSERT_TRUE(a.ok() && a->has_value() && b.ok() && b->has_value());
  ASSERT_TRUE(store->CompleteTask(*w, (*a)->id, FakeSolution("{}"), {}, 3000).ok());
  EXPECT_EQ(store->GetJob(*job_id)->nominals_done_unix_ms, 0);
  ASSERT_TRUE(store->CompleteTask(*w, (*b)->id, FakeSolution("{}"), {}, 3500).ok());
  EXPECT_EQ(store->GetJob(*job_id)->nominals_done_unix_ms, 3500);
}

TEST(Store, DuplicateCompletionIsIgnored) {
  auto store = OpenMemory();
  CreateTestJob(store.get());
  auto w = store->RegisterWorker("h", 1, 1, 0);
  auto t = store->LeaseTask(*w, 10, kLeaseMs);
  ASSERT_TRUE(t.ok() && t->has_value());
  CompletionEffects effects;
  effects.new_tasks = NeighborTasks(1);
  ASSERT_EQ(store->CompleteTask(*w, (*t)->id, FakeSolution("{}"), effects, 20)->outcome,
            CompleteOutcome::kAccepted);
  auto again = store->CompleteTask(*w, (*t)->id, FakeSolution("{}"), effects, 30);
  ASSERT_TRUE(again.ok()) << again.status();
  EXPECT_EQ(again->outcome, CompleteOutcome::kDuplicate);
  // The duplicate created no more tasks.
  EXPECT_EQ(store->GetJob((*t)->job_id)->tasks_total, 6);
}

TEST(Store, ExpiredLeaseGoesBackToQueueAndLateResultIsRefused) {
  auto store = OpenMemory();
  const int64_t job_id = CreateTestJob(store.get());
  auto w1 = store->RegisterWorker("a", 1, 1, 0);
  auto w2 = store->RegisterWorker("b", 2, 1, 0);
  auto t = store->LeaseTask(*w1, 100, kLeaseMs);
  ASSERT_TRUE(t.ok() && t->has_value());
  // Renewed at 900: still held at 1500.
  auto lost = store->RenewLeases(*w1, {(*t)->id}, 900, kLeaseMs);
  ASSERT_TRUE(lost.ok());
  EXPECT_TRUE(lost->empty());
  EXPECT_TRUE(store->ExpireLeases(1500, kMaxAttempts)->empty());
  auto expired = store->ExpireLeases(1901, kMaxAttempts);
  ASSERT_TRUE(expired.ok());
  ASSERT_EQ(expired->size(), 1u);
  EXPECT_TRUE((*expired)[0].requeued);
  EXPECT_EQ((*expired)[0].worker_id, *w1);

  lost = store->RenewLeases(*w1, {(*t)->id}, 1950, kLeaseMs);
  EXPECT_THAT(*lost, ::testing::ElementsAre((*t)->id));

  auto t2 = store->LeaseTask(*w2, 2000, kLeaseMs);
  ASSERT_TRUE(t2.ok() && t2->has_value());
  EXPECT_EQ((*t2)->id, (*t)->id);
  EXPECT_EQ((*t2)->attempts, 2);

  auto late = store->CompleteTask(*w1, (*t)->id, FakeSolution("{}"), {}, 2100);
  ASSERT_FALSE(late.ok());
  EXPECT_EQ(late.status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_THAT(std::string(late.status().message()), ::testing::HasSubstr("lease lost"));
  EXPECT_TRUE(store->CompleteTask(*w2, (*t)->id, FakeSolution("{}"), {}, 2200).ok());
  EXPECT_EQ(store->GetJob(job_id)->tasks_done, 1);
}

TEST(Store, StaleAttemptOfTheSameWorkerIsRefused) {
  auto store = OpenMemory();
  const int64_t job_id = CreateTestJob(store.get());
  auto w = store->RegisterWorker("a", 1, 1, 0);
  ASSERT_TRUE(w.ok());
  auto first = store->LeaseTask(*w, 1000, kLeaseMs);
  ASSERT_TRUE(first.ok() && first->has_value());
  EXPECT_EQ((*first)->attempts, 1);
  ASSERT_TRUE(store->ExpireLeases(1000 + kLeaseMs + 1, kMaxAttempts).ok());
  auto second = store->LeaseTask(*w, 1000 + kLeaseMs + 2, kLeaseMs);
  ASSERT_TRUE(second.ok() && second->has_value());
  ASSERT_EQ((*second)->id, (*first)->id);
  EXPECT_EQ((*second)->attempts, 2);
  // The late result of attempt 1 arrives while attempt 2 is leased.
  auto stale = store->CompleteTask(*w, (*first)->id, FakeSolution("{}"), {}, 1000 + kLeaseMs + 3, 1);
  ASSERT_FALSE(stale.ok());
  EXPECT_EQ(stale.status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_THAT(std::string(stale.status().message()), ::testing::HasSubstr("stale"));
  EXPECT_EQ(store->GetJob(job_id)->tasks_done, 0);
  auto stale_failure = store->FailTask(*w, (*first)->id, "late", false, kMaxAttempts,
                                       1000 + kLeaseMs + 4, 1);
  EXPECT_EQ(stale_failure.status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_TRUE(
      store->CompleteTask(*w, (*first)->id, FakeSolution("{}"), {}, 1000 + kLeaseMs + 5, 2).ok());
  EXPECT_EQ(store->GetJob(job_id)->tasks_done, 1);
}

TEST(Store, LeaseExpiringOnLastAttemptFailsTheJob) {
  auto store = OpenMemory();
  const int64_t job_id = CreateTestJob(store.get());
  auto w = store->RegisterWorker("a", 1, 1, 0);
  int64_t now = 0;
  for (int attempt = 1; attempt <= kMaxAttempts; ++attempt) {
    auto t = store->LeaseTask(*w, now, kLeaseMs);
    ASSERT_TRUE(t.ok() && t->has_value()) << "attempt " << attempt;
    now += 2 * kLeaseMs;
    auto expired = store->ExpireLeases(now, kMaxAttempts);
    ASSERT_EQ(expired->size(), 1u);
    EXPECT_EQ((*expired)[0].requeued, attempt < kMaxAttempts);
  }
  auto job = store->GetJob(job_id);
  EXPECT_EQ(job->state, JobState::kFailed);
  EXPECT_THAT(job->reason, ::testing::HasSubstr("expired (attempt 3 of 3)"));
  EXPECT_EQ(job->tasks_failed, 1);
  EXPECT_FALSE(store->LeaseTask(*w, now, kLeaseMs)->has_value());
}

TEST(Store, RetryableFailureRequeuesPermanentFailureFailsJob) {
  auto store = OpenMemory();
  const int64_t job_id = CreateTestJob(store.get());
  auto w = store->RegisterWorker("a", 1, 1, 0);
  auto t = store->LeaseTask(*w, 0, kLeaseMs);
  auto requeued = store->FailTask(*w, (*t)->id, "worker out of memory", false, kMaxAttempts, 10);
  ASSERT_TRUE(requeued.ok()) << requeued.status();
  EXPECT_TRUE(*requeued);
  t = store->LeaseTask(*w, 20, kLeaseMs);
  ASSERT_TRUE(t->has_value());
  requeued = store->FailTask(*w, (*t)->id, "dash point: newton did not converge", true,
                             kMaxAttempts, 30);
  ASSERT_TRUE(requeued.ok());
  EXPECT_FALSE(*requeued);
  auto job = store->GetJob(job_id);
  EXPECT_EQ(job->state, JobState::kFailed);
  EXPECT_THAT(job->reason, ::testing::HasSubstr("dash point: newton did not converge"));
  EXPECT_THAT(job->reason, ::testing::HasSubstr("nominal"));
}

TEST(Store, CancelStopsLeasingAndRefusesResults) {
  auto store = OpenMemory();
  const int64_t job_id = CreateTestJob(store.get());
  auto w = store->RegisterWorker("a", 1, 1, 0);
  auto t = store->LeaseTask(*w, 0, kLeaseMs);
  auto cancelled = store->CancelJob(job_id, 5);
  ASSERT_TRUE(cancelled.ok());
  EXPECT_EQ(cancelled->state, JobState::kCancelled);
  EXPECT_TRUE(store->CancelJob(job_id, 6).ok());  // idempotent
  auto c = store->CompleteTask(*w, (*t)->id, FakeSolution("{}"), {}, 10);
  EXPECT_EQ(c.status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_THAT(std::string(c.status().message()), ::testing::HasSubstr("CANCELLED"));
  auto lost = store->RenewLeases(*w, {(*t)->id}, 10, kLeaseMs);
  EXPECT_THAT(*lost, ::testing::ElementsAre((*t)->id));
  EXPECT_FALSE(store->LeaseTask(*w, 20, kLeaseMs)->has_value());
  EXPECT_EQ(store->FinishJob(job_id, "{}", {}, 30).code(), absl::StatusCode::kFailedPrecondition);
}

TEST(Store, FailedStatementRollsBackTheWholeStateChange) {
  auto store = OpenMemory();
  const int64_t job_id = CreateTestJob(store.get());
  auto w = store->RegisterWorker("a", 1, 1, 0);
  auto t = store->LeaseTask(*w, 0, kLeaseMs);
  // Fail the 4th task insert: the completion must leave no trace.
  int inserts = 0;
  store->SetFaultInjector([&](std::string_view sql) {
    if (sql.find("INSERT INTO tasks") != std::string_view::npos && ++inserts == 4) {
      return absl::UnavailableError("injected: disk busy");
    }
    return absl::OkStatus();
  });
  CompletionEffects effects;
  effects.new_tasks = NeighborTasks(2);
  effects.grid_json = "{\"energy_to_go_ft\": [1]}";
  auto c = store->CompleteTask(*w, (*t)->id, FakeSolution("{}"), effects, 10);
  ASSERT_FALSE(c.ok());
  EXPECT_EQ(c.status().code(), absl::StatusCode::kUnavailable);
  store->SetFaultInjector(nullptr);

  auto job = store->GetJob(job_id);
  EXPECT_EQ(job->tasks_done, 0);
  EXPECT_EQ(job->tasks_running, 1);
  EXPECT_EQ(job->grid_json, "");
  EXPECT_TRUE(store->GetSolutions(job_id)->empty());
  // The same completion succeeds once the fault is gone.
  c = store->CompleteTask(*w, (*t)->id, FakeSolution("{}"), effects, 20);
  ASSERT_TRUE(c.ok()) << c.status();
  EXPECT_EQ(store->GetJob(job_id)->tasks_total, 11);
}

// A job whose nominal is done, with `grid_points` x 5 neighbor tasks queued.
int64_t JobWithQueuedNeighbors(Store* store, const std::string& worker, int grid_points) {
  const int64_t job_id = CreateTestJob(store);
  auto nominal = store->LeaseTask(worker, 1000, kLeaseMs);
  EXPECT_TRUE(nominal.ok() && nominal->has_value());
  CompletionEffects effects;
  effects.new_tasks = NeighborTasks(grid_points);
  effects.grid_json = R"({"energy_to_go_ft": [1]})";
  EXPECT_TRUE(store->CompleteTask(worker, (*nominal)->id, FakeSolution("{}"), effects, 1000).ok());
  return job_id;
}

TEST(Store, LeaseTasksTakesNeighborTasksOfOneJobUpToItsShareOfTheQueue) {
  auto store = OpenMemory();
  auto w1 = store->RegisterWorker("a", 1, 1, 1000);
  auto w2 = store->RegisterWorker("b", 2, 1, 1000);
  ASSERT_TRUE(w1.ok() && w2.ok());
  // A nominal task is leased alone whatever max_tasks asks.
  const int64_t job_id = CreateTestJob(store.get());
  auto alone = store->LeaseTasks(*w1, 1000, kLeaseMs, 8);
  ASSERT_TRUE(alone.ok()) << alone.status();
  ASSERT_EQ(alone->size(), 1u);
  EXPECT_EQ(alone->front().kind, TaskKind::kNominal);
  CompletionEffects effects;
  effects.new_tasks = NeighborTasks(8);  // 40 neighbor tasks
  effects.grid_json = R"({"energy_to_go_ft": [1]})";
  ASSERT_TRUE(
      store->CompleteTask(*w1, alone->front().id, FakeSolution("{}"), effects, 1500).ok());

  // Two live workers (both seen within the lease time): a lease's share is
  // 40 / 4 = 10, capped by max_tasks.
  auto batch = store->LeaseTasks(*w1, 1600, kLeaseMs, 8);
  ASSERT_TRUE(batch.ok()) << batch.status();
  ASSERT_EQ(batch->size(), 8u);
  int64_t previous = 0;
  for (const TaskRecord& t : *batch) {
    EXPECT_EQ(t.kind, TaskKind::kNeighbor);
    EXPECT_EQ(t.job_id, job_id);
    EXPECT_EQ(t.state, TaskState::kLeased);
    EXPECT_EQ(t.lease_owner, *w1);
    EXPECT_EQ(t.lease_deadline_unix_ms, 1600 + kLeaseMs);
    EXPECT_EQ(t.attempts, 1);
    EXPECT_GT(t.id, previous);  // the oldest tasks, in order
    previous = t.id;
  }
  EXPECT_EQ(store->GetJob(job_id)->tasks_running, 8);
  // 32 left: the share is 32 / 4 = 8; then 24 / 4 = 6.
  EXPECT_EQ(store->LeaseTasks(*w2, 1700, kLeaseMs, 16)->size(), 8u);
  EXPECT_EQ(store->LeaseTasks(*w2, 1700, kLeaseMs, 16)->size(), 6u);
  // Once the other worker has not been seen for a lease time, this one is the
  // only live worker: 18 left, a share of 18 / 2 = 9.
  EXPECT_EQ(store->LeaseTasks(*w2, 1700 + 2 * kLeaseMs, kLeaseMs, 16)->size(), 9u);
  // Near the end of the queue a lease is one task: 9 / 2 = 4, then 5 / 2 = 2,
  // 3 / 2 = 1, 2 / 2 = 1, 1 / 2 -> 1.
  const int64_t later = 1700 + 2 * kLeaseMs;
  std::vector<size_t> sizes;
  while (true) {
    auto more = store->LeaseTasks(*w2, later, kLeaseMs, 16);
    ASSERT_TRUE(more.ok()) << more.status();
    if (more->empty()) break;
    sizes.push_back(more->size());
  }
  EXPECT_EQ(sizes, (std::vector<size_t>{4, 2, 1, 1, 1}));
  EXPECT_EQ(store->GetJob(job_id)->tasks_running, 40);
}

// A lease's share counts the queued tasks as they are after tasks went back
// to the queue (a failure to retry, a given-back lease, an expired lease), a
// worker registered since, and a cancelled job's tasks as gone.
TEST(Store, LeaseSharesCountTasksBackInTheQueueAndNewWorkers) {
  auto store = OpenMemory();
  auto w1 = store->RegisterWorker("a", 1, 1, 1000);
  ASSERT_TRUE(w1.ok());
  const int64_t job_id = JobWithQueuedNeighbors(store.get(), *w1, 8);  // 40 queued
  auto first = store->LeaseTasks(*w1, 1100, kLeaseMs, 4);
  ASSERT_TRUE(first.ok() && first->size() == 4u) << first.status();  // 36 left
  // One back for a retry, one given back: 38 queued, a share of 38 / 2 = 19.
  ASSERT_TRUE(store->FailTask(*w1, (*first)[0].id, "out of memory", false, 3, 1150).ok());
  ASSERT_TRUE(
      store->FailTask(*w1, (*first)[1].id, "stopping", false, 3, 1150, 0, /*released=*/true).ok());
  auto second = store->LeaseTasks(*w1, 1200, kLeaseMs, 64);
  ASSERT_TRUE(second.ok()) << second.status();
  EXPECT_EQ(second->size(), 19u);  // 19 left
  // A second worker, live: 19 / 4 = 4.
  auto w2 = store->RegisterWorker("b", 2, 1, 1250);
  ASSERT_TRUE(w2.ok());
  auto third = store->LeaseTasks(*w2, 1300, kLeaseMs, 64);
  ASSERT_TRUE(third.ok()) << third.status();
  EXPECT_EQ(third->size(), 4u);  // 15 left
  // Every lease but w2's expires (w1's 2 + 19): 36 queued; w1 alone is not
  // live any more (last seen at 1200), so w2's share is 36 / 2 = 18.
  auto expired = store->ExpireLeases(1200 + kLeaseMs + 1, 3);
  ASSERT_TRUE(expired.ok()) << expired.status();
  EXPECT_EQ(expired->size(), 21u);
  auto fourth = store->LeaseTasks(*w2, 1200 + kLeaseMs + 1, kLeaseMs, 64);
  ASSERT_TRUE(fourth.ok()) << fourth.status();
  EXPECT_EQ(fourth->size(), 18u);
  EXPECT_EQ(store->GetJob(job_id)->tasks_queued, 18);
  // A cancelled job's tasks are not leased, and a new job's are counted anew.
  ASSERT_TRUE(store->CancelJob(job_id, 2300).ok());
  const int64_t next_job = JobWithQueuedNeighbors(store.get(), *w2, 2);  // 10 queued
  auto fifth = store->LeaseTasks(*w2, 2400, kLeaseMs, 64);
  ASSERT_TRUE(fifth.ok()) << fifth.status();
  ASSERT_EQ(fifth->size(), 5u);  // 10 / 2: w1 is not live
  EXPECT_EQ(fifth->front().job_id, next_job);
}

// A batch's lease (LeaseAfterBatch) is taken in the batch's transaction:
// committed with it, also after a batch of duplicates only, and gone with it
// when the commit fails (the tasks stay queued, the results unstored).
TEST(Store, ABatchsLeaseIsCommittedWithTheBatchOrNotAtAll) {
  auto store = OpenMemory();
  auto w = store->RegisterWorker("a", 1, 1, 1000);
  ASSERT_TRUE(w.ok());
  const int64_t job_id = JobWithQueuedNeighbors(store.get(), *w, 8);  // 40 queued
  auto first = store->LeaseTasks(*w, 1100, kLeaseMs, 4);
  ASSERT_TRUE(first.ok() && first->size() == 4u) << first.status();
  auto completions = [&](const std::vector<TaskRecord>& tasks) {
    std::vector<TaskCompletion> out;
    for (const TaskRecord& t : tasks) out.push_back({t.id, 0, FakeSolution("{}"), nullptr});
    return out;
  };
  LeaseAfterBatch lease;
  lease.lease_ms = kLeaseMs;
  lease.max_tasks = 4;
  auto done = store->CompleteTasks(*w, completions(*first), 1200, &lease);
  ASSERT_TRUE(done.ok()) << done.status();
  for (const auto& r : *done) EXPECT_TRUE(r.ok() && r->outcome == CompleteOutcome::kAccepted);
  EXPECT_TRUE(lease.status.ok()) << lease.status;
  ASSERT_EQ(lease.tasks.size(), 4u);
  for (size_t i = 0; i < lease.tasks.size(); ++i) {
    EXPECT_EQ(lease.tasks[i].id, first->back().id + 1 + static_cast<int64_t>(i));
    EXPECT_EQ(lease.tasks[i].state, TaskState::kLeased);
    EXPECT_EQ(lease.tasks[i].lease_owner, *w);
    EXPECT_EQ(lease.tasks[i].lease_deadline_unix_ms, 1200 + kLeaseMs);
  }
  EXPECT_EQ(store->GetJob(job_id)->tasks_done, 5);
  EXPECT_EQ(store->GetJob(job_id)->tasks_running, 4);
  // Duplicates only: nothing stored, the lease still committed.
  done = store->CompleteTasks(*w, completions(*first), 1300, &lease);
  ASSERT_TRUE(done.ok()) << done.status();
  for (const auto& r : *done) EXPECT_TRUE(r.ok() && r->outcome == CompleteOutcome::kDuplicate);
  ASSERT_EQ(lease.tasks.size(), 4u);
  EXPECT_EQ(store->GetTask(lease.tasks[0].id)->state, TaskState::kLeased);
  const std::vector<TaskRecord> held = lease.tasks;
  // The commit fails: neither the results nor the lease are stored.
  store->SetFaultInjector([](std::string_view sql) {
    return sql == "COMMIT" ? absl::UnavailableError("injected: commit") : absl::OkStatus();
  });
  done = store->CompleteTasks(*w, completions(held), 1400, &lease);
  store->SetFaultInjector(nullptr);
  EXPECT_FALSE(done.ok());
  EXPECT_TRUE(lease.tasks.empty());
  for (const TaskRecord& t : held) EXPECT_EQ(store->GetTask(t.id)->state, TaskState::kLeased);
  auto job = store->GetJob(job_id);
  EXPECT_EQ(job->tasks_done, 5);
  EXPECT_EQ(job->tasks_running, 8);
  EXPECT_EQ(job->tasks_queued, 28);
  // The queue's count in memory was not lowered by the lease that failed:
  // 28 / 2 = 14 left for a lease of up to 64.
  auto next = store->LeaseTasks(*w, 1500, kLeaseMs, 64);
  ASSERT_TRUE(next.ok()) << next.status();
  EXPECT_EQ(next->size(), 14u);
}

TEST(Store, CompleteTasksGivesEachResultItsOwnOutcome) {
  auto store = OpenMemory();
  auto w1 = store->RegisterWorker("a", 1, 1, 1000);
  auto w2 = store->RegisterWorker("b", 2, 1, 1000);
  const int64_t job_id = JobWithQueuedNeighbors(store.get(), *w1, 2);  // 10 neighbor tasks
  auto mine = store->LeaseTasks(*w1, 1100, kLeaseMs, 3);
  auto theirs = store->LeaseTask(*w2, 1100, kLeaseMs);
  ASSERT_TRUE(mine.ok() && theirs.ok() && theirs->has_value());
  ASSERT_EQ(mine->size(), 2u);  // 10 / (2 * 2) = 2
  // The first of mine is done already: its second result is a duplicate.
  ASSERT_TRUE(store->CompleteTask(*w1, (*mine)[0].id, FakeSolution("{}"), {}, 1150).ok());

  std::vector<TaskCompletion> batch(5);
  batch[0].task_id = (*mine)[0].id;     // duplicate
  batch[1].task_id = (*mine)[1].id;     // accepted
  batch[2].task_id = (*theirs)->id;     // leased to the other worker
  batch[3].task_id = 987654;            // unknown
  batch[4].task_id = (*mine)[1].id;     // the same task twice in one batch
  batch[4].attempt = 1;
  for (TaskCompletion& c : batch) c.solution = FakeSolution(R"({"n": 1})");
  auto out = store->CompleteTasks(*w1, batch, 1200);
  ASSERT_TRUE(out.ok()) << out.status();
  ASSERT_EQ(out->size(), 5u);
  ASSERT_TRUE((*out)[0].ok());
  EXPECT_EQ((*out)[0]->outcome, CompleteOutcome::kDuplicate);
  ASSERT_TRUE((*out)[1].ok()) << (*out)[1].status();
  EXPECT_EQ((*out)[1]->outcome, CompleteOutcome::kAccepted);
  EXPECT_FALSE((*out)[1]->job_ready_to_reduce);
  EXPECT_EQ((*out)[2].status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_THAT(std::string((*out)[2].status().message()), ::testing::HasSubstr("lease lost"));
  EXPECT_EQ((*out)[3].status().code(), absl::StatusCode::kNotFound);
  ASSERT_TRUE((*out)[4].ok());
  EXPECT_EQ((*out)[4]->outcome, CompleteOutcome::kDuplicate);

  auto job = store->GetJob(job_id);
  EXPECT_EQ(job->tasks_done, 3);  // the nominal and my two
  EXPECT_EQ(job->tasks_running, 1);
  EXPECT_EQ(store->GetTask((*theirs)->id)->state, TaskState::kLeased);
}

TEST(Store, CompleteTasksRollsBackTheWholeBatchOnAStoreError) {
  auto store = OpenMemory();
  auto w = store->RegisterWorker("a", 1, 1, 1000);
  const int64_t job_id = JobWithQueuedNeighbors(store.get(), *w, 2);
  auto leased = store->LeaseTasks(*w, 1100, kLeaseMs, 16);
  ASSERT_TRUE(leased.ok());
  ASSERT_EQ(leased->size(), 5u);  // 10 / 2
  std::vector<TaskCompletion> batch;
  for (const TaskRecord& t : *leased) {
    TaskCompletion c;
    c.task_id = t.id;
    c.attempt = t.attempts;
    c.solution = FakeSolution(R"({"n": 1})");
    batch.push_back(c);
  }
  int inserts = 0;
  store->SetFaultInjector([&](std::string_view sql) {
    if (sql.find("INSERT INTO solutions") != std::string_view::npos && ++inserts == 3) {
      return absl::UnavailableError("injected: disk busy");
    }
    return absl::OkStatus();
  });
  auto out = store->CompleteTasks(*w, batch, 1200);
  ASSERT_FALSE(out.ok());
  EXPECT_EQ(out.status().code(), absl::StatusCode::kUnavailable);
  store->SetFaultInjector(nullptr);
  // Nothing of the batch is stored, not even the two results before the fault.
  EXPECT_EQ(store->GetJob(job_id)->tasks_done, 1);
  EXPECT_EQ(store->GetSolutions(job_id)->size(), 1u);
  for (const TaskRecord& t : *leased) EXPECT_EQ(store->GetTask(t.id)->state, TaskState::kLeased);
  // The same batch is stored once the fault is gone; the last result makes the
  // job ready to reduce only if it is the job's last task (5 remain queued).
  out = store->CompleteTasks(*w, batch, 1300);
  ASSERT_TRUE(out.ok()) << out.status();
  for (const auto& r : *out) {
    ASSERT_TRUE(r.ok()) << r.status();
    EXPECT_EQ(r->outcome, CompleteOutcome::kAccepted);
    EXPECT_FALSE(r->job_ready_to_reduce);
  }
  EXPECT_EQ(store->GetJob(job_id)->tasks_done, 6);
}

// Completions of the neighbor tasks `tasks` leased to `worker`.
std::vector<TaskCompletion> CompletionsOf(const std::vector<TaskRecord>& tasks) {
  std::vector<TaskCompletion> batch;
  for (const TaskRecord& t : tasks) {
    TaskCompletion c;
    c.task_id = t.id;
    c.attempt = t.attempts;
    c.solution = FakeSolution("{\"task\": " + std::to_string(t.id) + "}");
    batch.push_back(c);
  }
  return batch;
}

// Several workers' CompleteTasks, arriving while a group commits, are written
// in the next transaction together; each returns its own outcomes, and only
// after the commit. kWorkers batches, the first held in its commit until the
// others are queued.
TEST(Store, ConcurrentBatchesAreCommittedTogetherEachWithItsOwnOutcomes) {
  constexpr int kWorkers = 6;
  constexpr auto kHold = std::chrono::milliseconds(300);
  auto store = OpenMemory();
  std::vector<std::string> workers;
  for (int i = 0; i < kWorkers; ++i) workers.push_back(*store->RegisterWorker("h", i, 1, 1000));
  const int64_t job_id = JobWithQueuedNeighbors(store.get(), workers[0], 24);  // 120 tasks
  std::vector<std::vector<TaskRecord>> leased;
  for (const std::string& w : workers) leased.push_back(*store->LeaseTasks(w, 1100, kLeaseMs, 4));
  // Tasks of a worker that sends nothing: each batch also has one of them.
  const std::string bystander = *store->RegisterWorker("h", 99, 1, 1000);
  const std::vector<TaskRecord> theirs = *store->LeaseTasks(bystander, 1100, kLeaseMs, 4);
  ASSERT_EQ(theirs.size(), 4u);
  std::atomic<int> commits{0};
  std::atomic<int> started{0};
  store->SetFaultInjector([&](std::string_view sql) {
    if (sql == "COMMIT" && commits.fetch_add(1) == 0) {
      // The first group (one batch): the others arrive meanwhile.
      while (started.load() < kWorkers) std::this_thread::yield();
      std::this_thread::sleep_for(kHold);
    }
    return absl::OkStatus();
  });
  std::vector<std::thread> threads;
  std::vector<absl::StatusOr<std::vector<absl::StatusOr<CompleteResult>>>> out(kWorkers);
  threads.emplace_back([&] {
    started.fetch_add(1);
    out[0] = store->CompleteTasks(workers[0], CompletionsOf(leased[0]), 1200);
  });
  while (store->group_commit_stats().groups == 0 && commits.load() == 0) {
    std::this_thread::yield();
  }
  for (int i = 1; i < kWorkers; ++i) {
    threads.emplace_back([&, i] {
      started.fetch_add(1);
      // One result of another worker's task: refused alone.
      std::vector<TaskCompletion> batch = CompletionsOf(leased[i]);
      batch.push_back(CompletionsOf({theirs[i % theirs.size()]})[0]);
      out[i] = store->CompleteTasks(workers[i], batch, 1200 + i);
    });
  }
  for (std::thread& t : threads) t.join();
  store->SetFaultInjector(nullptr);
  const Store::GroupCommitStats stats = store->group_commit_stats();
  EXPECT_EQ(stats.batches, kWorkers);
  EXPECT_EQ(stats.groups, 2) << "the five batches queued behind the first commit share one";
  for (int i = 0; i < kWorkers; ++i) {
    ASSERT_TRUE(out[i].ok()) << out[i].status();
    ASSERT_EQ(out[i]->size(), leased[i].size() + (i > 0 ? 1 : 0));
    for (size_t k = 0; k < leased[i].size(); ++k) {
      ASSERT_TRUE((*out[i])[k].ok()) << (*out[i])[k].status();
      EXPECT_EQ((*out[i])[k]->outcome, CompleteOutcome::kAccepted);
    }
    if (i > 0) {
      EXPECT_EQ(out[i]->back().status().code(), absl::StatusCode::kFailedPrecondition);
    }
  }
  EXPECT_EQ(store->GetJob(job_id)->tasks_done, 1 + 4 * kWorkers);
  for (const auto& mine : leased) {
    for (const TaskRecord& t : mine) EXPECT_EQ(store->GetTask(t.id)->state, TaskState::kDone);
  }
}

// A group whose commit fails acknowledges none of its batches: every caller
// gets the error and nothing of any of them is stored; a batch whose own
// writes fail rolls back alone and the others of its group are stored.
TEST(Store, AFailedGroupCommitIsEveryCallersErrorAndAFailedBatchRollsBackAlone) {
  constexpr int kWorkers = 3;
  auto store = OpenMemory();
  std::vector<std::string> workers;
  for (int i = 0; i < kWorkers; ++i) workers.push_back(*store->RegisterWorker("h", i, 1, 1000));
  const int64_t job_id = JobWithQueuedNeighbors(store.get(), workers[0], 12);  // 60 tasks
  std::vector<std::vector<TaskRecord>> leased;
  for (const std::string& w : workers) leased.push_back(*store->LeaseTasks(w, 1100, kLeaseMs, 4));
  // Every batch on its own thread; the first COMMIT (the first group's) is
  // held until all are queued, the second one fails.
  const auto run_all = [&](const std::function<absl::Status(std::string_view)>& fault) {
    std::atomic<int> started{0};
    std::atomic<int> commits{0};
    store->SetFaultInjector([&](std::string_view sql) {
      if (sql == "COMMIT" && commits.fetch_add(1) == 0) {
        while (started.load() < kWorkers) std::this_thread::yield();
        std::this_thread::sleep_for(std::chrono::milliseconds(300));
        return absl::OkStatus();
      }
      return fault(sql);
    });
    std::vector<absl::StatusOr<std::vector<absl::StatusOr<CompleteResult>>>> out(kWorkers);
    std::vector<std::thread> threads;
    for (int i = 0; i < kWorkers; ++i) {
      threads.emplace_back([&, i] {
        started.fetch_add(1);
        out[i] = store->CompleteTasks(workers[i], CompletionsOf(leased[i]), 1200);
      });
      if (i == 0) {
        while (commits.load() == 0) std::this_thread::yield();
      }
    }
    for (std::thread& t : threads) t.join();
    store->SetFaultInjector(nullptr);
    return out;
  };
  // The second group's commit fails: its two callers get the error.
  auto out = run_all([](std::string_view sql) {
    return sql == "COMMIT" ? absl::UnavailableError("injected: commit failed") : absl::OkStatus();
  });
  ASSERT_TRUE(out[0].ok()) << out[0].status();
  for (int i = 1; i < kWorkers; ++i) {
    EXPECT_EQ(out[i].status().code(), absl::StatusCode::kUnavailable) << out[i].status();
    for (const TaskRecord& t : leased[i]) EXPECT_EQ(store->GetTask(t.id)->state, TaskState::kLeased);
  }
  EXPECT_EQ(store->GetJob(job_id)->tasks_done, 1 + 4);
  EXPECT_EQ(store->GetSolutions(job_id)->size(), 5u);
  // New leases for everyone; the first batch of the second group fails in
  // its second insert (the group's sixth, after the first group's four):
  // that batch alone is its caller's error, the other one is stored.
  for (int i = 0; i < kWorkers; ++i) leased[i] = *store->LeaseTasks(workers[i], 1300, kLeaseMs, 4);
  int inserts = 0;
  out = run_all([&](std::string_view sql) {
    if (sql.find("INSERT INTO solutions") != std::string_view::npos && ++inserts == 6) {
      return absl::UnavailableError("injected: disk busy");
    }
    return absl::OkStatus();
  });
  ASSERT_TRUE(out[0].ok()) << out[0].status();
  int failed = 0;
  for (int i = 1; i < kWorkers; ++i) {
    if (!out[i].ok()) {
      ++failed;
      EXPECT_EQ(out[i].status().code(), absl::StatusCode::kUnavailable);
      for (const TaskRecord& t : leased[i]) EXPECT_EQ(store->GetTask(t.id)->state, TaskState::kLeased);
    } else {
      for (const TaskRecord& t : leased[i]) EXPECT_EQ(store->GetTask(t.id)->state, TaskState::kDone);
    }
  }
  EXPECT_EQ(failed, 1);
  EXPECT_EQ(store->GetJob(job_id)->tasks_done, 1 + 4 + 4 + 4);
}

TEST(Store, NominalTaskWaitsWhileTheSameProblemsNominalIsBeingSolved) {
  auto store = OpenMemory();
  auto w = store->RegisterWorker("a", 1, 1, 1000);
  AircraftRecord other = TestAircraft();
  other.document_json = R"({"name": "test-jet", "weight_lbf": 1})";
  const int64_t a = CreateSharingJob(store.get(), TestAircraft(), "K", true);
  const int64_t b = CreateSharingJob(store.get(), TestAircraft(), "K", true);   // waits for a
  const int64_t c = CreateSharingJob(store.get(), TestAircraft(), "K2", true);  // another problem
  const int64_t d = CreateSharingJob(store.get(), TestAircraft(), "K", false);  // solves its own
  const int64_t e = CreateSharingJob(store.get(), other, "K", true);            // another aircraft
  auto lease = [&](std::vector<int64_t>* task_ids = nullptr) {
    auto t = store->LeaseTask(*w, 1100, kLeaseMs);
    EXPECT_TRUE(t.ok()) << t.status();
    if (!t.ok() || !t->has_value()) return int64_t{0};
    if (task_ids) task_ids->push_back((*t)->id);
    return (*t)->job_id;
  };
  std::vector<int64_t> ids;
  EXPECT_EQ(lease(&ids), a);
  // b's nominal is passed over while a's is leased; the others are not.
  EXPECT_EQ(lease(), c);
  EXPECT_EQ(lease(&ids), d);
  EXPECT_EQ(lease(), e);
  EXPECT_EQ(lease(), 0);
  EXPECT_EQ(store->GetJob(b)->state, JobState::kQueued);
  EXPECT_EQ(store->GetJob(b)->waiting_for_nominal_of_job, a);  // the oldest it waits for
  EXPECT_EQ(store->GetJob(a)->waiting_for_nominal_of_job, 0);
  EXPECT_EQ(store->GetJob(c)->waiting_for_nominal_of_job, 0);
  // b waits while any other job's nominal of its problem and aircraft is
  // leased: a's, and d's too (d solves its own, but b can reuse it).
  ASSERT_TRUE(store->CompleteTask(*w, ids[0], FakeSolution("{}"), {}, 1200).ok());
  EXPECT_EQ(lease(), 0);
  EXPECT_EQ(store->GetJob(b)->waiting_for_nominal_of_job, d);
  ASSERT_TRUE(store->CompleteTask(*w, ids[1], FakeSolution("{}"), {}, 1300).ok());
  EXPECT_EQ(store->GetJob(b)->waiting_for_nominal_of_job, 0);
  EXPECT_EQ(lease(), b);
}

TEST(Store, AWaitingNominalIsReleasedWhenTheOtherIsCancelledOrExpires) {
  auto store = OpenMemory();
  auto w = store->RegisterWorker("a", 1, 1, 1000);
  const int64_t a = CreateSharingJob(store.get(), TestAircraft(), "K", true);
  const int64_t b = CreateSharingJob(store.get(), TestAircraft(), "K", true);
  auto first = store->LeaseTask(*w, 1100, kLeaseMs);
  ASSERT_TRUE(first.ok() && first->has_value());
  EXPECT_EQ((*first)->job_id, a);
  EXPECT_FALSE(store->LeaseTask(*w, 1100, kLeaseMs)->has_value());
  // a's lease expires: a's nominal is queued again, and as the older task it
  // is leased first; b's waits again.
  ASSERT_TRUE(store->ExpireLeases(1100 + kLeaseMs + 1, kMaxAttempts).ok());
  auto again = store->LeaseTask(*w, 3000, kLeaseMs);
  ASSERT_TRUE(again.ok() && again->has_value());
  EXPECT_EQ((*again)->job_id, a);
  EXPECT_EQ((*again)->attempts, 2);
  EXPECT_FALSE(store->LeaseTask(*w, 3000, kLeaseMs)->has_value());
  // a is cancelled: b's nominal no longer waits.
  ASSERT_TRUE(store->CancelJob(a, 3100).ok());
  auto mine = store->LeaseTask(*w, 3200, kLeaseMs);
  ASSERT_TRUE(mine.ok() && mine->has_value()) << mine.status();
  EXPECT_EQ((*mine)->job_id, b);
}

TEST(Store, UnknownTaskIsNotFound) {
  auto store = OpenMemory();
  auto w = store->RegisterWorker("a", 1, 1, 0);
  auto c = store->CompleteTask(*w, 99, FakeSolution("{}"), {}, 0);
  EXPECT_EQ(c.status().code(), absl::StatusCode::kNotFound);
  EXPECT_EQ(c.status().message(), "task 99 not found");
  EXPECT_FALSE(*store->WorkerExists("worker-77"));
  EXPECT_TRUE(*store->WorkerExists(*w));
}

TEST(Store, ListJobsIsMostRecentFirst) {
  auto store = OpenMemory();
  const int64_t a = CreateTestJob(store.get());
  const int64_t b = CreateTestJob(store.get());
  auto jobs = store->ListJobs(10);
  ASSERT_TRUE(jobs.ok());
  ASSERT_EQ(jobs->size(), 2u);
  EXPECT_EQ((*jobs)[0].id, b);
  EXPECT_EQ((*jobs)[1].id, a);
  EXPECT_EQ(store->ListJobs(1)->size(), 1u);
}

// The nominal results another job may reuse: only done nominal tasks of jobs
// with the same stored aircraft, never the asking job's own, newest first.
TEST(Store, StoredNominalsAreThoseOfOtherJobsWithTheSameAircraft) {
  auto store = OpenMemory();
  auto worker = store->RegisterWorker("host", 1, 1, 1000);
  ASSERT_TRUE(worker.ok());
  auto finish_nominal = [&](const std::string& result) {
    auto lease = store->LeaseTask(*worker, 2000, kLeaseMs);
    ASSERT_TRUE(lease.ok() && lease->has_value()) << lease.status();
    ASSERT_EQ((*lease)->kind, TaskKind::kNominal);
    ASSERT_TRUE(store->CompleteTask(*worker, (*lease)->id, FakeSolution(result),
                                    CompletionEffects(), 3000)
                    .ok());
  };
  const int64_t a = CreateTestJob(store.get());
  finish_nominal(R"({"nominal": "a"})");
  const int64_t b = CreateTestJob(store.get());
  finish_nominal(R"({"nominal": "b"})");
  // Another aircraft (other document text): not a candidate.
  AircraftRecord other = TestAircraft();
  other.document_json = R"({"name": "test-jet", "weight_lbf": 1})";
  NewTask nominal;
  nominal.payload_json = R"({"heading_to_go_deg": 0})";
  auto c = store->CreateJob(other, R"({"grid_points": 2})", 11, {nominal}, 1000);
  ASSERT_TRUE(c.ok());
  finish_nominal(R"({"nominal": "c"})");
  // A job whose nominal is not done yet: not a candidate either.
  const int64_t d = CreateTestJob(store.get());

  const auto any = [](const std::string&) { return true; };
  auto for_d = store->StoredNominalLike(d, 10, any);
  ASSERT_TRUE(for_d.ok()) << for_d.status();
  ASSERT_TRUE(for_d->has_value());
  EXPECT_EQ((*for_d)->job_id, b);
  EXPECT_EQ((*for_d)->result_json, R"({"nominal": "b"})");
  EXPECT_EQ((*for_d)->options_json, R"({"grid_points": 2})");
  // The most recent one that fits: b refused, a taken; its options seen first.
  std::vector<std::string> seen;
  int calls = 0;
  auto not_b = store->StoredNominalLike(d, 10, [&](const std::string& options) {
    seen.push_back(options);
    return ++calls > 1;
  });
  ASSERT_TRUE(not_b.ok() && not_b->has_value()) << not_b.status();
  EXPECT_EQ((*not_b)->job_id, a);
  EXPECT_EQ((*not_b)->result_json, R"({"nominal": "a"})");
  EXPECT_EQ(seen.size(), 2u);
  auto for_a = store->StoredNominalLike(a, 10, any);
  ASSERT_TRUE(for_a.ok() && for_a->has_value());
  EXPECT_EQ((*for_a)->job_id, b);
  auto for_c = store->StoredNominalLike(*c, 10, any);
  ASSERT_TRUE(for_c.ok());
  EXPECT_FALSE(for_c->has_value());
  // Only the most recent `limit` candidates are looked at.
  auto limited = store->StoredNominalLike(d, 1, [&](const std::string&) { return ++calls > 99; });
  ASSERT_TRUE(limited.ok());
  EXPECT_FALSE(limited->has_value());
  auto none = store->StoredNominalLike(d, 10, [](const std::string&) { return false; });
  ASSERT_TRUE(none.ok());
  EXPECT_FALSE(none->has_value());
  EXPECT_EQ(store->StoredNominalLike(999, 10, any).status().code(), absl::StatusCode::kNotFound);
}

}  // namespace
}  // namespace gtgen::storage
