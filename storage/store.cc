#include "storage/store.h"

#include <algorithm>
#include <cmath>
#include <iterator>
#include <limits>
#include <set>
#include <utility>

#include <nlohmann/json.hpp>

#include "absl/strings/str_cat.h"
#include "common/status_macros.h"
#include "storage/sqlite.h"

namespace gtgen::storage {
namespace {

// Each entry migrates from user_version i to i + 1; never edit a released
// entry, append a new one.
const char* const kMigrations[] = {
    // 0 -> 1: the first schema.
    R"sql(
CREATE TABLE aircraft (
  id INTEGER PRIMARY KEY,
  name TEXT NOT NULL,
  document_json TEXT NOT NULL,          -- aircraft.json as submitted
  files_json TEXT NOT NULL,             -- {"cd0.csv": "<text>", ...}
  created_unix_ms INTEGER NOT NULL
);
CREATE INDEX aircraft_by_name ON aircraft(name);

CREATE TABLE jobs (
  id INTEGER PRIMARY KEY AUTOINCREMENT,
  aircraft_id INTEGER NOT NULL REFERENCES aircraft(id),
  options_json TEXT NOT NULL,           -- core::ToJson(ProblemOptions)
  state TEXT NOT NULL CHECK (state IN ('QUEUED','RUNNING','DONE','FAILED','CANCELLED')),
  reason TEXT NOT NULL DEFAULT '',
  tasks_planned INTEGER NOT NULL,
  grid_json TEXT NOT NULL DEFAULT '',   -- {"energy_to_go_ft": [...], "heading_to_go_deg": [...]}
  created_unix_ms INTEGER NOT NULL,
  started_unix_ms INTEGER NOT NULL DEFAULT 0,
  finished_unix_ms INTEGER NOT NULL DEFAULT 0,
  updated_unix_ms INTEGER NOT NULL
);

CREATE TABLE workers (
  id TEXT PRIMARY KEY,
  hostname TEXT NOT NULL,
  pid INTEGER NOT NULL,
  threads INTEGER NOT NULL,
  registered_unix_ms INTEGER NOT NULL,
  last_seen_unix_ms INTEGER NOT NULL
);

CREATE TABLE tasks (
  id INTEGER PRIMARY KEY AUTOINCREMENT,
  job_id INTEGER NOT NULL REFERENCES jobs(id),
  kind TEXT NOT NULL CHECK (kind IN ('nominal','neighbor')),
  heading_index INTEGER NOT NULL,
  grid_index INTEGER NOT NULL,          -- -1 for the nominal
  perturbation TEXT NOT NULL,           -- '' for the nominal
  payload_json TEXT NOT NULL,
  state TEXT NOT NULL CHECK (state IN ('QUEUED','LEASED','DONE','FAILED','CANCELLED')),
  attempts INTEGER NOT NULL DEFAULT 0,
  lease_owner TEXT NOT NULL DEFAULT '',
  lease_deadline_unix_ms INTEGER NOT NULL DEFAULT 0,
  error TEXT NOT NULL DEFAULT '',
  created_unix_ms INTEGER NOT NULL,
  updated_unix_ms INTEGER NOT NULL,
  UNIQUE (job_id, kind, heading_index, grid_index, perturbation)
);
CREATE INDEX tasks_by_state ON tasks(state, job_id, id);
CREATE INDEX tasks_by_job ON tasks(job_id, state);

CREATE TABLE solutions (
  task_id INTEGER PRIMARY KEY REFERENCES tasks(id),
  job_id INTEGER NOT NULL REFERENCES jobs(id),
  worker_id TEXT NOT NULL,
  converged INTEGER NOT NULL,
  termination TEXT NOT NULL,
  iterations INTEGER NOT NULL,
  residual_norm REAL NOT NULL,
  wall_s REAL NOT NULL,
  node_times_s_json TEXT NOT NULL,      -- [t_0, ..., t_N] s
  nodes_json TEXT NOT NULL,             -- [[E ft, h ft, gamma rad, lambda_E, lambda_h, lambda_gamma], ...]
  result_json TEXT NOT NULL,            -- the core's NominalResult / NeighborResult document
  created_unix_ms INTEGER NOT NULL
);
CREATE INDEX solutions_by_job ON solutions(job_id);

CREATE TABLE gain_points (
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

CREATE TABLE spline_tables (
  job_id INTEGER PRIMARY KEY REFERENCES jobs(id),
  table_json TEXT NOT NULL,             -- core::GainTable::ToJson()
  created_unix_ms INTEGER NOT NULL
);
)sql",
    // 1 -> 2: jobs say which nominal problem they solve, and whether their
    // nominal task waits for another job's nominal of the same problem being
    // solved now (to reuse it) instead of solving it at the same time.
    R"sql(
ALTER TABLE jobs ADD COLUMN nominal_key TEXT NOT NULL DEFAULT '';  -- core::NominalProblemKey
ALTER TABLE jobs ADD COLUMN waits_for_nominal INTEGER NOT NULL DEFAULT 0;
)sql",
    // 2 -> 3: workers prove who they are by the secret issued at registration;
    // only its SHA-256 is kept. A worker registered before (empty) has none
    // and must register again.
    R"sql(
ALTER TABLE workers ADD COLUMN secret_sha256 TEXT NOT NULL DEFAULT '';  -- hex
)sql",
    // 3 -> 4: a 3-D (heading-to-go lattice) job's points carry their lattice
    // fields, as their `gains` entries do (core::LatticePointToJson): NULL for
    // a symmetric job's points and where a value does not apply, as are the
    // agreement digits now (agreement_digits_psi at heading 0; _h and _gamma
    // were NOT NULL, so the table is rebuilt). The symmetric columns of a
    // lattice point hold its C_L and C_L gains (heading 0: the symmetric table's).
    R"sql(
CREATE TABLE gain_points_v4 (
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
  agreement_digits_h REAL,              -- NULL: not applicable
  agreement_digits_gamma REAL,          -- NULL: not applicable
  exact_dcl_dh_per_ft REAL NOT NULL,
  exact_dcl_dgamma_per_rad REAL NOT NULL,
  u_v REAL,                             -- [1] lift vector C_L cos(mu); 3-D jobs only
  u_h REAL,                             -- [1] C_L sin(mu)
  mu_rad REAL,                          -- [rad] bank angle, positive right
  du_v_dh_per_ft REAL,                  -- [1/ft] central difference quotients
  du_v_dgamma_per_rad REAL,             -- [1/rad]
  du_v_dpsi_per_rad REAL,               -- [1/rad] psi: heading-to-go
  du_h_dh_per_ft REAL,                  -- [1/ft]
  du_h_dgamma_per_rad REAL,             -- [1/rad]
  du_h_dpsi_per_rad REAL,               -- [1/rad]
  exact_du_v_dh_per_ft REAL,            -- [1/ft] implicit-function theorem
  exact_du_v_dgamma_per_rad REAL,       -- [1/rad]
  exact_du_v_dpsi_per_rad REAL,         -- [1/rad]
  exact_du_h_dh_per_ft REAL,            -- [1/ft]
  exact_du_h_dgamma_per_rad REAL,       -- [1/rad]
  exact_du_h_dpsi_per_rad REAL,         -- [1/rad]
  dcl_dpsi_per_rad REAL,                -- [1/rad]
  dmu_dh_rad_per_ft REAL,               -- [rad/ft]
  dmu_dgamma_rad_per_rad REAL,          -- [rad/rad]
  dmu_dpsi_rad_per_rad REAL,            -- [rad/rad]
  exact_dcl_dpsi_per_rad REAL,          -- [1/rad]
  exact_dmu_dh_rad_per_ft REAL,         -- [rad/ft]
  exact_dmu_dgamma_rad_per_rad REAL,    -- [rad/rad]
  exact_dmu_dpsi_rad_per_rad REAL,      -- [rad/rad]
  agreement_digits_psi REAL,            -- NULL: not applicable (heading 0)
  PRIMARY KEY (job_id, heading_index, grid_index)
);
INSERT INTO gain_points_v4 (job_id, heading_index, grid_index, heading_to_go_deg, energy_ft,
  energy_to_go_ft, time_s, h_ft, gamma_rad, cl, dcl_dh_per_ft, dcl_dgamma_per_rad,
  agreement_digits_h, agreement_digits_gamma, exact_dcl_dh_per_ft, exact_dcl_dgamma_per_rad)
SELECT job_id, heading_index, grid_index, heading_to_go_deg, energy_ft, energy_to_go_ft, time_s,
  h_ft, gamma_rad, cl, dcl_dh_per_ft, dcl_dgamma_per_rad, agreement_digits_h,
  agreement_digits_gamma, exact_dcl_dh_per_ft, exact_dcl_dgamma_per_rad FROM gain_points;
DROP TABLE gain_points;
ALTER TABLE gain_points_v4 RENAME TO gain_points;
)sql",
    // 4 -> 5: a solution's node times and nodes are not stored beside its
    // result_json, which has them (each completion wrote about 7 KB twice).
    R"sql(
ALTER TABLE solutions DROP COLUMN node_times_s_json;
ALTER TABLE solutions DROP COLUMN nodes_json;
)sql",
    // 5 -> 6: a neighbor result's reduction fields (the few numbers the
    // table reduction reads, sent by the worker with the result) apart from
    // its result_json, so that a job's reduction reads about 100 bytes per
    // result instead of about 8 KB. Rows stored before have none: their
    // reduction reads result_json as before.
    R"sql(
CREATE TABLE reduction_records (
  task_id INTEGER PRIMARY KEY REFERENCES tasks(id),
  record BLOB NOT NULL                  -- the coordinator's, opaque here (v1::ResultSummary)
);
)sql",
    // 6 -> 7: tasks_by_job (job_id, state) goes: tasks_by_state (state, job_id,
    // id) answers the same lookups (with the state, or a list of states,
    // given), and every change of a task's state (a lease, a completion)
    // rewrote an entry in both.
    R"sql(
DROP INDEX tasks_by_job;
)sql",
    // 7 -> 8: the tasks' state CHECK as comparisons, not an IN list: SQLite
    // (3.40) builds a temporary index of a list of more than two values for
    // every row it checks, about 2.5 us of each write of a task row (each
    // lease, completion and planned task). The same states are allowed; the
    // table is rebuilt (a CHECK cannot be altered), its rows, ids and
    // AUTOINCREMENT sequence kept (Store::Migrate runs this with foreign keys
    // off and checks them after).
    R"sql(
CREATE TABLE tasks_v8 (
  id INTEGER PRIMARY KEY AUTOINCREMENT,
  job_id INTEGER NOT NULL REFERENCES jobs(id),
  kind TEXT NOT NULL CHECK (kind IN ('nominal','neighbor')),
  heading_index INTEGER NOT NULL,
  grid_index INTEGER NOT NULL,          -- -1 for the nominal
  perturbation TEXT NOT NULL,           -- '' for the nominal
  payload_json TEXT NOT NULL,
  state TEXT NOT NULL CHECK (state = 'QUEUED' OR state = 'LEASED' OR state = 'DONE' OR
                             state = 'FAILED' OR state = 'CANCELLED'),
  attempts INTEGER NOT NULL DEFAULT 0,
  lease_owner TEXT NOT NULL DEFAULT '',
  lease_deadline_unix_ms INTEGER NOT NULL DEFAULT 0,
  error TEXT NOT NULL DEFAULT '',
  created_unix_ms INTEGER NOT NULL,
  updated_unix_ms INTEGER NOT NULL,
  UNIQUE (job_id, kind, heading_index, grid_index, perturbation)
);
INSERT INTO tasks_v8 (id, job_id, kind, heading_index, grid_index, perturbation, payload_json,
  state, attempts, lease_owner, lease_deadline_unix_ms, error, created_unix_ms, updated_unix_ms)
SELECT id, job_id, kind, heading_index, grid_index, perturbation, payload_json, state, attempts,
  lease_owner, lease_deadline_unix_ms, error, created_unix_ms, updated_unix_ms FROM tasks;
DELETE FROM sqlite_sequence WHERE name = 'tasks_v8';
INSERT INTO sqlite_sequence (name, seq) SELECT 'tasks_v8', seq FROM sqlite_sequence
  WHERE name = 'tasks';
DROP TABLE tasks;
ALTER TABLE tasks_v8 RENAME TO tasks;
CREATE INDEX tasks_by_state ON tasks(state, job_id, id);
)sql",
};
constexpr int kMigrationCount = sizeof(kMigrations) / sizeof(kMigrations[0]);
static_assert(kMigrationCount == kSchemaVersion, "one migration per schema version");

JobState ParseJobState(const std::string& s) {
  if (s == "RUNNING") return JobState::kRunning;
  if (s == "DONE") return JobState::kDone;
  if (s == "FAILED") return JobState::kFailed;
  if (s == "CANCELLED") return JobState::kCancelled;
  return JobState::kQueued;
}

TaskState ParseTaskState(const std::string& s) {
  if (s == "LEASED") return TaskState::kLeased;
  if (s == "DONE") return TaskState::kDone;
  if (s == "FAILED") return TaskState::kFailed;
  if (s == "CANCELLED") return TaskState::kCancelled;
  return TaskState::kQueued;
}

std::string DescribeTask(const TaskRecord& t) {
  if (t.kind == TaskKind::kNominal) {
    return absl::StrCat("task ", t.id, " (nominal, heading index ", t.heading_index, ")");
  }
  return absl::StrCat("task ", t.id, " (grid point ", t.grid_index, ", ", t.perturbation, ")");
}

// NominalSharing's rule, over a task t of job j and a task t2 of job j2:
// t is a nominal task of a job that waits for a nominal being solved, and t2
// is such a nominal (same aircraft row, key and heading index, leased now).
// LeaseTasks passes t over while a t2 exists; GetJob names the oldest j2.
#define GTGEN_WAITING_NOMINAL "t.kind = 'nominal' AND j.waits_for_nominal = 1"
#define GTGEN_NOMINAL_BEING_SOLVED_FOR_IT                                           \
  "t2.kind = 'nominal' AND t2.state = 'LEASED' AND t2.heading_index = t.heading_index " \
  "AND j2.id != j.id AND j2.aircraft_id = j.aircraft_id AND j2.nominal_key = j.nominal_key"

constexpr const char* kTaskColumns =
    "id, job_id, kind, heading_index, grid_index, perturbation, payload_json, state, attempts, "
    "lease_owner, lease_deadline_unix_ms, error";

// The columns of a gain_points row other than job_id, in the schema's order:
// heading_index and grid_index, then these (the one list of them besides the
// schema; binding, reading and GainPointColumnValues use it).
constexpr int kGainPointIndexColumns = 2;
struct SymmetricColumn {
  const char* name;
  double GainPointRecord::*field;
};
constexpr SymmetricColumn kSymmetricColumns[] = {
    {"heading_to_go_deg", &GainPointRecord::heading_to_go_deg},
    {"energy_ft", &GainPointRecord::energy_ft},
    {"energy_to_go_ft", &GainPointRecord::energy_to_go_ft},
    {"time_s", &GainPointRecord::time_s},
    {"h_ft", &GainPointRecord::h_ft},
    {"gamma_rad", &GainPointRecord::gamma_rad},
    {"cl", &GainPointRecord::cl},
    {"dcl_dh_per_ft", &GainPointRecord::dcl_dh_per_ft},
    {"dcl_dgamma_per_rad", &GainPointRecord::dcl_dgamma_per_rad},
    {"agreement_digits_h", &GainPointRecord::agreement_digits_h},
    {"agreement_digits_gamma", &GainPointRecord::agreement_digits_gamma},
    {"exact_dcl_dh_per_ft", &GainPointRecord::exact_dcl_dh_per_ft},
    {"exact_dcl_dgamma_per_rad", &GainPointRecord::exact_dcl_dgamma_per_rad},
};
// Schema 4: NULL for a symmetric job's points.
struct LatticeColumn {
  const char* name;
  double LatticeGainFields::*field;
};
constexpr LatticeColumn kLatticeColumns[] = {
    {"u_v", &LatticeGainFields::u_v},
    {"u_h", &LatticeGainFields::u_h},
    {"mu_rad", &LatticeGainFields::mu_rad},
    {"du_v_dh_per_ft", &LatticeGainFields::du_v_dh_per_ft},
    {"du_v_dgamma_per_rad", &LatticeGainFields::du_v_dgamma_per_rad},
    {"du_v_dpsi_per_rad", &LatticeGainFields::du_v_dpsi_per_rad},
    {"du_h_dh_per_ft", &LatticeGainFields::du_h_dh_per_ft},
    {"du_h_dgamma_per_rad", &LatticeGainFields::du_h_dgamma_per_rad},
    {"du_h_dpsi_per_rad", &LatticeGainFields::du_h_dpsi_per_rad},
    {"exact_du_v_dh_per_ft", &LatticeGainFields::exact_du_v_dh_per_ft},
    {"exact_du_v_dgamma_per_rad", &LatticeGainFields::exact_du_v_dgamma_per_rad},
    {"exact_du_v_dpsi_per_rad", &LatticeGainFields::exact_du_v_dpsi_per_rad},
    {"exact_du_h_dh_per_ft", &LatticeGainFields::exact_du_h_dh_per_ft},
    {"exact_du_h_dgamma_per_rad", &LatticeGainFields::exact_du_h_dgamma_per_rad},
    {"exact_du_h_dpsi_per_rad", &LatticeGainFields::exact_du_h_dpsi_per_rad},
    {"dcl_dpsi_per_rad", &LatticeGainFields::dcl_dpsi_per_rad},
    {"dmu_dh_rad_per_ft", &LatticeGainFields::dmu_dh_rad_per_ft},
    {"dmu_dgamma_rad_per_rad", &LatticeGainFields::dmu_dgamma_rad_per_rad},
    {"dmu_dpsi_rad_per_rad", &LatticeGainFields::dmu_dpsi_rad_per_rad},
    {"exact_dcl_dpsi_per_rad", &LatticeGainFields::exact_dcl_dpsi_per_rad},
    {"exact_dmu_dh_rad_per_ft", &LatticeGainFields::exact_dmu_dh_rad_per_ft},
    {"exact_dmu_dgamma_rad_per_rad", &LatticeGainFields::exact_dmu_dgamma_rad_per_rad},
    {"exact_dmu_dpsi_rad_per_rad", &LatticeGainFields::exact_dmu_dpsi_rad_per_rad},
    {"agreement_digits_psi", &LatticeGainFields::agreement_digits_psi},
};
constexpr int kGainPointColumnCount = kGainPointIndexColumns +
                                      static_cast<int>(std::size(kSymmetricColumns)) +
                                      static_cast<int>(std::size(kLatticeColumns));

// "heading_index, grid_index, heading_to_go_deg, ..., agreement_digits_psi".
const std::string& GainPointColumnList() {
  static const std::string* const list = [] {
    auto* s = new std::string("heading_index, grid_index");
    for (const SymmetricColumn& c : kSymmetricColumns) absl::StrAppend(s, ", ", c.name);
    for (const LatticeColumn& c : kLatticeColumns) absl::StrAppend(s, ", ", c.name);
    return s;
  }();
  return *list;
}

// Binds `p` to parameters first, first + 1, ... in GainPointColumnList order;
// NULL for the lattice columns of a symmetric point and for NaN (does not apply).
// `value` at parameter i; NULL for NaN (does not apply).
void BindOrNull(int i, double value, Statement* st) {
  if (std::isnan(value)) {
    st->BindNull(i);
  } else {
    st->Bind(i, value);
  }
}

// Column i as a double; NaN for NULL.
double ColumnOrNan(const Statement& st, int i) {
  return st.ColumnIsNull(i) ? std::numeric_limits<double>::quiet_NaN() : st.ColumnDouble(i);
}

void BindGainPoint(const GainPointRecord& p, int first, Statement* st) {
  st->Bind(first, p.heading_index).Bind(first + 1, p.grid_index);
  int i = first + kGainPointIndexColumns;
  for (const SymmetricColumn& c : kSymmetricColumns) BindOrNull(i++, p.*c.field, st);
  for (const LatticeColumn& c : kLatticeColumns) {
    if (p.lattice) {
      BindOrNull(i++, *p.lattice.*c.field, st);
    } else {
      st->BindNull(i++);
    }
  }
}

// A row selected as GainPointColumnList: lattice fields if any of their
// columns is not NULL; a NULL column is NaN (does not apply).
GainPointRecord ReadGainPoint(const Statement& st) {
  GainPointRecord p;
  p.heading_index = static_cast<int>(st.ColumnInt(0));
  p.grid_index = static_cast<int>(st.ColumnInt(1));
  int i = kGainPointIndexColumns;
  for (const SymmetricColumn& c : kSymmetricColumns) p.*c.field = ColumnOrNan(st, i++);
  LatticeGainFields lattice;
  bool any = false;
  for (const LatticeColumn& c : kLatticeColumns) {
    any |= !st.ColumnIsNull(i);
    lattice.*c.field = ColumnOrNan(st, i++);
  }
  if (any) p.lattice = lattice;
  return p;
}

TaskRecord ReadTask(const Statement& st) {
  TaskRecord t;
  t.id = st.ColumnInt(0);
  t.job_id = st.ColumnInt(1);
  t.kind = st.ColumnText(2) == "neighbor" ? TaskKind::kNeighbor : TaskKind::kNominal;
  t.heading_index = static_cast<int>(st.ColumnInt(3));
  t.grid_index = static_cast<int>(st.ColumnInt(4));
  t.perturbation = st.ColumnText(5);
  t.payload_json = st.ColumnText(6);
  t.state = ParseTaskState(st.ColumnText(7));
  t.attempts = static_cast<int>(st.ColumnInt(8));
  t.lease_owner = st.ColumnText(9);
  t.lease_deadline_unix_ms = st.ColumnInt(10);
  t.error = st.ColumnText(11);
  return t;
}

absl::Status InsertTask(Database* db, int64_t job_id, const NewTask& task, int64_t now_ms) {
  GTGEN_ASSIGN_OR_RETURN(Statement st,
                         db->Prepare("INSERT INTO tasks (job_id, kind, heading_index, grid_index, "
                                     "perturbation, payload_json, state, created_unix_ms, "
                                     "updated_unix_ms) VALUES (?, ?, ?, ?, ?, ?, 'QUEUED', ?, ?)"));
  st.Bind(1, job_id)
      .Bind(2, TaskKindName(task.kind))
      .Bind(3, task.heading_index)
      .Bind(4, task.grid_index)
      .Bind(5, task.perturbation)
      .Bind(6, task.payload_json)
      .Bind(7, now_ms)
      .Bind(8, now_ms);
  return st.Run();
}

}  // namespace

std::vector<std::pair<std::string, std::optional<double>>> GainPointColumnValues(
    const GainPointRecord& p) {
  std::vector<std::pair<std::string, std::optional<double>>> out;
  out.reserve(kGainPointColumnCount);
  out.emplace_back("heading_index", p.heading_index);
  out.emplace_back("grid_index", p.grid_index);
  for (const SymmetricColumn& c : kSymmetricColumns) {
    std::optional<double> v;
    if (!std::isnan(p.*c.field)) v = p.*c.field;
    out.emplace_back(c.name, v);
  }
  for (const LatticeColumn& c : kLatticeColumns) {
    std::optional<double> v;
    if (p.lattice && !std::isnan(*p.lattice.*c.field)) v = *p.lattice.*c.field;
    out.emplace_back(c.name, v);
  }
  return out;
}

const char* JobStateName(JobState s) {
  switch (s) {
    case JobState::kQueued: return "QUEUED";
    case JobState::kRunning: return "RUNNING";
    case JobState::kDone: return "DONE";
    case JobState::kFailed: return "FAILED";
    case JobState::kCancelled: return "CANCELLED";
  }
  return "QUEUED";
}

const char* TaskStateName(TaskState s) {
  switch (s) {
    case TaskState::kQueued: return "QUEUED";
    case TaskState::kLeased: return "LEASED";
    case TaskState::kDone: return "DONE";
    case TaskState::kFailed: return "FAILED";
    case TaskState::kCancelled: return "CANCELLED";
  }
  return "QUEUED";
}

const char* TaskKindName(TaskKind k) { return k == TaskKind::kNeighbor ? "neighbor" : "nominal"; }

bool IsTerminal(JobState s) {
  return s == JobState::kDone || s == JobState::kFailed || s == JobState::kCancelled;
}

Store::Store(std::unique_ptr<Database> db) : db_(std::move(db)) {}
Store::~Store() = default;

absl::StatusOr<std::unique_ptr<Store>> Store::Open(const std::string& path) {
  GTGEN_ASSIGN_OR_RETURN(std::unique_ptr<Database> db, Database::Open(path));
  if (path != ":memory:" && !path.empty()) {
    GTGEN_ASSIGN_OR_RETURN(Statement st, db->Prepare("PRAGMA journal_mode=WAL"));
    GTGEN_RETURN_IF_ERROR(st.Run());
  }
  GTGEN_RETURN_IF_ERROR(db->Exec("PRAGMA foreign_keys=ON"));
  GTGEN_RETURN_IF_ERROR(db->Exec("PRAGMA synchronous=NORMAL"));
  std::unique_ptr<Store> store(new Store(std::move(db)));
  GTGEN_RETURN_IF_ERROR(store->Migrate());
  return store;
}

absl::Status Store::Migrate() {
  std::lock_guard<std::mutex> lock(mu_);
  int version = 0;
  {
    GTGEN_ASSIGN_OR_RETURN(Statement st, db_->Prepare("PRAGMA user_version"));
    GTGEN_ASSIGN_OR_RETURN(bool row, st.Step());
    if (row) version = static_cast<int>(st.ColumnInt(0));
  }
  if (version >= kSchemaVersion) return MigrateLocked();  // nothing to do, or too new
  // A migration may rebuild a table other tables refer to (7 -> 8: tasks):
  // SQLite's procedure for that runs with foreign keys off (a pragma that
  // has no effect inside a transaction), each migration checked with
  // foreign_key_check before its commit; they are on again after.
  GTGEN_RETURN_IF_ERROR(db_->Exec("PRAGMA foreign_keys=OFF"));
  absl::Status migrated = MigrateLocked();
  absl::Status on = db_->Exec("PRAGMA foreign_keys=ON");
  return migrated.ok() ? on : migrated;
}

absl::Status Store::MigrateLocked() {
  while (true) {
    Transaction txn(db_.get());
    GTGEN_RETURN_IF_ERROR(txn.status());
    int version = 0;
    {
      // Reset before the migration runs: a statement still reading would
      // lock the tables a migration drops.
      GTGEN_ASSIGN_OR_RETURN(Statement st, db_->Prepare("PRAGMA user_version"));
      GTGEN_ASSIGN_OR_RETURN(bool row, st.Step());
      if (row) version = static_cast<int>(st.ColumnInt(0));
    }
    if (version > kSchemaVersion) {
      return absl::FailedPreconditionError(
          absl::StrCat("database schema version ", version, " is newer than this program's ",
                       kSchemaVersion, ": use a newer gtgen-coordinator"));
    }
    if (version == kSchemaVersion) return absl::OkStatus();
    GTGEN_RETURN_IF_ERROR(db_->Exec(kMigrations[version]));
    {
      GTGEN_ASSIGN_OR_RETURN(Statement check, db_->Prepare("PRAGMA foreign_key_check"));
      GTGEN_ASSIGN_OR_RETURN(bool violation, check.Step());
      if (violation) {
        return absl::DataLossError(absl::StrCat(
            "migration to schema ", version + 1, ": a row of ", check.ColumnText(0),
            " refers to a missing row of ", check.ColumnText(2), " (not migrated)"));
      }
    }
    GTGEN_RETURN_IF_ERROR(db_->Exec(absl::StrCat("PRAGMA user_version = ", version + 1)));
    GTGEN_RETURN_IF_ERROR(txn.Commit());
  }
}

absl::StatusOr<int> Store::SchemaVersion() {
  std::lock_guard<std::mutex> lock(mu_);
  GTGEN_ASSIGN_OR_RETURN(Statement st, db_->Prepare("PRAGMA user_version"));
  GTGEN_ASSIGN_OR_RETURN(bool row, st.Step());
  return row ? static_cast<int>(st.ColumnInt(0)) : 0;
}

void Store::SetFaultInjector(std::function<absl::Status(std::string_view sql)> injector) {
  std::lock_guard<std::mutex> lock(mu_);
  db_->SetFaultInjector(std::move(injector));
}

absl::StatusOr<int64_t> Store::CreateJob(const AircraftRecord& aircraft,
                                         std::string_view options_json, int tasks_planned,
                                         const std::vector<NewTask>& tasks, int64_t now_ms,
                                         const NominalSharing& sharing) {
  std::lock_guard<std::mutex> lock(mu_);
  nlohmann::json files = nlohmann::json::object();
  for (const auto& [name, text] : aircraft.files) files[name] = text;
  const std::string files_json = files.dump();

  Transaction txn(db_.get());
  GTGEN_RETURN_IF_ERROR(txn.status());
  int64_t aircraft_id = 0;
  {
    GTGEN_ASSIGN_OR_RETURN(Statement st,
                           db_->Prepare("SELECT id FROM aircraft WHERE name = ? AND "
                                        "document_json = ? AND files_json = ?"));
    st.Bind(1, aircraft.name).Bind(2, aircraft.document_json).Bind(3, files_json);
    GTGEN_ASSIGN_OR_RETURN(bool row, st.Step());
    if (row) aircraft_id = st.ColumnInt(0);
  }
  if (aircraft_id == 0) {
    GTGEN_ASSIGN_OR_RETURN(Statement st,
                           db_->Prepare("INSERT INTO aircraft (name, document_json, files_json, "
                                        "created_unix_ms) VALUES (?, ?, ?, ?)"));
    st.Bind(1, aircraft.name).Bind(2, aircraft.document_json).Bind(3, files_json).Bind(4, now_ms);
    GTGEN_RETURN_IF_ERROR(st.Run());
    aircraft_id = db_->LastInsertRowId();
  }
  int64_t job_id = 0;
  {
    GTGEN_ASSIGN_OR_RETURN(Statement st,
                           db_->Prepare("INSERT INTO jobs (aircraft_id, options_json, state, "
                                        "tasks_planned, created_unix_ms, updated_unix_ms, "
                                        "nominal_key, waits_for_nominal) "
                                        "VALUES (?, ?, 'QUEUED', ?, ?, ?, ?, ?)"));
    st.Bind(1, aircraft_id)
        .Bind(2, options_json)
        .Bind(3, tasks_planned)
        .Bind(4, now_ms)
        .Bind(5, now_ms)
        .Bind(6, sharing.nominal_key)
        .Bind(7, sharing.waits_for_nominal && !sharing.nominal_key.empty() ? 1 : 0);
    GTGEN_RETURN_IF_ERROR(st.Run());
    job_id = db_->LastInsertRowId();
  }
  for (const NewTask& task : tasks) GTGEN_RETURN_IF_ERROR(InsertTask(db_.get(), job_id, task, now_ms));
  GTGEN_RETURN_IF_ERROR(txn.Commit());
  queued_neighbors_.erase(job_id);
  return job_id;
}

absl::StatusOr<JobRecord> Store::GetJobLocked(int64_t job_id) {
  JobRecord job;
  {
    GTGEN_ASSIGN_OR_RETURN(
        Statement st,
        db_->Prepare("SELECT j.id, a.name, j.options_json, j.state, j.reason, j.tasks_planned, "
                     "j.created_unix_ms, j.started_unix_ms, j.finished_unix_ms, "
                     "j.updated_unix_ms, j.grid_json FROM jobs j JOIN aircraft a ON "
                     "a.id = j.aircraft_id WHERE j.id = ?"));
    st.Bind(1, job_id);
    GTGEN_ASSIGN_OR_RETURN(bool row, st.Step());
    if (!row) return absl::NotFoundError(absl::StrCat("job ", job_id, " not found"));
    job.id = st.ColumnInt(0);
    job.aircraft_name = st.ColumnText(1);
    job.options_json = st.ColumnText(2);
    job.state = ParseJobState(st.ColumnText(3));
    job.reason = st.ColumnText(4);
    job.tasks_total = static_cast<int>(st.ColumnInt(5));
    job.created_unix_ms = st.ColumnInt(6);
    job.started_unix_ms = st.ColumnInt(7);
    job.finished_unix_ms = st.ColumnInt(8);
    job.updated_unix_ms = st.ColumnInt(9);
    job.grid_json = st.ColumnText(10);
  }
  {
    GTGEN_ASSIGN_OR_RETURN(
        Statement st,
        db_->Prepare("SELECT COUNT(*), TOTAL(state = 'DONE'), TOTAL(state = 'FAILED'), "
                     "TOTAL(state = 'LEASED'), TOTAL(state = 'QUEUED') FROM tasks "
                     "WHERE state IN ('QUEUED', 'LEASED', 'DONE', 'FAILED') AND job_id = ?"));
    st.Bind(1, job_id);
    GTGEN_ASSIGN_OR_RETURN(bool row, st.Step());
    if (row) {
      // Cancelled tasks still count toward the total (they were planned).
      job.tasks_done = static_cast<int>(st.ColumnInt(1));
      job.tasks_failed = static_cast<int>(st.ColumnInt(2));
      job.tasks_running = static_cast<int>(st.ColumnInt(3));
      job.tasks_queued = static_cast<int>(st.ColumnInt(4));
    }
  }
  {
    GTGEN_ASSIGN_OR_RETURN(Statement st,
                           db_->Prepare("SELECT TOTAL(converged = 0), TOTAL(wall_s) FROM "
                                        "solutions WHERE job_id = ?"));
    st.Bind(1, job_id);
    GTGEN_ASSIGN_OR_RETURN(bool row, st.Step());
    if (row) {
      job.tasks_failed += static_cast<int>(st.ColumnInt(0));
      job.solve_wall_s = st.ColumnDouble(1);
    }
  }
  {
    GTGEN_ASSIGN_OR_RETURN(
        Statement st,
        db_->Prepare("SELECT COUNT(*), COUNT(s.task_id), MAX(s.created_unix_ms) FROM tasks t "
                     "LEFT JOIN solutions s ON s.task_id = t.id WHERE t.job_id = ? AND "
                     "t.kind = 'nominal' AND t.state != 'CANCELLED'"));
    st.Bind(1, job_id);
    GTGEN_ASSIGN_OR_RETURN(bool row, st.Step());
    if (row && st.ColumnInt(0) > 0 && st.ColumnInt(0) == st.ColumnInt(1)) {
      job.nominals_done_unix_ms = st.ColumnInt(2);
    }
  }
  if (job.tasks_running == 0 && job.tasks_queued > 0) {
    // The job LeaseTasks makes this job's queued nominal task wait for.
    GTGEN_ASSIGN_OR_RETURN(
        Statement st,
        db_->Prepare("SELECT MIN(j2.id) FROM jobs j JOIN tasks t ON t.job_id = j.id "
                     "JOIN tasks t2 JOIN jobs j2 ON j2.id = t2.job_id WHERE j.id = ? AND "
                     "t.state = 'QUEUED' AND " GTGEN_WAITING_NOMINAL " AND "
                     GTGEN_NOMINAL_BEING_SOLVED_FOR_IT));
    st.Bind(1, job_id);
    GTGEN_ASSIGN_OR_RETURN(bool row, st.Step());
    if (row) job.waiting_for_nominal_of_job = st.ColumnInt(0);
  }
  {
    GTGEN_ASSIGN_OR_RETURN(
        Statement st,
        db_->Prepare("SELECT s.worker_id, COALESCE(w.hostname, ''), COUNT(*) FROM solutions s "
                     "LEFT JOIN workers w ON w.id = s.worker_id WHERE s.job_id = ? "
                     "GROUP BY s.worker_id ORDER BY s.worker_id"));
    st.Bind(1, job_id);
    while (true) {
      GTGEN_ASSIGN_OR_RETURN(bool row, st.Step());
      if (!row) break;
      job.workers.push_back(
          {st.ColumnText(0), st.ColumnText(1), static_cast<int>(st.ColumnInt(2))});
    }
  }
  return job;
}

absl::StatusOr<JobRecord> Store::GetJob(int64_t job_id) {
  std::lock_guard<std::mutex> lock(mu_);
  return GetJobLocked(job_id);
}

absl::StatusOr<std::vector<JobRecord>> Store::ListJobs(int limit) {
  std::lock_guard<std::mutex> lock(mu_);
  std::vector<int64_t> ids;
  {
    GTGEN_ASSIGN_OR_RETURN(Statement st, db_->Prepare("SELECT id FROM jobs ORDER BY id DESC LIMIT ?"));
    st.Bind(1, limit > 0 ? limit : 100);
    while (true) {
      GTGEN_ASSIGN_OR_RETURN(bool row, st.Step());
      if (!row) break;
      ids.push_back(st.ColumnInt(0));
    }
  }
  std::vector<JobRecord> jobs;
  for (int64_t id : ids) {
    GTGEN_ASSIGN_OR_RETURN(JobRecord job, GetJobLocked(id));
    jobs.push_back(std::move(job));
  }
  return jobs;
}

absl::StatusOr<JobState> Store::GetJobState(int64_t job_id) {
  std::lock_guard<std::mutex> lock(mu_);
  return JobStateLocked(job_id);
}

absl::StatusOr<JobState> Store::JobStateLocked(int64_t job_id) {
  GTGEN_ASSIGN_OR_RETURN(Statement st, db_->Prepare("SELECT state FROM jobs WHERE id = ?"));
  st.Bind(1, job_id);
  GTGEN_ASSIGN_OR_RETURN(bool row, st.Step());
  if (!row) return absl::NotFoundError(absl::StrCat("job ", job_id, " not found"));
  return ParseJobState(st.ColumnText(0));
}

absl::Status Store::CancelOpenTasksLocked(int64_t job_id, int64_t now_ms) {
  queued_neighbors_.erase(job_id);
  GTGEN_ASSIGN_OR_RETURN(Statement st,
                         db_->Prepare("UPDATE tasks SET state = 'CANCELLED', lease_owner = '', "
                                      "lease_deadline_unix_ms = 0, updated_unix_ms = ? "
                                      "WHERE job_id = ? AND state IN ('QUEUED', 'LEASED')"));
  st.Bind(1, now_ms).Bind(2, job_id);
  return st.Run();
}

absl::Status Store::FailJobLocked(int64_t job_id, std::string_view reason, int64_t now_ms) {
  GTGEN_ASSIGN_OR_RETURN(JobState state, JobStateLocked(job_id));
  if (IsTerminal(state)) return absl::OkStatus();
  GTGEN_ASSIGN_OR_RETURN(Statement st,
                         db_->Prepare("UPDATE jobs SET state = 'FAILED', reason = ?, "
                                      "finished_unix_ms = ?, updated_unix_ms = ? WHERE id = ?"));
  st.Bind(1, reason).Bind(2, now_ms).Bind(3, now_ms).Bind(4, job_id);
  GTGEN_RETURN_IF_ERROR(st.Run());
  return CancelOpenTasksLocked(job_id, now_ms);
}

absl::Status Store::FailJob(int64_t job_id, std::string_view reason, int64_t now_ms) {
  std::lock_guard<std::mutex> lock(mu_);
  Transaction txn(db_.get());
  GTGEN_RETURN_IF_ERROR(txn.status());
  GTGEN_RETURN_IF_ERROR(FailJobLocked(job_id, reason, now_ms));
  return txn.Commit();
}

absl::StatusOr<JobRecord> Store::CancelJob(int64_t job_id, int64_t now_ms) {
  std::lock_guard<std::mutex> lock(mu_);
  Transaction txn(db_.get());
  GTGEN_RETURN_IF_ERROR(txn.status());
  GTGEN_ASSIGN_OR_RETURN(JobState state, JobStateLocked(job_id));
  if (state == JobState::kDone || state == JobState::kFailed) {
    return absl::FailedPreconditionError(
        absl::StrCat("job ", job_id, " is ", JobStateName(state), ": nothing to cancel"));
  }
  if (state != JobState::kCancelled) {
    GTGEN_ASSIGN_OR_RETURN(Statement st,
                           db_->Prepare("UPDATE jobs SET state = 'CANCELLED', reason = "
                                        "'cancelled by request', finished_unix_ms = ?, "
                                        "updated_unix_ms = ? WHERE id = ?"));
    st.Bind(1, now_ms).Bind(2, now_ms).Bind(3, job_id);
    GTGEN_RETURN_IF_ERROR(st.Run());
    GTGEN_RETURN_IF_ERROR(CancelOpenTasksLocked(job_id, now_ms));
  }
  GTGEN_ASSIGN_OR_RETURN(JobRecord job, GetJobLocked(job_id));
  GTGEN_RETURN_IF_ERROR(txn.Commit());
  return job;
}

absl::StatusOr<std::string> Store::RegisterWorker(std::string_view hostname, int pid, int threads,
                                                  int64_t now_ms, std::string_view secret_sha256) {
  std::lock_guard<std::mutex> lock(mu_);
  Transaction txn(db_.get());
  GTGEN_RETURN_IF_ERROR(txn.status());
  int64_t next = 1;
  {
    GTGEN_ASSIGN_OR_RETURN(Statement st, db_->Prepare("SELECT COALESCE(MAX(rowid), 0) + 1 FROM workers"));
    GTGEN_ASSIGN_OR_RETURN(bool row, st.Step());
    if (row) next = st.ColumnInt(0);
  }
  const std::string id = absl::StrCat("worker-", next);
  GTGEN_ASSIGN_OR_RETURN(Statement st,
                         db_->Prepare("INSERT INTO workers (id, hostname, pid, threads, "
                                      "registered_unix_ms, last_seen_unix_ms, secret_sha256) "
                                      "VALUES (?, ?, ?, ?, ?, ?, ?)"));
  st.Bind(1, id).Bind(2, hostname).Bind(3, pid).Bind(4, threads).Bind(5, now_ms).Bind(6, now_ms)
      .Bind(7, secret_sha256);
  GTGEN_RETURN_IF_ERROR(st.Run());
  GTGEN_RETURN_IF_ERROR(txn.Commit());
  SetLastSeenLocked(id, now_ms);
  return id;
}

absl::StatusOr<bool> Store::WorkerExists(std::string_view worker_id) {
  std::lock_guard<std::mutex> lock(mu_);
  GTGEN_ASSIGN_OR_RETURN(Statement st, db_->Prepare("SELECT 1 FROM workers WHERE id = ?"));
  st.Bind(1, worker_id);
  return st.Step();
}

absl::StatusOr<std::optional<std::string>> Store::WorkerSecretSha256(std::string_view worker_id) {
  std::lock_guard<std::mutex> lock(mu_);
  GTGEN_ASSIGN_OR_RETURN(Statement st,
                         db_->Prepare("SELECT secret_sha256 FROM workers WHERE id = ?"));
  st.Bind(1, worker_id);
  GTGEN_ASSIGN_OR_RETURN(bool row, st.Step());
  if (!row) return std::optional<std::string>();
  return std::optional<std::string>(st.ColumnText(0));
}

absl::StatusOr<std::optional<TaskRecord>> Store::LeaseTask(std::string_view worker_id,
                                                           int64_t now_ms, int64_t lease_ms) {
  GTGEN_ASSIGN_OR_RETURN(std::vector<TaskRecord> tasks, LeaseTasks(worker_id, now_ms, lease_ms, 1));
  if (tasks.empty()) return std::optional<TaskRecord>();
  return std::optional<TaskRecord>(std::move(tasks.front()));
}

absl::StatusOr<std::vector<TaskRecord>> Store::LeaseTasks(std::string_view worker_id,
                                                          int64_t now_ms, int64_t lease_ms,
                                                          int max_tasks) {
  std::lock_guard<std::mutex> lock(mu_);
  Transaction txn(db_.get());
  GTGEN_RETURN_IF_ERROR(txn.status());
  bool known_worker = false;
  GTGEN_ASSIGN_OR_RETURN(std::vector<TaskRecord> tasks,
                         LeaseTasksLocked(worker_id, now_ms, lease_ms, max_tasks, &known_worker));
  if (tasks.empty()) return tasks;
  if (absl::Status s = txn.Commit(); !s.ok()) {
    queued_neighbors_.erase(tasks.front().job_id);  // rolled back: counted again
    return s;
  }
  AfterLeaseCommittedLocked(worker_id, now_ms, tasks, known_worker);
  return tasks;
}

absl::StatusOr<std::vector<TaskRecord>> Store::LeaseTasksLocked(std::string_view worker_id,
                                                                int64_t now_ms, int64_t lease_ms,
                                                                int max_tasks, bool* known_worker) {
  *known_worker = false;
  int64_t first_id = 0;
  int64_t job_id = 0;
  TaskKind kind = TaskKind::kNominal;
  bool lattice = false;  // the first task is a 3-D lattice member's (LatticeTasksFirst)
  {
    GTGEN_ASSIGN_OR_RETURN(
        Statement st,
        db_->Prepare(
            "SELECT t.id, t.job_id, t.kind, t.heading_index > 0 OR t.perturbation IN "
            "('plus_psi', 'minus_psi') FROM tasks t JOIN jobs j ON j.id = t.job_id "
            "WHERE t.state = 'QUEUED' AND j.state IN ('QUEUED', 'RUNNING') "
            // A nominal task that waits for the same problem's nominal of
            // another job, leased now: its result will be offered for reuse.
            "AND NOT (" GTGEN_WAITING_NOMINAL " AND EXISTS (SELECT 1 FROM tasks t2 JOIN jobs j2 "
            "ON j2.id = t2.job_id WHERE " GTGEN_NOMINAL_BEING_SOLVED_FOR_IT ")) "
            "ORDER BY t.job_id, t.id LIMIT 1"));
    GTGEN_ASSIGN_OR_RETURN(bool row, st.Step());
    if (!row) return std::vector<TaskRecord>();
    first_id = st.ColumnInt(0);
    job_id = st.ColumnInt(1);
    kind = st.ColumnText(2) == "neighbor" ? TaskKind::kNeighbor : TaskKind::kNominal;
    lattice = kind == TaskKind::kNeighbor && st.ColumnInt(3) != 0;
  }
  int64_t share = 1;
  if (kind == TaskKind::kNeighbor && max_tasks > 1) {
    // This lease's share: the job's queued neighbor tasks over twice the live
    // workers (leased or renewed within lease_ms, this one included), so that
    // the end of the queue still spreads over every worker. Both counts are
    // kept in memory (a count per lease made each lease O(queued tasks) and
    // O(registered workers)).
    GTGEN_RETURN_IF_ERROR(LoadLastSeenLocked());
    const int64_t live = 1 + CountSeenSinceLocked(now_ms - lease_ms, worker_id);
    GTGEN_ASSIGN_OR_RETURN(int64_t queued, QueuedNeighborsLocked(job_id));
    share = std::min<int64_t>(max_tasks, std::max<int64_t>(1, queued / (2 * live)));
  }
  // The first task and up to share - 1 more queued neighbor tasks of its job
  // (lowest ids first), leased and read in one statement (their rows as
  // leased; RETURNING gives them in no particular order); in a 3-D job's
  // lattice phase, this worker's own lattice tasks first.
  std::vector<TaskRecord> tasks;
  tasks.reserve(static_cast<size_t>(share));
  if (lattice) {
    GTGEN_ASSIGN_OR_RETURN(tasks, LeaseOwnLatticeTasksLocked(worker_id, job_id, now_ms,
                                                             lease_ms, share));
  }
  const bool own = !tasks.empty();
  if (!own) {
    GTGEN_ASSIGN_OR_RETURN(
        tasks, LeaseChosenTasksLocked(
                   worker_id, now_ms, lease_ms,
                   "SELECT ? UNION ALL SELECT id FROM (SELECT id FROM tasks WHERE job_id = ? AND "
                   "state = 'QUEUED' AND kind = 'neighbor' AND id > ? ORDER BY id LIMIT ?)",
                   [&](Statement& st) {
                     st.Bind(4, first_id).Bind(5, job_id).Bind(6, first_id).Bind(7, share - 1);
                   }));
  }
  if (tasks.empty() || tasks.size() > static_cast<size_t>(share)) {
    return absl::InternalError(absl::StrCat("task ", first_id, ": lease of ", share,
                                            " tasks updated ", tasks.size()));
  }
  std::sort(tasks.begin(), tasks.end(),
            [](const TaskRecord& a, const TaskRecord& b) { return a.id < b.id; });
  if (own) first_id = tasks.front().id;
  if (tasks.front().id != first_id) {
    return absl::InternalError(absl::StrCat("task ", first_id, " vanished while leased"));
  }
  {
    GTGEN_ASSIGN_OR_RETURN(Statement st,
                           db_->Prepare("UPDATE jobs SET state = 'RUNNING', started_unix_ms = ?, "
                                        "updated_unix_ms = ? WHERE id = ? AND state = 'QUEUED'"));
    st.Bind(1, now_ms).Bind(2, now_ms).Bind(3, job_id);
    GTGEN_RETURN_IF_ERROR(st.Run());
  }
  {
    GTGEN_ASSIGN_OR_RETURN(Statement st,
                           db_->Prepare("UPDATE workers SET last_seen_unix_ms = ? WHERE id = ?"));
    st.Bind(1, now_ms).Bind(2, worker_id);
    GTGEN_RETURN_IF_ERROR(st.Run());
    *known_worker = db_->Changes() > 0;
  }
  // The queue's count as this transaction leaves it (a later lease in the
  // same transaction reads it); whoever rolls the lease back drops it.
  if (kind == TaskKind::kNeighbor) {
    auto queued = queued_neighbors_.find(job_id);
    if (queued != queued_neighbors_.end()) {
      queued->second = std::max<int64_t>(0, queued->second - static_cast<int64_t>(tasks.size()));
    }
  }
  return tasks;
}

// Up to `share` queued lattice tasks of the 3-D job (the members' +-h,
// +-gamma, +-psi, ids ascending) whose grid point's heading chain this worker
// solved (the chain's task keeps its lease owner when done), leased. The
// worker keeps the arc matrices of the members of the chains it solved
// (core::MemberTransitionCache); on another worker the first task of a point
// integrates them (about 0.1 s, as much as two of its solves). Empty when it
// has none queued (it then takes the oldest, LeaseTasksLocked).
absl::StatusOr<std::vector<TaskRecord>> Store::LeaseOwnLatticeTasksLocked(
    std::string_view worker_id, int64_t job_id, int64_t now_ms, int64_t lease_ms,
    int64_t share) {
  return LeaseChosenTasksLocked(
      worker_id, now_ms, lease_ms,
      "SELECT t.id FROM tasks t JOIN tasks c ON c.job_id = t.job_id AND c.kind = 'neighbor' AND "
      "c.heading_index = 0 AND c.grid_index = t.grid_index AND c.perturbation = 'heading_chain' "
      "WHERE t.job_id = ? AND t.state = 'QUEUED' AND t.kind = 'neighbor' AND t.perturbation <> "
      "'heading_chain' AND c.lease_owner = ? ORDER BY t.id LIMIT ?",
      [&](Statement& st) { st.Bind(4, job_id).Bind(5, worker_id).Bind(6, share); });
}

// The tasks whose ids `chosen_sql` selects (its parameters from ?4 on, bound
// by `bind_chosen`), leased to `worker_id` and read in one statement: their
// rows as leased, in no particular order (RETURNING).
absl::StatusOr<std::vector<TaskRecord>> Store::LeaseChosenTasksLocked(
    std::string_view worker_id, int64_t now_ms, int64_t lease_ms, const char* chosen_sql,
    const std::function<void(Statement&)>& bind_chosen) {
  GTGEN_ASSIGN_OR_RETURN(
      Statement st,
      db_->Prepare(absl::StrCat(
          "UPDATE tasks SET state = 'LEASED', attempts = attempts + 1, lease_owner = ?, "
          "lease_deadline_unix_ms = ?, updated_unix_ms = ? WHERE id IN (",
          chosen_sql, ") RETURNING ", kTaskColumns)));
  st.Bind(1, worker_id).Bind(2, now_ms + lease_ms).Bind(3, now_ms);
  bind_chosen(st);
  std::vector<TaskRecord> tasks;
  while (true) {
    GTGEN_ASSIGN_OR_RETURN(bool row, st.Step());
    if (!row) break;
    tasks.push_back(ReadTask(st));
  }
  return tasks;
}

void Store::AfterLeaseCommittedLocked(std::string_view worker_id, int64_t now_ms,
                                      const std::vector<TaskRecord>& tasks, bool known_worker) {
  if (!tasks.empty() && known_worker) SetLastSeenLocked(worker_id, now_ms);
}

absl::StatusOr<int64_t> Store::QueuedNeighborsLocked(int64_t job_id) {
  auto it = queued_neighbors_.find(job_id);
  if (it != queued_neighbors_.end()) return it->second;
  GTGEN_ASSIGN_OR_RETURN(Statement st,
                         db_->Prepare("SELECT COUNT(*) FROM tasks WHERE job_id = ? AND "
                                      "state = 'QUEUED' AND kind = 'neighbor'"));
  st.Bind(1, job_id);
  GTGEN_ASSIGN_OR_RETURN(bool row, st.Step());
  const int64_t queued = row ? st.ColumnInt(0) : 0;
  queued_neighbors_[job_id] = queued;
  return queued;
}

absl::Status Store::LoadLastSeenLocked() {
  if (last_seen_loaded_) return absl::OkStatus();
  GTGEN_ASSIGN_OR_RETURN(Statement st, db_->Prepare("SELECT id, last_seen_unix_ms FROM workers"));
  last_seen_.clear();
  seen_at_.clear();
  while (true) {
    GTGEN_ASSIGN_OR_RETURN(bool row, st.Step());
    if (!row) break;
    const int64_t ms = st.ColumnInt(1);
    last_seen_[st.ColumnText(0)] = ms;
    ++seen_at_[ms];
  }
  last_seen_loaded_ = true;
  return absl::OkStatus();
}

void Store::SetLastSeenLocked(std::string_view worker_id, int64_t ms) {
  if (!last_seen_loaded_) return;  // read from the table when first needed
  auto it = last_seen_.find(worker_id);
  if (it == last_seen_.end()) {
    it = last_seen_.emplace(std::string(worker_id), ms).first;
  } else {
    auto at = seen_at_.find(it->second);
    if (at != seen_at_.end() && --at->second == 0) seen_at_.erase(at);
    it->second = ms;
  }
  ++seen_at_[ms];
}

int64_t Store::CountSeenSinceLocked(int64_t since_ms, std::string_view except) const {
  int64_t n = 0;
  for (auto it = seen_at_.lower_bound(since_ms); it != seen_at_.end(); ++it) n += it->second;
  auto self = last_seen_.find(except);
  if (self != last_seen_.end() && self->second >= since_ms) --n;
  return n;
}

absl::StatusOr<std::vector<int64_t>> Store::RenewLeases(std::string_view worker_id,
                                                        const std::vector<int64_t>& task_ids,
                                                        int64_t now_ms, int64_t lease_ms) {
  std::lock_guard<std::mutex> lock(mu_);
  Transaction txn(db_.get());
  GTGEN_RETURN_IF_ERROR(txn.status());
  std::vector<int64_t> lost;
  bool known_worker = false;
  for (int64_t id : task_ids) {
    GTGEN_ASSIGN_OR_RETURN(Statement st,
                           db_->Prepare("UPDATE tasks SET lease_deadline_unix_ms = ?, "
                                        "updated_unix_ms = ? WHERE id = ? AND state = 'LEASED' "
                                        "AND lease_owner = ?"));
    st.Bind(1, now_ms + lease_ms).Bind(2, now_ms).Bind(3, id).Bind(4, worker_id);
    GTGEN_RETURN_IF_ERROR(st.Run());
    if (db_->Changes() == 0) lost.push_back(id);
  }
  {
    GTGEN_ASSIGN_OR_RETURN(Statement st,
                           db_->Prepare("UPDATE workers SET last_seen_unix_ms = ? WHERE id = ?"));
    st.Bind(1, now_ms).Bind(2, worker_id);
    GTGEN_RETURN_IF_ERROR(st.Run());
    known_worker = db_->Changes() > 0;
  }
  GTGEN_RETURN_IF_ERROR(txn.Commit());
  if (known_worker) SetLastSeenLocked(worker_id, now_ms);
  return lost;
}

absl::StatusOr<TaskRecord> Store::GetTaskLocked(int64_t task_id) {
  GTGEN_ASSIGN_OR_RETURN(Statement st,
                         db_->Prepare(absl::StrCat("SELECT ", kTaskColumns, " FROM tasks WHERE id = ?")));
  st.Bind(1, task_id);
  GTGEN_ASSIGN_OR_RETURN(bool row, st.Step());
  if (!row) return absl::NotFoundError(absl::StrCat("task ", task_id, " not found"));
  return ReadTask(st);
}

absl::StatusOr<TaskRecord> Store::GetTask(int64_t task_id) {
  std::lock_guard<std::mutex> lock(mu_);
  return GetTaskLocked(task_id);
}

absl::StatusOr<CompleteResult> Store::CompleteTask(std::string_view worker_id, int64_t task_id,
                                                   const SolutionRecord& solution,
                                                   const CompletionEffects& effects,
                                                   int64_t now_ms, int attempt) {
  std::lock_guard<std::mutex> lock(mu_);
  Transaction txn(db_.get());
  GTGEN_RETURN_IF_ERROR(txn.status());
  bool wrote = false;
  GTGEN_ASSIGN_OR_RETURN(CompleteResult result,
                         CompleteTaskLocked(worker_id, task_id, solution, effects, now_ms,
                                            attempt, &wrote));
  if (!wrote) return result;  // a duplicate: rolls back, nothing changed
  GTGEN_RETURN_IF_ERROR(txn.Commit());
  return result;
}

absl::StatusOr<std::vector<absl::StatusOr<CompleteResult>>> Store::CompleteTasks(
    std::string_view worker_id, std::vector<TaskCompletion> completions, int64_t now_ms,
    LeaseAfterBatch* lease) {
  PendingBatch batch;
  batch.worker_id = worker_id;
  batch.completions = &completions;
  batch.now_ms = now_ms;
  batch.lease = lease;
  if (lease != nullptr) {
    lease->tasks.clear();
    lease->status = absl::OkStatus();
  }
  std::unique_lock<std::mutex> lock(group_mu_);
  group_queue_.push_back(&batch);
  while (!batch.done) {
    if (group_committing_) {
      group_cv_.wait(lock);
      continue;
    }
    // Commit every batch queued now, this one included, in one transaction.
    group_committing_ = true;
    std::vector<PendingBatch*> group;
    group.swap(group_queue_);
    lock.unlock();
    CommitGroup(group);
    lock.lock();
    group_committing_ = false;
    ++group_stats_.groups;
    group_stats_.batches += static_cast<int64_t>(group.size());
    for (PendingBatch* b : group) b->done = true;
    group_cv_.notify_all();
  }
  return std::move(batch.outcome);
}

Store::GroupCommitStats Store::group_commit_stats() {
  std::lock_guard<std::mutex> lock(group_mu_);
  return group_stats_;
}

void Store::CommitGroup(const std::vector<PendingBatch*>& group) {
  std::lock_guard<std::mutex> lock(mu_);
  Transaction txn(db_.get());
  if (!txn.status().ok()) {
    for (PendingBatch* b : group) b->outcome = txn.status();
    return;
  }
  std::map<int64_t, JobState> job_states;  // read once per group (completions keep them)
  std::set<int64_t> jobs;                   // of the completions stored
  // Per batch: whether its lease found the worker's row (its last-seen
  // time is then kept in memory once committed).
  std::vector<char> known_workers(group.size(), 0);
  bool leased = false;
  // None of the group is stored: the transaction failed, or is in an
  // unknown state (the leases' jobs are counted again).
  auto fail_all = [this, &group](const absl::Status& s) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_) {
    for (PendingBatch* g : group) {
      g->outcome = s;
      if (g->lease == nullptr) continue;
      if (!g->lease->tasks.empty()) queued_neighbors_.erase(g->lease->tasks.front().job_id);
      g->lease->tasks.clear();
    }
  };
  for (size_t i = 0; i < group.size(); ++i) {
    PendingBatch* b = group[i];
    absl::Status sp = db_->Exec("SAVEPOINT batch");
    if (sp.ok()) {
      b->outcome = CompleteBatchLocked(b, &job_states);
      // A batch that failed leaves nothing of it, and the group goes on.
      if (!b->outcome.ok()) sp = db_->Exec("ROLLBACK TO batch");
      if (sp.ok()) sp = db_->Exec("RELEASE batch");
    }
    if (sp.ok() && b->outcome.ok() && b->lease != nullptr) {
      // The worker's next tasks, in this transaction too; a failed lease
      // rolls back alone (the worker then asks with LeaseTask).
      sp = db_->Exec("SAVEPOINT lease");
      if (sp.ok()) {
        bool known = false;
        absl::StatusOr<std::vector<TaskRecord>> tasks = LeaseTasksLocked(
            b->worker_id, b->now_ms, b->lease->lease_ms, b->lease->max_tasks, &known);
        if (tasks.ok()) {
          b->lease->tasks = *std::move(tasks);
          known_workers[i] = known ? 1 : 0;
          leased |= !b->lease->tasks.empty();
        } else {
          b->lease->status = tasks.status();
          sp = db_->Exec("ROLLBACK TO lease");
        }
        if (sp.ok()) sp = db_->Exec("RELEASE lease");
      }
    }
    if (!sp.ok()) {
      fail_all(sp);
      return;
    }
    if (b->outcome.ok()) jobs.insert(b->jobs_written.begin(), b->jobs_written.end());
  }
  // Per job, once per group: its row's time (the row holds the grid
  // document, tens of KB rewritten on every update) and whether any task of
  // it is not DONE (an index probe per state, tasks_by_state).
  std::set<int64_t> ready;
  for (int64_t job_id : jobs) {
    absl::Status s = [&]() -> absl::Status {
      GTGEN_ASSIGN_OR_RETURN(Statement st,
                             db_->Prepare("UPDATE jobs SET updated_unix_ms = ? WHERE id = ?"));
      st.Bind(1, group.back()->now_ms).Bind(2, job_id);
      GTGEN_RETURN_IF_ERROR(st.Run());
      GTGEN_ASSIGN_OR_RETURN(
          Statement open,
          db_->Prepare("SELECT EXISTS (SELECT 1 FROM tasks WHERE job_id = ? AND state IN "
                       "('QUEUED', 'LEASED', 'FAILED', 'CANCELLED'))"));
      open.Bind(1, job_id);
      GTGEN_ASSIGN_OR_RETURN(bool row, open.Step());
      if (row && open.ColumnInt(0) == 0) ready.insert(job_id);
      return absl::OkStatus();
    }();
    if (!s.ok()) {
      fail_all(s);
      return;
    }
  }
  if (!jobs.empty() || leased) {
    if (absl::Status s = txn.Commit(); !s.ok()) {
      // Not committed: no caller may take its results (or leases) as stored.
      fail_all(s);
      return;
    }
  }
  for (size_t i = 0; i < group.size(); ++i) {
    if (group[i]->lease != nullptr) {
      AfterLeaseCommittedLocked(group[i]->worker_id, group[i]->now_ms, group[i]->lease->tasks,
                                known_workers[i] != 0);
    }
  }
  for (PendingBatch* b : group) {
    if (!b->outcome.ok()) continue;
    for (absl::StatusOr<CompleteResult>& r : *b->outcome) {
      if (r.ok() && r->outcome == CompleteOutcome::kAccepted && ready.count(r->job_id)) {
        r->job_ready_to_reduce = true;
      }
    }
  }
}

absl::StatusOr<std::vector<absl::StatusOr<CompleteResult>>> Store::CompleteBatchLocked(
    PendingBatch* batch, std::map<int64_t, JobState>* job_states) {
  std::vector<absl::StatusOr<CompleteResult>> outcomes;
  outcomes.reserve(batch->completions->size());
  const CompletionEffects none;
  for (TaskCompletion& c : *batch->completions) {
    bool wrote = false;
    absl::StatusOr<CompleteResult> r = [&]() -> absl::StatusOr<CompleteResult> {
      GTGEN_ASSIGN_OR_RETURN(TaskRecord task, GetTaskLocked(c.task_id));
      CompleteResult duplicate;
      duplicate.job_id = task.job_id;
      duplicate.outcome = CompleteOutcome::kDuplicate;
      if (task.state == TaskState::kDone) return duplicate;
      if (c.check) GTGEN_RETURN_IF_ERROR(c.check(task, &c.solution));
      auto state = job_states->find(task.job_id);
      if (state == job_states->end()) {
        GTGEN_ASSIGN_OR_RETURN(JobState s, JobStateLocked(task.job_id));
        state = job_states->emplace(task.job_id, s).first;
      }
      return CompleteReadTaskLocked(batch->worker_id, task, state->second, c.solution, none,
                                    batch->now_ms, c.attempt, &wrote, /*touch_job=*/false);
    }();
    if (wrote && r.ok()) batch->jobs_written.insert(r->job_id);
    // The checks fail before anything is written; any other error is the
    // store's, and the whole batch rolls back.
    if (!r.ok() && (wrote || (r.status().code() != absl::StatusCode::kNotFound &&
                              r.status().code() != absl::StatusCode::kFailedPrecondition &&
                              r.status().code() != absl::StatusCode::kInvalidArgument))) {
      return r.status();
    }
    outcomes.push_back(std::move(r));
  }
  return outcomes;
}

absl::StatusOr<CompleteResult> Store::CompleteTaskLocked(std::string_view worker_id,
                                                         int64_t task_id,
                                                         const SolutionRecord& solution,
                                                         const CompletionEffects& effects,
                                                         int64_t now_ms, int attempt,
                                                         bool* wrote, bool touch_job) {
  *wrote = false;
  GTGEN_ASSIGN_OR_RETURN(TaskRecord task, GetTaskLocked(task_id));
  if (task.state == TaskState::kDone) {
    CompleteResult result;
    result.job_id = task.job_id;
    result.outcome = CompleteOutcome::kDuplicate;
    return result;
  }
  GTGEN_ASSIGN_OR_RETURN(JobState job_state, JobStateLocked(task.job_id));
  GTGEN_ASSIGN_OR_RETURN(CompleteResult result,
                         CompleteReadTaskLocked(worker_id, task, job_state, solution, effects,
                                                now_ms, attempt, wrote, touch_job));
  {
    // Whether any task of the job is not DONE: an index probe per state
    // (tasks_by_state), not a count of the job's tasks (that made each
    // completion O(tasks of the job)).
    GTGEN_ASSIGN_OR_RETURN(
        Statement st,
        db_->Prepare("SELECT EXISTS (SELECT 1 FROM tasks WHERE job_id = ? AND state IN "
                     "('QUEUED', 'LEASED', 'FAILED', 'CANCELLED'))"));
    st.Bind(1, task.job_id);
    GTGEN_ASSIGN_OR_RETURN(bool row, st.Step());
    result.job_ready_to_reduce = row && st.ColumnInt(0) == 0;
  }
  return result;
}

absl::StatusOr<CompleteResult> Store::CompleteReadTaskLocked(
    std::string_view worker_id, const TaskRecord& task, JobState job_state,
    const SolutionRecord& solution, const CompletionEffects& effects, int64_t now_ms, int attempt,
    bool* wrote, bool touch_job) {
  const int64_t task_id = task.id;
  CompleteResult result;
  result.job_id = task.job_id;
  if (job_state != JobState::kRunning) {
    return absl::FailedPreconditionError(absl::StrCat("job ", task.job_id, " is ",
                                                      JobStateName(job_state), ": result of ",
                                                      DescribeTask(task), " discarded"));
  }
  if (task.state != TaskState::kLeased || task.lease_owner != worker_id) {
    return absl::FailedPreconditionError(absl::StrCat(
        DescribeTask(task), " is not leased to ", std::string(worker_id), " (state ", TaskStateName(task.state),
        task.lease_owner.empty() ? "" : ", leased to " + task.lease_owner, "): lease lost"));
  }
  if (attempt > 0 && attempt != task.attempts) {
    return absl::FailedPreconditionError(absl::StrCat(DescribeTask(task), ": result of attempt ",
                                                      attempt, " is stale (current attempt ",
                                                      task.attempts, ")"));
  }
  *wrote = true;
  {
    GTGEN_ASSIGN_OR_RETURN(Statement st,
                           db_->Prepare("UPDATE tasks SET state = 'DONE', lease_deadline_unix_ms = 0, "
                                        "updated_unix_ms = ? WHERE id = ?"));
    st.Bind(1, now_ms).Bind(2, task_id);
    GTGEN_RETURN_IF_ERROR(st.Run());
  }
  {
    // The result document (a converged neighbor result's without its solution,
    // Coordinator::StoredDocument); its nodes are not stored twice.
    GTGEN_ASSIGN_OR_RETURN(
        Statement st,
        db_->Prepare("INSERT INTO solutions (task_id, job_id, worker_id, converged, termination, "
                     "iterations, residual_norm, wall_s, result_json, created_unix_ms) "
                     "VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?)"));
    st.Bind(1, task_id)
        .Bind(2, task.job_id)
        .Bind(3, worker_id)
        .Bind(4, solution.converged ? 1 : 0)
        .Bind(5, solution.termination)
        .Bind(6, solution.iterations)
        .Bind(7, solution.residual_norm)
        .Bind(8, solution.wall_s)
        .BindUnowned(9, solution.result_json)  // 1-8 KB: not copied (outlives st)
        .Bind(10, now_ms);
    GTGEN_RETURN_IF_ERROR(st.Run());
  }
  if (!solution.reduction_record.empty()) {
    GTGEN_ASSIGN_OR_RETURN(
        Statement st,
        db_->Prepare("INSERT INTO reduction_records (task_id, record) VALUES (?, ?)"));
    st.Bind(1, task_id).BindBlob(2, solution.reduction_record);
    GTGEN_RETURN_IF_ERROR(st.Run());
  }
  if (!effects.new_tasks.empty()) queued_neighbors_.erase(task.job_id);  // counted again
  for (const NewTask& t : effects.new_tasks) {
    GTGEN_RETURN_IF_ERROR(InsertTask(db_.get(), task.job_id, t, now_ms));
  }
  if (touch_job || !effects.new_tasks.empty() || !effects.grid_json.empty()) {
    GTGEN_ASSIGN_OR_RETURN(
        Statement st,
        db_->Prepare("UPDATE jobs SET updated_unix_ms = ?, grid_json = CASE WHEN ? = '' THEN "
                     "grid_json ELSE ? END, tasks_planned = CASE WHEN ? THEN (SELECT COUNT(*) "
                     "FROM tasks WHERE job_id = ?) ELSE tasks_planned END WHERE id = ?"));
    st.Bind(1, now_ms)
        .Bind(2, effects.grid_json)
        .Bind(3, effects.grid_json)
        .Bind(4, effects.new_tasks.empty() ? 0 : 1)
        .Bind(5, task.job_id)
        .Bind(6, task.job_id);
    GTGEN_RETURN_IF_ERROR(st.Run());
  }
  return result;
}

absl::StatusOr<bool> Store::FailTask(std::string_view worker_id, int64_t task_id,
                                     std::string_view message, bool permanent, int max_attempts,
                                     int64_t now_ms, int attempt, bool released) {
  std::lock_guard<std::mutex> lock(mu_);
  Transaction txn(db_.get());
  GTGEN_RETURN_IF_ERROR(txn.status());
  GTGEN_ASSIGN_OR_RETURN(TaskRecord task, GetTaskLocked(task_id));
  queued_neighbors_.erase(task.job_id);  // the task may go back to the queue
  GTGEN_ASSIGN_OR_RETURN(JobState job_state, JobStateLocked(task.job_id));
  if (job_state != JobState::kRunning) {
    return absl::FailedPreconditionError(absl::StrCat("job ", task.job_id, " is ",
                                                      JobStateName(job_state), ": failure of ",
                                                      DescribeTask(task), " ignored"));
  }
  if (task.state != TaskState::kLeased || task.lease_owner != worker_id) {
    return absl::FailedPreconditionError(absl::StrCat(DescribeTask(task), " is not leased to ",
                                                      std::string(worker_id), " (state ",
                                                      TaskStateName(task.state), "): lease lost"));
  }
  if (attempt > 0 && attempt != task.attempts) {
    return absl::FailedPreconditionError(absl::StrCat(DescribeTask(task), ": failure of attempt ",
                                                      attempt, " is stale (current attempt ",
                                                      task.attempts, ")"));
  }
  if (released) {
    GTGEN_ASSIGN_OR_RETURN(Statement st,
                           db_->Prepare("UPDATE tasks SET state = 'QUEUED', lease_owner = '', "
                                        "lease_deadline_unix_ms = 0, attempts = MAX(0, attempts - 1), "
                                        "error = ?, updated_unix_ms = ? WHERE id = ?"));
    st.Bind(1, message).Bind(2, now_ms).Bind(3, task_id);
    GTGEN_RETURN_IF_ERROR(st.Run());
    GTGEN_RETURN_IF_ERROR(txn.Commit());
    return true;
  }
  const bool requeue = !permanent && task.attempts < max_attempts;
  {
    GTGEN_ASSIGN_OR_RETURN(Statement st,
                           db_->Prepare("UPDATE tasks SET state = ?, lease_owner = '', "
                                        "lease_deadline_unix_ms = 0, error = ?, updated_unix_ms = ? "
                                        "WHERE id = ?"));
    st.Bind(1, requeue ? "QUEUED" : "FAILED").Bind(2, message).Bind(3, now_ms).Bind(4, task_id);
    GTGEN_RETURN_IF_ERROR(st.Run());
  }
  if (!requeue) {
    GTGEN_RETURN_IF_ERROR(FailJobLocked(
        task.job_id,
        absl::StrCat(DescribeTask(task), " failed on ", std::string(worker_id), " (attempt ", task.attempts,
                     " of ", max_attempts, permanent ? ", permanent" : "", "): ", std::string(message)),
        now_ms));
  }
  GTGEN_RETURN_IF_ERROR(txn.Commit());
  return requeue;
}

absl::StatusOr<int64_t> Store::CountLeasedTasks() {
  std::lock_guard<std::mutex> lock(mu_);
  GTGEN_ASSIGN_OR_RETURN(Statement st,
                         db_->Prepare("SELECT COUNT(*) FROM tasks WHERE state = 'LEASED'"));
  GTGEN_ASSIGN_OR_RETURN(bool row, st.Step());
  return row ? st.ColumnInt(0) : 0;
}

absl::StatusOr<int64_t> Store::ExtendLeases(int64_t deadline_ms) {
  std::lock_guard<std::mutex> lock(mu_);
  GTGEN_ASSIGN_OR_RETURN(Statement st,
                         db_->Prepare("UPDATE tasks SET lease_deadline_unix_ms = ? "
                                      "WHERE state = 'LEASED' AND lease_deadline_unix_ms < ?"));
  st.Bind(1, deadline_ms).Bind(2, deadline_ms);
  GTGEN_RETURN_IF_ERROR(st.Run());
  return static_cast<int64_t>(db_->Changes());
}

absl::StatusOr<std::vector<ExpiredLease>> Store::ExpireLeases(int64_t now_ms, int max_attempts) {
  std::lock_guard<std::mutex> lock(mu_);
  Transaction txn(db_.get());
  GTGEN_RETURN_IF_ERROR(txn.status());
  std::vector<TaskRecord> expired;
  {
    GTGEN_ASSIGN_OR_RETURN(Statement st,
                           db_->Prepare(absl::StrCat("SELECT ", kTaskColumns,
                                                     " FROM tasks WHERE state = 'LEASED' AND "
                                                     "lease_deadline_unix_ms < ? ORDER BY id")));
    st.Bind(1, now_ms);
    while (true) {
      GTGEN_ASSIGN_OR_RETURN(bool row, st.Step());
      if (!row) break;
      expired.push_back(ReadTask(st));
    }
  }
  std::vector<ExpiredLease> out;
  for (const TaskRecord& task : expired) {
    queued_neighbors_.erase(task.job_id);  // counted again
    const bool requeue = task.attempts < max_attempts;
    const std::string message =
        absl::StrCat("lease of ", task.lease_owner, " expired (attempt ", task.attempts, " of ",
                     max_attempts, ")");
    GTGEN_ASSIGN_OR_RETURN(Statement st,
                           db_->Prepare("UPDATE tasks SET state = ?, lease_owner = '', "
                                        "lease_deadline_unix_ms = 0, error = ?, updated_unix_ms = ? "
                                        "WHERE id = ?"));
    st.Bind(1, requeue ? "QUEUED" : "FAILED").Bind(2, message).Bind(3, now_ms).Bind(4, task.id);
    GTGEN_RETURN_IF_ERROR(st.Run());
    if (!requeue) {
      GTGEN_RETURN_IF_ERROR(
          FailJobLocked(task.job_id, absl::StrCat(DescribeTask(task), ": ", message), now_ms));
    }
    out.push_back({task.id, task.job_id, task.lease_owner, requeue});
  }
  GTGEN_RETURN_IF_ERROR(txn.Commit());
  return out;
}

absl::StatusOr<std::vector<int64_t>> Store::JobsAwaitingReduce() {
  std::lock_guard<std::mutex> lock(mu_);
  GTGEN_ASSIGN_OR_RETURN(
      Statement st,
      db_->Prepare("SELECT j.id FROM jobs j WHERE j.state = 'RUNNING' AND NOT EXISTS "
                   "(SELECT 1 FROM tasks t WHERE t.state IN ('QUEUED', 'LEASED', 'FAILED', "
                   "'CANCELLED') AND t.job_id = j.id) AND "
                   "EXISTS (SELECT 1 FROM tasks t WHERE t.job_id = j.id) AND NOT EXISTS "
                   "(SELECT 1 FROM spline_tables s WHERE s.job_id = j.id) ORDER BY j.id"));
  std::vector<int64_t> ids;
  while (true) {
    GTGEN_ASSIGN_OR_RETURN(bool row, st.Step());
    if (!row) break;
    ids.push_back(st.ColumnInt(0));
  }
  return ids;
}

absl::StatusOr<JobInputs> Store::LoadJobContext(int64_t job_id) {
  std::lock_guard<std::mutex> lock(mu_);
  JobInputs in;
  in.job_id = job_id;
  {
    GTGEN_ASSIGN_OR_RETURN(Statement st,
                           db_->Prepare("SELECT a.name, a.document_json, a.files_json, "
                                        "j.options_json FROM jobs j JOIN aircraft a ON "
                                        "a.id = j.aircraft_id WHERE j.id = ?"));
    st.Bind(1, job_id);
    GTGEN_ASSIGN_OR_RETURN(bool row, st.Step());
    if (!row) return absl::NotFoundError(absl::StrCat("job ", job_id, " not found"));
    in.aircraft.name = st.ColumnText(0);
    in.aircraft.document_json = st.ColumnText(1);
    const nlohmann::json files = nlohmann::json::parse(st.ColumnText(2), nullptr, false);
    if (!files.is_object()) {
      return absl::DataLossError(absl::StrCat("job ", job_id, ": aircraft files_json is not an object"));
    }
    for (const auto& [name, text] : files.items()) in.aircraft.files[name] = text.get<std::string>();
    in.options_json = st.ColumnText(3);
  }
  {
    GTGEN_ASSIGN_OR_RETURN(
        Statement st,
        db_->Prepare("SELECT t.heading_index, s.result_json FROM tasks t JOIN solutions s ON "
                     "s.task_id = t.id WHERE t.job_id = ? AND t.kind = 'nominal' "
                     "ORDER BY t.heading_index"));
    st.Bind(1, job_id);
    while (true) {
      GTGEN_ASSIGN_OR_RETURN(bool row, st.Step());
      if (!row) break;
      const size_t h = static_cast<size_t>(st.ColumnInt(0));
      if (in.nominal_result_json.size() <= h) in.nominal_result_json.resize(h + 1);
      in.nominal_result_json[h] = st.ColumnText(1);
    }
  }
  return in;
}

absl::StatusOr<std::optional<StoredNominal>> Store::StoredNominalLike(
    int64_t job_id, int limit, const std::function<bool(const std::string&)>& fits) {
  std::lock_guard<std::mutex> lock(mu_);
  GTGEN_ASSIGN_OR_RETURN(Statement job, db_->Prepare("SELECT aircraft_id FROM jobs WHERE id = ?"));
  job.Bind(1, job_id);
  GTGEN_ASSIGN_OR_RETURN(bool found, job.Step());
  if (!found) return absl::NotFoundError(absl::StrCat("job ", job_id, " not found"));
  const int64_t aircraft_id = job.ColumnInt(0);
  // The candidates' options first; only the chosen one's result (a nominal
  // result is ~1 MB for a 2000-point grid) is read.
  std::optional<StoredNominal> chosen;
  int64_t chosen_task = 0;
  {
    GTGEN_ASSIGN_OR_RETURN(
        Statement st,
        db_->Prepare("SELECT j.id, j.options_json, t.id FROM jobs j JOIN tasks t ON "
                     "t.job_id = j.id JOIN solutions s ON s.task_id = t.id WHERE "
                     "j.aircraft_id = ? AND j.id != ? AND t.kind = 'nominal' AND "
                     "t.heading_index = 0 AND t.state = 'DONE' ORDER BY j.id DESC LIMIT ?"));
    st.Bind(1, aircraft_id);
    st.Bind(2, job_id);
    st.Bind(3, limit > 0 ? limit : 1);
    while (!chosen) {
      GTGEN_ASSIGN_OR_RETURN(bool row, st.Step());
      if (!row) break;
      const std::string options_json = st.ColumnText(1);
      if (!fits(options_json)) continue;
      chosen = StoredNominal{st.ColumnInt(0), options_json, ""};
      chosen_task = st.ColumnInt(2);
    }
  }
  if (!chosen) return chosen;
  GTGEN_ASSIGN_OR_RETURN(Statement st,
                         db_->Prepare("SELECT result_json FROM solutions WHERE task_id = ?"));
  st.Bind(1, chosen_task);
  GTGEN_ASSIGN_OR_RETURN(bool row, st.Step());
  if (!row) return absl::InternalError(absl::StrCat("task ", chosen_task, ": solution vanished"));
  chosen->result_json = st.ColumnText(0);
  return chosen;
}

absl::StatusOr<JobInputs> Store::LoadJobInputs(int64_t job_id) {
  GTGEN_ASSIGN_OR_RETURN(JobInputs in, LoadJobContext(job_id));
  std::lock_guard<std::mutex> lock(mu_);
  GTGEN_ASSIGN_OR_RETURN(
      Statement st,
      db_->Prepare("SELECT t.id, t.job_id, t.kind, t.heading_index, t.grid_index, t.perturbation, "
                   "t.payload_json, t.state, t.attempts, t.lease_owner, t.lease_deadline_unix_ms, "
                   "t.error, CASE WHEN r.record IS NULL OR s.converged = 0 THEN "
                   "COALESCE(s.result_json, '') ELSE '' END, COALESCE(s.converged, 0), r.record "
                   "FROM tasks t LEFT JOIN solutions s ON s.task_id = t.id LEFT JOIN "
                   "reduction_records r ON r.task_id = t.id WHERE t.job_id = ? AND "
                   "t.kind = 'neighbor' ORDER BY t.id"));
  st.Bind(1, job_id);
  while (true) {
    GTGEN_ASSIGN_OR_RETURN(bool row, st.Step());
    if (!row) break;
    in.neighbor_tasks.push_back(ReadTask(st));
    // A result with its reduction record is not read (unless it did not
    // converge: the reduction then reports its attempts' diagnostics).
    in.neighbor_result_json.push_back(st.ColumnText(12));
    in.neighbor_converged.push_back(st.ColumnInt(13) != 0);
    in.neighbor_reduction_record.push_back(st.ColumnBlob(14));
  }
  return in;
}

absl::Status Store::FinishJob(int64_t job_id, std::string_view table_json,
                              const std::vector<GainPointRecord>& points, int64_t now_ms) {
  std::lock_guard<std::mutex> lock(mu_);
  Transaction txn(db_.get());
  GTGEN_RETURN_IF_ERROR(txn.status());
  GTGEN_ASSIGN_OR_RETURN(JobState state, JobStateLocked(job_id));
  if (state != JobState::kRunning) {
    return absl::FailedPreconditionError(
        absl::StrCat("job ", job_id, " is ", JobStateName(state), ": table not stored"));
  }
  {
    GTGEN_ASSIGN_OR_RETURN(Statement st,
                           db_->Prepare("INSERT INTO spline_tables (job_id, table_json, "
                                        "created_unix_ms) VALUES (?, ?, ?)"));
    st.Bind(1, job_id).Bind(2, table_json).Bind(3, now_ms);
    GTGEN_RETURN_IF_ERROR(st.Run());
  }
  std::string placeholders = "?";  // job_id
  for (int c = 0; c < kGainPointColumnCount; ++c) placeholders += ", ?";
  const std::string insert_point = absl::StrCat("INSERT INTO gain_points (job_id, ",
                                                GainPointColumnList(), ") VALUES (", placeholders,
                                                ")");
  for (const GainPointRecord& p : points) {
    GTGEN_ASSIGN_OR_RETURN(Statement st, db_->Prepare(insert_point));
    st.Bind(1, job_id);
    BindGainPoint(p, /*first=*/2, &st);
    GTGEN_RETURN_IF_ERROR(st.Run());
  }
  {
    GTGEN_ASSIGN_OR_RETURN(Statement st,
                           db_->Prepare("UPDATE jobs SET state = 'DONE', reason = '', "
                                        "finished_unix_ms = ?, updated_unix_ms = ? WHERE id = ?"));
    st.Bind(1, now_ms).Bind(2, now_ms).Bind(3, job_id);
    GTGEN_RETURN_IF_ERROR(st.Run());
  }
  queued_neighbors_.erase(job_id);
  return txn.Commit();
}

absl::StatusOr<std::string> Store::GetTable(int64_t job_id) {
  std::lock_guard<std::mutex> lock(mu_);
  GTGEN_ASSIGN_OR_RETURN(Statement st,
                         db_->Prepare("SELECT table_json FROM spline_tables WHERE job_id = ?"));
  st.Bind(1, job_id);
  GTGEN_ASSIGN_OR_RETURN(bool row, st.Step());
  if (!row) return absl::NotFoundError(absl::StrCat("job ", job_id, ": no table stored"));
  return st.ColumnText(0);
}

absl::StatusOr<std::vector<GainPointRecord>> Store::GetGainPoints(int64_t job_id) {
  std::lock_guard<std::mutex> lock(mu_);
  GTGEN_ASSIGN_OR_RETURN(
      Statement st,
      db_->Prepare(absl::StrCat("SELECT ", GainPointColumnList(),
                                " FROM gain_points WHERE job_id = ? "
                                "ORDER BY heading_index, grid_index")));
  st.Bind(1, job_id);
  std::vector<GainPointRecord> points;
  while (true) {
    GTGEN_ASSIGN_OR_RETURN(bool row, st.Step());
    if (!row) break;
    points.push_back(ReadGainPoint(st));
  }
  return points;
}

absl::StatusOr<std::vector<SolutionRow>> Store::GetSolutions(int64_t job_id) {
  std::lock_guard<std::mutex> lock(mu_);
  GTGEN_ASSIGN_OR_RETURN(
      Statement st,
      db_->Prepare("SELECT s.task_id, s.worker_id, s.converged, s.termination, s.iterations, "
                   "s.residual_norm, s.wall_s, s.result_json, r.record FROM solutions s LEFT "
                   "JOIN reduction_records r ON r.task_id = s.task_id WHERE s.job_id = ? "
                   "ORDER BY s.task_id"));
  st.Bind(1, job_id);
  std::vector<SolutionRow> rows;
  while (true) {
    GTGEN_ASSIGN_OR_RETURN(bool row, st.Step());
    if (!row) break;
    SolutionRow r;
    r.task_id = st.ColumnInt(0);
    r.worker_id = st.ColumnText(1);
    r.solution.converged = st.ColumnInt(2) != 0;
    r.solution.termination = st.ColumnText(3);
    r.solution.iterations = static_cast<int>(st.ColumnInt(4));
    r.solution.residual_norm = st.ColumnDouble(5);
    r.solution.wall_s = st.ColumnDouble(6);
    r.solution.result_json = st.ColumnText(7);
    r.solution.reduction_record = st.ColumnBlob(8);
    rows.push_back(std::move(r));
  }
  return rows;
}

}  // namespace gtgen::storage
