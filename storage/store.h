// The coordinator's durable state in one SQLite file (DESIGN.md §7).
//
// Tables (schema in store.cc, versioned by PRAGMA user_version):
//   aircraft      the aircraft document as submitted (aircraft.json + CSV texts)
//   jobs          one row per job: options JSON, state, reason, timestamps,
//                 its nominal problem's key (NominalSharing)
//   tasks         one row per task: kind, grid point, payload JSON, state,
//                 attempts, lease owner and lease deadline
//   workers       registered workers
//   solutions     every completed solve: termination, iterations, residual
//                 norm, wall time, and the full result JSON (with its node
//                 times and nodes: enough to warm-start or audit it later)
//   reduction_records  of a neighbor solve sent with them, the few values
//                 the job's reduction reads (opaque bytes, written by the
//                 coordinator: a serialized v1::ResultSummary), apart from
//                 its result JSON so that the reduction does not read that
//   gain_points   the reduced grid points (gains, agreement digits, exact gains;
//                 a 3-D job's lattice points with their lift-vector fields)
//   spline_tables the gain-table document (core::GainTable::ToJson)
//
// Every method that changes state is one transaction (CompleteTasks: one
// savepoint in a transaction shared with other callers' batches, committed
// before any of them returns), so a process killed at any instant leaves the
// file at a state boundary; a coordinator that opens it again carries on
// (expired leases go back to the queue).
// Job and task state machines:
//   job:  QUEUED -> RUNNING -> DONE | FAILED | CANCELLED (QUEUED -> CANCELLED too)
//   task: QUEUED -> LEASED -> DONE, LEASED -> QUEUED (lease expired / retryable
//         failure, attempts left), LEASED -> FAILED, QUEUED|LEASED -> CANCELLED
// Times are milliseconds since the Unix epoch, passed in by the caller (so
// tests control the clock). Thread-safe: one internal mutex serializes calls.
#ifndef GTGEN_STORAGE_STORE_H_
#define GTGEN_STORAGE_STORE_H_

#include <condition_variable>
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <set>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "absl/base/thread_annotations.h"
#include "absl/status/status.h"
#include "absl/status/statusor.h"

namespace gtgen::storage {

class Database;
class Statement;

// Version of the newest schema this code writes.
inline constexpr int kSchemaVersion = 8;

enum class JobState { kQueued, kRunning, kDone, kFailed, kCancelled };
enum class TaskState { kQueued, kLeased, kDone, kFailed, kCancelled };
enum class TaskKind { kNominal, kNeighbor };

const char* JobStateName(JobState s);   // "QUEUED", ...
const char* TaskStateName(TaskState s); // "QUEUED", "LEASED", ...
const char* TaskKindName(TaskKind k);   // "nominal", "neighbor"
bool IsTerminal(JobState s);

struct AircraftRecord {
  std::string name;
  std::string document_json;                 // aircraft.json text
  std::map<std::string, std::string> files;  // CSV name -> text
};

// A task to create.
struct NewTask {
  TaskKind kind = TaskKind::kNominal;
  int heading_index = 0;       // index into the job's heading-to-go axis
  int grid_index = -1;         // -1 for the nominal
  std::string perturbation;    // "" for the nominal; core::PerturbationName otherwise
  std::string payload_json = "{}";
};

struct WorkerShare {
  std::string worker_id;
  std::string hostname;
  int tasks_done = 0;
};

struct JobRecord {
  int64_t id = 0;
  std::string aircraft_name;
  std::string options_json;
  JobState state = JobState::kQueued;
  std::string reason;
  int tasks_total = 0;    // planned count until the neighbor tasks exist, then created
  int tasks_done = 0;
  int tasks_failed = 0;   // FAILED tasks plus completed solves that did not converge
  int tasks_running = 0;  // LEASED now
  int tasks_queued = 0;
  int64_t created_unix_ms = 0;
  int64_t started_unix_ms = 0;
  int64_t finished_unix_ms = 0;
  int64_t updated_unix_ms = 0;
  // When the last of the job's nominal tasks completed; 0 until all have.
  int64_t nominals_done_unix_ms = 0;
  // Another job whose nominal this job's queued nominal task waits for
  // (NominalSharing); 0: none.
  int64_t waiting_for_nominal_of_job = 0;
  double solve_wall_s = 0.0;  // [s] sum over completed solves
  std::string grid_json;      // {"energy_to_go_ft": [...], "heading_to_go_deg": [...]} or ""
  std::vector<WorkerShare> workers;  // who solved this job's tasks
};

struct TaskRecord {
  int64_t id = 0;
  int64_t job_id = 0;
  TaskKind kind = TaskKind::kNominal;
  int heading_index = 0;
  int grid_index = -1;
  std::string perturbation;
  std::string payload_json;
  TaskState state = TaskState::kQueued;
  int attempts = 0;  // leases granted so far
  std::string lease_owner;
  int64_t lease_deadline_unix_ms = 0;
  std::string error;  // last failure message
};

// What a completed solve leaves in the solutions table.
struct SolutionRecord {
  bool converged = false;
  std::string termination;                  // core::TerminationName
  int iterations = 0;                       // Newton iterations (nominal: summed)
  double residual_norm = 0.0;               // scaled max-norm at the end
  double wall_s = 0.0;                      // [s]
  std::string result_json;                  // the core's result document, as received
  // Not empty: stored in reduction_records, in the same transaction (a
  // neighbor result's reduction fields; the store does not read them).
  std::string reduction_record;
};

// Side effects of a completion decided by the caller (the planner).
struct CompletionEffects {
  std::vector<NewTask> new_tasks;  // e.g. the neighbor tasks after the nominal
  std::string grid_json;           // if not empty: the job's grid axes
};

// Which nominal problem a job solves, and whether its nominal task waits for
// another job's nominal of the same problem while that one is being solved.
// LeaseTask then skips the waiting task (it stays QUEUED) until the other one
// is no longer LEASED: done, so that it can be offered for reuse, or failed,
// cancelled or requeued. Only heading-index-equal nominal tasks of jobs with
// the same aircraft row and key wait for each other. Empty key: never waits.
struct NominalSharing {
  std::string nominal_key;         // core::NominalProblemKey
  bool waits_for_nominal = false;  // the job reuses a stored nominal
};

// One result of a Store::CompleteTasks batch.
struct TaskCompletion {
  int64_t task_id = 0;
  int attempt = 0;  // > 0: must equal the task's current attempt
  SolutionRecord solution;
  // Set: called inside the transaction with the task as stored (not DONE),
  // before its lease is checked, so that the task is read once; a non-OK
  // status refuses this completion (nothing stored, the status is its
  // outcome), and it may complete `solution`. Runs with the store's lock held:
  // it must not call the Store.
  std::function<absl::Status(const TaskRecord& task, SolutionRecord* solution)> check;
};

enum class CompleteOutcome { kAccepted, kDuplicate };

// A lease taken in the transaction of a Store::CompleteTasks batch, after it
// (a worker's results sent with its request for the next tasks).
struct LeaseAfterBatch {
  int64_t lease_ms = 0;  // as LeaseTasks'
  int max_tasks = 1;
  // Set by CompleteTasks: the tasks leased (empty: nothing queued, or
  // `status` says why none was), committed with the batch.
  std::vector<TaskRecord> tasks;
  absl::Status status;
};

struct CompleteResult {
  CompleteOutcome outcome = CompleteOutcome::kAccepted;
  bool job_ready_to_reduce = false;  // every task of the job is DONE now
  int64_t job_id = 0;                // the task's job
};

// The fields a 3-D (heading-to-go lattice) job's gain point has beyond the
// symmetric ones, as in its `gains` entry (core::LatticePointToJson,
// core/gain_lattice.h): the lift vector u = (u_v, u_h) = C_L (cos mu, sin mu)
// and its six gains (central quotients and exact), the bank angle mu and the
// C_L and mu gains derived from them. The frame: mu positive right, psi the
// heading-to-go. NaN where a value does not apply (stored as NULL):
// agreement_digits_psi at heading 0, where every psi gain is zero by symmetry.
struct LatticeGainFields {
  double u_v = 0.0;                           // [1]
  double u_h = 0.0;                           // [1]
  double mu_rad = 0.0;                        // [rad]
  double du_v_dh_per_ft = 0.0;                // [1/ft] central quotient
  double du_v_dgamma_per_rad = 0.0;           // [1/rad]
  double du_v_dpsi_per_rad = 0.0;             // [1/rad]
  double du_h_dh_per_ft = 0.0;                // [1/ft]
  double du_h_dgamma_per_rad = 0.0;           // [1/rad]
  double du_h_dpsi_per_rad = 0.0;             // [1/rad]
  double exact_du_v_dh_per_ft = 0.0;          // [1/ft] implicit-function theorem
  double exact_du_v_dgamma_per_rad = 0.0;     // [1/rad]
  double exact_du_v_dpsi_per_rad = 0.0;       // [1/rad]
  double exact_du_h_dh_per_ft = 0.0;          // [1/ft]
  double exact_du_h_dgamma_per_rad = 0.0;     // [1/rad]
  double exact_du_h_dpsi_per_rad = 0.0;       // [1/rad]
  double dcl_dpsi_per_rad = 0.0;              // [1/rad]
  double dmu_dh_rad_per_ft = 0.0;             // [rad/ft]
  double dmu_dgamma_rad_per_rad = 0.0;        // [rad/rad]
  double dmu_dpsi_rad_per_rad = 0.0;          // [rad/rad]
  double exact_dcl_dpsi_per_rad = 0.0;        // [1/rad]
  double exact_dmu_dh_rad_per_ft = 0.0;       // [rad/ft]
  double exact_dmu_dgamma_rad_per_rad = 0.0;  // [rad/rad]
  double exact_dmu_dpsi_rad_per_rad = 0.0;    // [rad/rad]
  double agreement_digits_psi = 0.0;          // [1] NaN: not applicable
};

struct GainPointRecord {
  int heading_index = 0;
  int grid_index = 0;
  double heading_to_go_deg = 0.0;
  double energy_ft = 0.0;
  double energy_to_go_ft = 0.0;
  double time_s = 0.0;
  double h_ft = 0.0;
  double gamma_rad = 0.0;
  double cl = 0.0;
  double dcl_dh_per_ft = 0.0;
  double dcl_dgamma_per_rad = 0.0;
  double agreement_digits_h = 0.0;      // NaN: not applicable (stored as NULL)
  double agreement_digits_gamma = 0.0;  // NaN: not applicable (stored as NULL)
  double exact_dcl_dh_per_ft = 0.0;
  double exact_dcl_dgamma_per_rad = 0.0;
  // A 3-D job's point (every heading, 0 included); nullopt for a symmetric
  // job (the columns are NULL).
  std::optional<LatticeGainFields> lattice;
};

// The gain_points columns of `p` other than job_id, by column name, in the
// schema's order (the names are those of the point's `gains` entry, grid_index
// for its `index`); nullopt for a NULL (a 3-D column of a symmetric job, or a
// value that does not apply). Thread-safe: pure function.
std::vector<std::pair<std::string, std::optional<double>>> GainPointColumnValues(
    const GainPointRecord& p);

// All a reduction needs, read in one transaction.
struct JobInputs {
  int64_t job_id = 0;
  AircraftRecord aircraft;
  std::string options_json;
  std::vector<std::string> nominal_result_json;   // by heading index
  std::vector<TaskRecord> neighbor_tasks;         // in task-id order
  // Same order. "" where the result has a reduction record and converged:
  // the reduction reads the record, and the document is not read.
  std::vector<std::string> neighbor_result_json;
  std::vector<bool> neighbor_converged;           // same order: as stored with the result
  // Same order: SolutionRecord::reduction_record as stored ("" for none: a
  // result stored without one, before schema 6 or by an older worker).
  std::vector<std::string> neighbor_reduction_record;
};

// A nominal result stored by an earlier job (StoredNominalLike).
struct StoredNominal {
  int64_t job_id = 0;
  std::string options_json;  // that job's
  std::string result_json;   // its heading-0 nominal task's result
};

struct ExpiredLease {
  int64_t task_id = 0;
  int64_t job_id = 0;
  std::string worker_id;
  bool requeued = false;  // false: attempts exhausted, task and job FAILED
};

struct SolutionRow {
  int64_t task_id = 0;
  std::string worker_id;
  SolutionRecord solution;
};

class Store {
 public:
  // Opens (creating if needed) and migrates to kSchemaVersion. WAL mode for
  // files. FAILED_PRECONDITION if the file's schema is newer than this code.
  static absl::StatusOr<std::unique_ptr<Store>> Open(const std::string& path);
  ~Store();

  absl::StatusOr<int> SchemaVersion();

  // Stores the aircraft (deduplicated by content), the job and its first
  // tasks; returns the job id.
  absl::StatusOr<int64_t> CreateJob(const AircraftRecord& aircraft, std::string_view options_json,
                                    int tasks_planned, const std::vector<NewTask>& tasks,
                                    int64_t now_ms, const NominalSharing& sharing = {});
  // NOT_FOUND "job 7 not found".
  absl::StatusOr<JobRecord> GetJob(int64_t job_id);
  // The job's state alone: one row (GetJob also counts the job's tasks and
  // solutions, O(its tasks)). NOT_FOUND "job 7 not found".
  absl::StatusOr<JobState> GetJobState(int64_t job_id);
  // Most recent first.
  absl::StatusOr<std::vector<JobRecord>> ListJobs(int limit);
  // CANCELLED with its open tasks; idempotent for a cancelled job;
  // FAILED_PRECONDITION for DONE or FAILED.
  absl::StatusOr<JobRecord> CancelJob(int64_t job_id, int64_t now_ms);
  // FAILED with `reason` unless already terminal (then a no-op); open tasks
  // are cancelled.
  absl::Status FailJob(int64_t job_id, std::string_view reason, int64_t now_ms);

  // A new worker id ("worker-N"); `secret_sha256` (hex) is what WorkerSecretSha256
  // returns for it.
  absl::StatusOr<std::string> RegisterWorker(std::string_view hostname, int pid, int threads,
                                             int64_t now_ms, std::string_view secret_sha256 = "");
  absl::StatusOr<bool> WorkerExists(std::string_view worker_id);
  // The SHA-256 of the worker's secret as given to RegisterWorker ("" for a
  // worker registered before schema 3); nullopt for an unknown worker.
  absl::StatusOr<std::optional<std::string>> WorkerSecretSha256(std::string_view worker_id);

  // Leases the oldest queued task of the oldest active job to `worker_id` until
  // now_ms + lease_ms; the job becomes RUNNING. nullopt: nothing queued. A
  // nominal task waiting for another job's (NominalSharing) is passed over.
  absl::StatusOr<std::optional<TaskRecord>> LeaseTask(std::string_view worker_id, int64_t now_ms,
                                                      int64_t lease_ms);
  // As LeaseTask, and if the task is a neighbor task, up to max_tasks - 1 more
  // queued neighbor tasks of the same job (lowest ids first), all under the
  // same deadline, in one transaction. A lease takes at most its share of the
  // job's queued neighbor tasks: their count over twice the live workers (seen
  // within lease_ms, `worker_id` included), at least one. Empty: nothing queued.
  absl::StatusOr<std::vector<TaskRecord>> LeaseTasks(std::string_view worker_id, int64_t now_ms,
                                                     int64_t lease_ms, int max_tasks);
  // Extends the leases of `task_ids` held by `worker_id`; returns those it no
  // longer holds.
  absl::StatusOr<std::vector<int64_t>> RenewLeases(std::string_view worker_id,
                                                   const std::vector<int64_t>& task_ids,
                                                   int64_t now_ms, int64_t lease_ms);
  // Marks the task DONE and stores its solution plus `effects`, in one
  // transaction. kDuplicate (nothing changes) if the task is DONE already.
  // NOT_FOUND unknown task; FAILED_PRECONDITION if the job is not RUNNING or
  // the task is not leased to `worker_id` (lease lost).
  // `attempt` > 0 must equal the task's current attempt: a late result of an
  // earlier lease of the same worker is refused as stale (FAILED_PRECONDITION).
  absl::StatusOr<CompleteResult> CompleteTask(std::string_view worker_id, int64_t task_id,
                                              const SolutionRecord& solution,
                                              const CompletionEffects& effects, int64_t now_ms,
                                              int attempt = 0);
  // Several completions without effects (neighbor tasks) at once. Each gets
  // what CompleteTask would return for it alone: kDuplicate, NOT_FOUND,
  // FAILED_PRECONDITION or its check's error leave that one unstored and the
  // others go on; any other error (the store's) rolls the whole batch back and
  // is returned. job_ready_to_reduce: the job has no task left that is not
  // DONE after this batch.
  // Group commit: batches of concurrent callers are written in one
  // transaction, each in its own savepoint (a batch that fails rolls back
  // alone), and every caller returns only after that transaction committed; a
  // failed commit is every caller's error (nothing of theirs is stored). A
  // caller arriving while a group commits waits for it and goes in the next.
  // `lease` set: after the batch (if it was stored: no error of its own),
  // leases as LeaseTasks(worker_id, now_ms, lease->lease_ms, lease->max_tasks)
  // would, in the same transaction (one commit for both); a failed lease
  // rolls back alone and leaves lease->tasks empty, with lease->status.
  absl::StatusOr<std::vector<absl::StatusOr<CompleteResult>>> CompleteTasks(
      std::string_view worker_id, std::vector<TaskCompletion> completions, int64_t now_ms,
      LeaseAfterBatch* lease = nullptr);

  // Transactions CompleteTasks has committed, and the batches in them.
  struct GroupCommitStats {
    int64_t groups = 0;
    int64_t batches = 0;
  };
  GroupCommitStats group_commit_stats();
  // A failure reported by the worker holding the lease. The task goes back to
  // the queue if !permanent and attempts < max_attempts; otherwise the task
  // and its job FAIL (reason names the task and quotes `message`). Returns
  // true if requeued. Errors as CompleteTask.
  // `released`: the worker gives the lease back unsolved (it is stopping):
  // the task is requeued whatever `permanent` and its attempts say, and this
  // lease is taken off its attempts (so attempts counts the leases that were
  // not given back; the next lease gets the same attempt number).
  absl::StatusOr<bool> FailTask(std::string_view worker_id, int64_t task_id,
                                std::string_view message, bool permanent, int max_attempts,
                                int64_t now_ms, int attempt = 0, bool released = false);
  // Tasks LEASED now, over every job (a draining coordinator waits for 0).
  absl::StatusOr<int64_t> CountLeasedTasks();
  // Leases with deadline < now_ms go back to the queue, or FAIL with their job
  // when attempts >= max_attempts. One transaction.
  absl::StatusOr<std::vector<ExpiredLease>> ExpireLeases(int64_t now_ms, int max_attempts);
  // Moves every lease deadline earlier than `deadline_ms` to it (a
  // coordinator outage: the workers could not renew); returns the leases
  // moved. The attempts are unchanged.
  absl::StatusOr<int64_t> ExtendLeases(int64_t deadline_ms);

  // RUNNING jobs whose tasks are all DONE but have no table (after a crash
  // between the last completion and the reduction).
  absl::StatusOr<std::vector<int64_t>> JobsAwaitingReduce();
  absl::StatusOr<JobInputs> LoadJobInputs(int64_t job_id);
  // Context a worker needs for a job's tasks: aircraft, options, nominal
  // results (empty strings until the nominal is done).
  absl::StatusOr<JobInputs> LoadJobContext(int64_t job_id);
  // The nominal result (heading index 0) of the most recent other job with
  // the same aircraft as `job_id` (the same stored aircraft row: aircraft are
  // deduplicated by content) whose options_json `fits` accepts, among the
  // `limit` most recent such jobs; nullopt if none. Only that one's result is
  // read. `fits` runs with the store's lock held: it must not call the Store.
  // NOT_FOUND unknown job.
  absl::StatusOr<std::optional<StoredNominal>> StoredNominalLike(
      int64_t job_id, int limit, const std::function<bool(const std::string& options_json)>& fits);
  // Stores the table and its points; RUNNING -> DONE. FAILED_PRECONDITION if
  // the job is no longer RUNNING (cancelled meanwhile).
  absl::Status FinishJob(int64_t job_id, std::string_view table_json,
                         const std::vector<GainPointRecord>& points, int64_t now_ms);
  // NOT_FOUND if the job is unknown or has no table.
  absl::StatusOr<std::string> GetTable(int64_t job_id);
  absl::StatusOr<std::vector<GainPointRecord>> GetGainPoints(int64_t job_id);
  absl::StatusOr<std::vector<SolutionRow>> GetSolutions(int64_t job_id);
  absl::StatusOr<TaskRecord> GetTask(int64_t task_id);

  // Tests: see Database::SetFaultInjector.
  void SetFaultInjector(std::function<absl::Status(std::string_view sql)> injector);

 private:
  explicit Store(std::unique_ptr<Database> db);
  // Migrates to kSchemaVersion, foreign keys off while migrations run.
  absl::Status Migrate();
  absl::Status MigrateLocked() ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  absl::StatusOr<JobRecord> GetJobLocked(int64_t job_id) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  absl::StatusOr<TaskRecord> GetTaskLocked(int64_t task_id) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  absl::StatusOr<JobState> JobStateLocked(int64_t job_id) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  // CompleteTask's checks and writes inside the caller's transaction; *wrote is
  // false when it returns before writing (a duplicate, or a failed check).
  // `touch_job` false: the job row is not updated (a batch updates it once:
  // the row holds the grid document, tens of KB rewritten on every update).
  absl::StatusOr<CompleteResult> CompleteTaskLocked(std::string_view worker_id, int64_t task_id,
                                                    const SolutionRecord& solution,
                                                    const CompletionEffects& effects,
                                                    int64_t now_ms, int attempt, bool* wrote,
                                                    bool touch_job = true)
      ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  // CompleteTaskLocked of a task read already (not DONE), its job in state
  // `job_state`.
  absl::StatusOr<CompleteResult> CompleteReadTaskLocked(std::string_view worker_id,
                                                        const TaskRecord& task,
                                                        JobState job_state,
                                                        const SolutionRecord& solution,
                                                        const CompletionEffects& effects,
                                                        int64_t now_ms, int attempt, bool* wrote,
                                                        bool touch_job)
      ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  // A CompleteTasks call waiting for its group's commit.
  struct PendingBatch {
    std::string_view worker_id;
    std::vector<TaskCompletion>* completions = nullptr;
    int64_t now_ms = 0;
    LeaseAfterBatch* lease = nullptr;
    bool done = false;  // guarded by group_mu_
    absl::StatusOr<std::vector<absl::StatusOr<CompleteResult>>> outcome;
    std::set<int64_t> jobs_written;  // jobs of the completions stored
  };
  // One batch in the group's transaction (the caller holds the savepoint).
  absl::StatusOr<std::vector<absl::StatusOr<CompleteResult>>> CompleteBatchLocked(
      PendingBatch* batch, std::map<int64_t, JobState>* job_states)
      ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  // Writes `group` in one transaction and sets each batch's outcome.
  void CommitGroup(const std::vector<PendingBatch*>& group);
  absl::Status CancelOpenTasksLocked(int64_t job_id, int64_t now_ms)
      ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  // LeaseTasks inside the caller's transaction (it lowers the job's queued
  // count in memory at once; a caller that rolls the lease back erases that
  // entry). The worker's last-seen time is kept once the caller has
  // committed: AfterLeaseCommittedLocked.
  absl::StatusOr<std::vector<TaskRecord>> LeaseTasksLocked(std::string_view worker_id,
                                                           int64_t now_ms, int64_t lease_ms,
                                                           int max_tasks, bool* known_worker)
      ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  // A 3-D job's lattice tasks whose heading chain this worker solved, leased
  // (up to `share`; empty if none is queued). store.cc says why.
  absl::StatusOr<std::vector<TaskRecord>> LeaseOwnLatticeTasksLocked(std::string_view worker_id,
                                                                     int64_t job_id,
                                                                     int64_t now_ms,
                                                                     int64_t lease_ms,
                                                                     int64_t share)
      ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  // Leases the tasks whose ids `chosen_sql` selects (store.cc).
  absl::StatusOr<std::vector<TaskRecord>> LeaseChosenTasksLocked(
      std::string_view worker_id, int64_t now_ms, int64_t lease_ms, const char* chosen_sql,
      const std::function<void(Statement&)>& bind_chosen) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  void AfterLeaseCommittedLocked(std::string_view worker_id, int64_t now_ms,
                                 const std::vector<TaskRecord>& tasks, bool known_worker)
      ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  // The QUEUED neighbor tasks of the job: queued_neighbors_, or counted (and
  // kept) if it has no entry.
  absl::StatusOr<int64_t> QueuedNeighborsLocked(int64_t job_id) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  // Reads every worker's last_seen_unix_ms into last_seen_ once.
  absl::Status LoadLastSeenLocked() ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  // After a committed update of the worker's last_seen_unix_ms (a no-op
  // until LoadLastSeenLocked ran).
  void SetLastSeenLocked(std::string_view worker_id, int64_t ms) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  // Workers other than `except` last seen at or after since_ms.
  int64_t CountSeenSinceLocked(int64_t since_ms, std::string_view except) const
      ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  absl::Status FailJobLocked(int64_t job_id, std::string_view reason, int64_t now_ms)
      ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);

  // Group commit of CompleteTasks: the queue of waiting batches, and whether
  // a caller is committing a group now (it takes the queue when it starts).
  std::mutex group_mu_;
  std::condition_variable group_cv_;
  std::vector<PendingBatch*> group_queue_ ABSL_GUARDED_BY(group_mu_);
  bool group_committing_ ABSL_GUARDED_BY(group_mu_) = false;
  GroupCommitStats group_stats_ ABSL_GUARDED_BY(group_mu_);

  std::mutex mu_;
  // Set once by the constructor; every use of the connection holds mu_
  // (one SQLite connection, one writer at a time).
  std::unique_ptr<Database> db_ ABSL_PT_GUARDED_BY(mu_);
  // What a lease's share is computed from, kept in memory so that a lease
  // does not count rows (one coordinator per database: only this Store
  // writes the file). By job id: its QUEUED neighbor tasks, counted once and
  // then lowered by each committed lease; anything else that moves a task
  // into or out of QUEUED (new tasks, failures, expiries, cancels) drops the
  // entry, so that it is counted again.
  std::map<int64_t, int64_t> queued_neighbors_ ABSL_GUARDED_BY(mu_);
  // workers.last_seen_unix_ms as committed, read from the table once: by
  // worker id, and the number of workers last seen at each time.
  bool last_seen_loaded_ ABSL_GUARDED_BY(mu_) = false;
  std::map<std::string, int64_t, std::less<>> last_seen_ ABSL_GUARDED_BY(mu_);
  std::map<int64_t, int64_t> seen_at_ ABSL_GUARDED_BY(mu_);
};

}  // namespace gtgen::storage

#endif  // GTGEN_STORAGE_STORE_H_
