// Issue 4, worker death and coordinator death, with real processes: a real
// gtgen-coordinator and real gtgen-worker processes on a free loopback port,
// SQLite in a temp dir, a small F-4 job submitted with the `gtgen` client.
//
//  - WorkerKilledMidSolve: SIGKILL the worker that holds the nominal's lease
//    (found from the tasks table: lease_owner -> workers.pid) while it solves;
//    with --lease-ms 1500 the lease expires, the other worker takes the task,
//    the job ends DONE and `gtgen export --format json` equals core::RunLocal
//    with the same options, gain by gain, to 1e-12 relative.
//  - WorkerKilledDuringFanOutIsReplaced: the same with a worker holding a
//    neighbor lease, and a replacement worker process started after the kill;
//    the orphaned task is done by another worker on its second attempt.
//  - CoordinatorKilledThreeTimes: SIGKILL the coordinator during the nominal,
//    during the neighbor fan-out and as soon as every task is DONE (the
//    reduction runs inside the last CompleteTask), restarting it each time on
//    the same database and port; the workers stay up and reconnect. The job
//    ends DONE with the same table; PRAGMA integrity_check is ok; one solution
//    row per task, no logical task twice, gain_points = grid size; a late
//    duplicate CompleteTask is answered accepted=false and stores nothing.
//
// Every wait is bounded; every process is SIGKILLed and reaped at the end.
#include <fcntl.h>
#include <signal.h>
#include <sqlite3.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>
#include <future>
#include <iostream>
#include <map>
#include <memory>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <grpcpp/grpcpp.h>
#include <gtest/gtest.h>

#include "tests/testing/shell.h"
#include <nlohmann/json.hpp>

#include "core/aircraft.h"
#include "core/gain_table.h"
#include "core/neighbor_solve.h"
#include "core/nominal_solve.h"
#include "core/problem_options.h"
#include "core/result_json.h"
#include "core/run_local.h"
#include "core/table_reduction.h"
#include "proto/gtgen.grpc.pb.h"
#include "tests/faults/faults_testing.h"

namespace gtgen::faults {
namespace {

using Clock = std::chrono::steady_clock;

constexpr int kGridPoints = 5;
constexpr double kRelativeTolerance = 1e-12;

const std::string kBin = GTGEN_BINARY_DIR;
const std::string kCoordinatorBin = kBin + "/server/gtgen-coordinator";
const std::string kWorkerBin = kBin + "/worker/gtgen-worker";
const std::string kGtgenBin = kBin + "/client/gtgen";

std::string ReadAll(const std::string& path) {
  std::ifstream f(path);
  return std::string((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
}

// A child process, SIGKILLed and reaped when destroyed.
class Process {
 public:
  Process(const std::vector<std::string>& argv, const std::string& log) : log_(log) {
    pid_ = fork();
    if (pid_ == 0) {
      const int fd = open(log.c_str(), O_WRONLY | O_CREAT | O_APPEND, 0644);
      if (fd >= 0) {
        dup2(fd, 1);
        dup2(fd, 2);
      }
      const int null = open("/dev/null", O_RDONLY);
      if (null >= 0) dup2(null, 0);
      std::vector<char*> args;
      for (const auto& a : argv) args.push_back(const_cast<char*>(a.c_str()));
      args.push_back(nullptr);
      execv(args[0], args.data());
      _exit(127);
    }
  }
  ~Process() { Kill(); }
  Process(const Process&) = delete;
  Process& operator=(const Process&) = delete;

  pid_t pid() const { return pid_; }
  bool Alive() {
    if (pid_ <= 0) return false;
    int status = 0;
    if (waitpid(pid_, &status, WNOHANG) == pid_) {
      pid_ = -1;
      exit_code_ = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
      return false;
    }
    return true;
  }
  // Its exit status once Alive() has seen it end by itself; -1 otherwise.
  int exit_code() const { return exit_code_; }
  void Kill() {
    if (pid_ <= 0) return;
    kill(pid_, SIGKILL);
    int status = 0;
    waitpid(pid_, &status, 0);
    pid_ = -1;
  }
  const std::string& log() const { return log_; }

 private:
  pid_t pid_ = -1;
  int exit_code_ = -1;
  std::string log_;
};

bool WaitFor(std::chrono::milliseconds timeout, const std::function<bool()>& done,
             std::chrono::milliseconds poll = std::chrono::milliseconds(20)) {
  const auto end = Clock::now() + timeout;
  while (Clock::now() < end) {
    if (done()) return true;
    std::this_thread::sleep_for(poll);
  }
  return done();
}

using ::gtgen::testing::Shell;
using ::gtgen::testing::ShellRun;

// Rows of a query over a fresh read-only connection; each row as strings.
std::vector<std::vector<std::string>> Sql(const std::string& db_path, const std::string& sql) {
  std::vector<std::vector<std::string>> rows;
  sqlite3* db = nullptr;
  if (sqlite3_open_v2(db_path.c_str(), &db, SQLITE_OPEN_READONLY, nullptr) != SQLITE_OK) {
    sqlite3_close(db);
    return rows;
  }
  sqlite3_busy_timeout(db, 5000);
  sqlite3_stmt* stmt = nullptr;
  if (sqlite3_prepare_v2(db, sql.c_str(), -1, &stmt, nullptr) == SQLITE_OK) {
    while (sqlite3_step(stmt) == SQLITE_ROW) {
      std::vector<std::string> row;
      for (int i = 0; i < sqlite3_column_count(stmt); ++i) {
        const unsigned char* text = sqlite3_column_text(stmt, i);
        row.push_back(text ? reinterpret_cast<const char*>(text) : "");
      }
      rows.push_back(std::move(row));
    }
  }
  sqlite3_finalize(stmt);
  sqlite3_close(db);
  return rows;
}

std::string SqlOne(const std::string& db, const std::string& sql) {
  auto rows = Sql(db, sql);
  return rows.empty() || rows[0].empty() ? "" : rows[0][0];
}

class CrashTest : public ::testing::Test {
 protected:
  void SetUp() override {
    ASSERT_TRUE(std::filesystem::exists(kCoordinatorBin)) << kCoordinatorBin;
    ASSERT_TRUE(std::filesystem::exists(kWorkerBin)) << kWorkerBin;
    ASSERT_TRUE(std::filesystem::exists(kGtgenBin)) << kGtgenBin;
    db_ = dir_.Path("gtgen.db");
    // The undisturbed run of the same job, in process, meanwhile.
    reference_ = std::async(std::launch::async, [] {
      auto aircraft = core::Aircraft::Load("f4");
      if (!aircraft.ok()) return absl::StatusOr<core::GainTable>(aircraft.status());
      core::ProblemOptions options;
      options.grid_points = kGridPoints;
      return core::RunLocal(*aircraft, options, 1);
    });
  }

  void TearDown() override {
    for (auto& w : workers_) w->Kill();
    if (coordinator_) coordinator_->Kill();
    if (HasFailure()) {
      std::vector<std::string> logs = {"coordinator.log"};
      for (size_t i = 0; i < worker_count_; ++i) logs.push_back("worker-" + std::to_string(i + 1) + ".log");
      for (const auto& name : logs) {
        std::string text = ReadAll(dir_.Path(name));
        if (text.size() > 4000) text = "..." + text.substr(text.size() - 4000);
        std::cerr << "---- " << name << "\n" << text << "\n";
      }
    }
    if (reference_.valid()) reference_.wait();
  }

  // Starts (or restarts, on the same port) the coordinator; waits for its port file.
  void StartCoordinator(int lease_ms) {
    const std::string port_file = dir_.Path("port");
    std::filesystem::remove(port_file);
    const std::string listen = "127.0.0.1:" + std::to_string(port_);
    coordinator_ = std::make_unique<Process>(
        std::vector<std::string>{kCoordinatorBin, "--db", db_, "--listen", listen, "--port-file",
                                 port_file, "--lease-ms", std::to_string(lease_ms)},
        dir_.Path("coordinator.log"));
    ASSERT_TRUE(WaitFor(std::chrono::seconds(20), [&] {
      return std::filesystem::exists(port_file) || !coordinator_->Alive();
    }));
    ASSERT_TRUE(coordinator_->Alive()) << ReadAll(dir_.Path("coordinator.log"));
    std::ifstream(port_file) >> port_;
    ASSERT_GT(port_, 0);
    address_ = "127.0.0.1:" + std::to_string(port_);
  }

  void StartWorker() {
    ++worker_count_;
    const std::string log = dir_.Path("worker-" + std::to_string(worker_count_) + ".log");
    workers_.push_back(std::make_unique<Process>(
        std::vector<std::string>{kWorkerBin, "--coordinator", address_, "--threads", "1"}, log));
    Process* w = workers_.back().get();
    ASSERT_TRUE(WaitFor(std::chrono::seconds(20), [&] {
      return ReadAll(log).find("registered as") != std::string::npos || !w->Alive();
    })) << ReadAll(log);
    ASSERT_TRUE(w->Alive()) << ReadAll(log);
  }

  ShellRun Gtgen(const std::string& args) {
    return Shell("GTGEN_COORDINATOR=" + address_ + " '" + kGtgenBin + "' " + args + " 2>&1");
  }

  std::string Submit() {
    const ShellRun r = Gtgen("submit --aircraft f4 --grid " + std::to_string(kGridPoints) + " --json");
    EXPECT_EQ(r.exit_code, 0) << r.out;
    try {
      return nlohmann::json::parse(r.out).at("job_id").get<std::string>();
    } catch (const std::exception& e) {
      ADD_FAILURE() << "submit: " << e.what() << ": " << r.out;
      return "";
    }
  }

  std::string JobState(const std::string& job) {
    return SqlOne(db_, "SELECT state FROM jobs WHERE id = " + job);
  }
  int TasksIn(const std::string& job, const std::string& where) {
    const std::string n = SqlOne(db_, "SELECT count(*) FROM tasks WHERE job_id = " + job + where);
    return n.empty() ? -1 : std::stoi(n);
  }

  // Waits (bounded) for the job to end; returns its state.
  std::string WaitForEnd(const std::string& job, std::chrono::seconds timeout) {
    std::string state;
    WaitFor(timeout, [&] {
      state = JobState(job);
      return state == "DONE" || state == "FAILED" || state == "CANCELLED";
    }, std::chrono::milliseconds(100));
    return state;
  }

  static void ExpectNear(double actual, double expected, const std::string& what) {
    const double scale = std::max(std::abs(expected), std::abs(actual));
    EXPECT_LE(std::abs(actual - expected), kRelativeTolerance * scale + 1e-300)
        << what << ": cluster " << actual << " vs local " << expected;
  }

  // `gtgen export --format json` equals the undisturbed in-process run.
  void ExpectTableEqualsReference(const std::string& job) {
    const std::string out = dir_.Path("table-" + job + ".json");
    const ShellRun exported = Gtgen("export " + job + " --format json --out '" + out + "'");
    ASSERT_EQ(exported.exit_code, 0) << exported.out;
    std::ifstream file(out);
    auto table = core::GainTable::FromJson(nlohmann::json::parse(file));
    ASSERT_TRUE(table.ok()) << table.status();
    ASSERT_EQ(reference_.wait_for(std::chrono::seconds(120)), std::future_status::ready);
    const auto& local = reference_.get();
    ASSERT_TRUE(local.ok()) << local.status();
    ASSERT_EQ(table->points().size(), local->points().size());
    for (size_t i = 0; i < table->points().size(); ++i) {
      const auto& a = table->points()[i];
      const auto& b = local->points()[i];
      const std::string at = " at grid point " + std::to_string(i);
      ExpectNear(a.energy_to_go_ft, b.energy_to_go_ft, "energy_to_go_ft" + at);
      ExpectNear(a.energy_ft, b.energy_ft, "energy_ft" + at);
      ExpectNear(a.h_ft, b.h_ft, "h_ft" + at);
      ExpectNear(a.gamma_rad, b.gamma_rad, "gamma_rad" + at);
      ExpectNear(a.cl, b.cl, "cl" + at);
      ExpectNear(a.dcl_dh_per_ft, b.dcl_dh_per_ft, "dcl_dh_per_ft" + at);
      ExpectNear(a.dcl_dgamma_per_rad, b.dcl_dgamma_per_rad, "dcl_dgamma_per_rad" + at);
      ExpectNear(a.exact_dcl_dh_per_ft, b.exact_dcl_dh_per_ft, "exact_dcl_dh_per_ft" + at);
      ExpectNear(a.exact_dcl_dgamma_per_rad, b.exact_dcl_dgamma_per_rad,
                 "exact_dcl_dgamma_per_rad" + at);
    }
  }

  // integrity_check, one solution per task, no logical task twice, all DONE,
  // gain_points = grid size.
  void ExpectDatabaseSound(const std::string& job) {
    EXPECT_EQ(SqlOne(db_, "PRAGMA integrity_check"), "ok");
    EXPECT_EQ(SqlOne(db_, "SELECT count(*) FROM (SELECT task_id FROM solutions GROUP BY task_id "
                          "HAVING count(*) > 1)"),
              "0");
    EXPECT_EQ(SqlOne(db_, "SELECT count(*) FROM (SELECT 1 FROM tasks WHERE job_id = " + job +
                              " GROUP BY kind, heading_index, grid_index, perturbation "
                              "HAVING count(*) > 1)"),
              "0");
    const std::string tasks = SqlOne(db_, "SELECT count(*) FROM tasks WHERE job_id = " + job);
    EXPECT_EQ(SqlOne(db_, "SELECT count(*) FROM tasks WHERE job_id = " + job + " AND state = 'DONE'"),
              tasks);
    EXPECT_EQ(SqlOne(db_, "SELECT count(*) FROM solutions WHERE job_id = " + job), tasks);
    EXPECT_EQ(SqlOne(db_, "SELECT tasks_planned FROM jobs WHERE id = " + job), tasks);
    EXPECT_EQ(SqlOne(db_, "SELECT count(*) FROM solutions s LEFT JOIN tasks t ON t.id = s.task_id "
                          "WHERE t.id IS NULL"),
              "0");
    EXPECT_EQ(SqlOne(db_, "SELECT count(*) FROM gain_points WHERE job_id = " + job),
              std::to_string(kGridPoints));
    EXPECT_EQ(SqlOne(db_, "SELECT count(*) FROM spline_tables WHERE job_id = " + job), "1");
  }

  TempDir dir_;
  std::string db_, address_;
  int port_ = 0;
  std::unique_ptr<Process> coordinator_;
  std::vector<std::unique_ptr<Process>> workers_;
  size_t worker_count_ = 0;
  std::future<absl::StatusOr<core::GainTable>> reference_;
};

TEST_F(CrashTest, WorkerKilledMidSolve) {
  StartCoordinator(/*lease_ms=*/1500);
  StartWorker();
  StartWorker();
  const std::string job = Submit();
  ASSERT_FALSE(job.empty());

  // The nominal leased: find its owner's pid.
  std::vector<std::vector<std::string>> lease;
  ASSERT_TRUE(WaitFor(std::chrono::seconds(20), [&] {
    lease = Sql(db_, "SELECT t.id, t.lease_owner, w.pid FROM tasks t JOIN workers w ON "
                     "w.id = t.lease_owner WHERE t.job_id = " + job +
                         " AND t.kind = 'nominal' AND t.state = 'LEASED'");
    return !lease.empty();
  })) << "the nominal was never leased";
  const std::string task_id = lease[0][0], owner = lease[0][1];
  const pid_t owner_pid = static_cast<pid_t>(std::stol(lease[0][2]));
  Process* victim = nullptr;
  for (auto& w : workers_) {
    if (w->pid() == owner_pid) victim = w.get();
  }
  ASSERT_NE(victim, nullptr) << "lease owner pid " << owner_pid << " is not one of our workers";

  // Mid-solve: a second in (the nominal takes ~10 s), still leased by it.
  std::this_thread::sleep_for(std::chrono::seconds(1));
  ASSERT_EQ(SqlOne(db_, "SELECT state || ' ' || lease_owner FROM tasks WHERE id = " + task_id),
            "LEASED " + owner);
  victim->Kill();
  std::cerr << "killed worker " << owner << " (pid " << owner_pid << ") holding task " << task_id
            << "\n";

  // The lease expires and the other worker takes the nominal.
  ASSERT_TRUE(WaitFor(std::chrono::seconds(15), [&] {
    const auto r = Sql(db_, "SELECT state, lease_owner, attempts FROM tasks WHERE id = " + task_id);
    return !r.empty() && r[0][0] != "QUEUED" && r[0][1] != owner && r[0][2] == "2";
  })) << "task " << task_id << " was not re-leased to the other worker";

  ASSERT_EQ(WaitForEnd(job, std::chrono::seconds(90)), "DONE")
      << SqlOne(db_, "SELECT reason FROM jobs WHERE id = " + job);
  EXPECT_NE(ReadAll(dir_.Path("coordinator.log")).find("lease of " + owner + " expired; requeued"),
            std::string::npos);
  EXPECT_EQ(SqlOne(db_, "SELECT count(*) FROM solutions WHERE worker_id = '" + owner + "'"), "0");
  ExpectDatabaseSound(job);
  ExpectTableEqualsReference(job);
}

// The same in the fan-out, with a replacement worker started after the kill.
TEST_F(CrashTest, WorkerKilledDuringFanOutIsReplaced) {
  StartCoordinator(/*lease_ms=*/1500);
  StartWorker();
  StartWorker();
  const std::string job = Submit();
  ASSERT_FALSE(job.empty());

  // A neighbor leased: kill its owner at once (a neighbor solve is ~0.1 s).
  std::vector<std::vector<std::string>> lease;
  ASSERT_TRUE(WaitFor(std::chrono::seconds(60), [&] {
    lease = Sql(db_, "SELECT t.id, t.lease_owner, w.pid FROM tasks t JOIN workers w ON "
                     "w.id = t.lease_owner WHERE t.job_id = " + job +
                         " AND t.kind = 'neighbor' AND t.state = 'LEASED' LIMIT 1");
    return !lease.empty();
  }, std::chrono::milliseconds(2))) << "no neighbor was ever leased";
  const std::string owner = lease[0][1];
  const pid_t owner_pid = static_cast<pid_t>(std::stol(lease[0][2]));
  Process* victim = nullptr;
  for (auto& w : workers_) {
    if (w->pid() == owner_pid) victim = w.get();
  }
  ASSERT_NE(victim, nullptr);
  victim->Kill();
  const auto orphaned = Sql(db_, "SELECT id FROM tasks WHERE job_id = " + job +
                                     " AND state = 'LEASED' AND lease_owner = '" + owner + "'");
  std::cerr << "killed worker " << owner << " (pid " << owner_pid << ") holding "
            << orphaned.size() << " leased task(s)\n";
  StartWorker();  // the replacement
  ASSERT_FALSE(HasFatalFailure());

  ASSERT_EQ(WaitForEnd(job, std::chrono::seconds(90)), "DONE")
      << SqlOne(db_, "SELECT reason FROM jobs WHERE id = " + job);
  for (const auto& row : orphaned) {
    const auto r = Sql(db_, "SELECT s.worker_id, t.attempts FROM solutions s JOIN tasks t ON "
                            "t.id = s.task_id WHERE s.task_id = " + row[0]);
    ASSERT_EQ(r.size(), 1u) << "task " << row[0];
    EXPECT_NE(r[0][0], owner) << "task " << row[0];
    EXPECT_EQ(r[0][1], "2") << "task " << row[0];
  }
  // The replacement registered under a new id and took part.
  EXPECT_EQ(SqlOne(db_, "SELECT count(*) FROM workers"), "3");
  ExpectDatabaseSound(job);
  ExpectTableEqualsReference(job);
}

TEST_F(CrashTest, CoordinatorKilledThreeTimes) {
  // A lease long enough to outlive each restart: solves in flight are kept.
  constexpr int kLeaseMs = 20000;
  StartCoordinator(kLeaseMs);
  StartWorker();
  StartWorker();
  const std::string job = Submit();
  ASSERT_FALSE(job.empty());
  std::vector<std::string> kills;

  auto restart = [&](const std::string& when) {
    const std::string at = JobState(job) + ", " + std::to_string(TasksIn(job, " AND state = 'DONE'")) +
                           "/" + std::to_string(TasksIn(job, "")) + " tasks done";
    coordinator_->Kill();
    kills.push_back(when + " (" + at + ")");
    std::cerr << "killed the coordinator " << kills.back() << "\n";
    StartCoordinator(kLeaseMs);
  };

  // 1. During the nominal: leased, a second into its solve.
  ASSERT_TRUE(WaitFor(std::chrono::seconds(20), [&] {
    return TasksIn(job, " AND kind = 'nominal' AND state = 'LEASED'") == 1;
  }));
  std::this_thread::sleep_for(std::chrono::seconds(1));
  ASSERT_EQ(TasksIn(job, " AND kind = 'nominal' AND state = 'LEASED'"), 1);
  restart("during the nominal");
  ASSERT_FALSE(HasFatalFailure());

  // 2. During the fan-out: the nominal done, neighbors planned, some not done.
  ASSERT_TRUE(WaitFor(std::chrono::seconds(60), [&] {
    return TasksIn(job, " AND kind = 'neighbor' AND state = 'DONE'") >= 1;
  }, std::chrono::milliseconds(5))) << "no neighbor finished";
  const int neighbors = TasksIn(job, " AND kind = 'neighbor'");
  const int done_at_kill = TasksIn(job, " AND kind = 'neighbor' AND state = 'DONE'");
  EXPECT_GT(neighbors, 0);
  EXPECT_LT(done_at_kill, neighbors) << "the fan-out ended before the kill";
  restart("during the fan-out");
  ASSERT_FALSE(HasFatalFailure());

  // 3. As soon as every task is DONE (the reduction runs then).
  ASSERT_TRUE(WaitFor(std::chrono::seconds(60), [&] {
    return TasksIn(job, " AND state != 'DONE'") == 0;
  }, std::chrono::milliseconds(2)));
  const std::string reduced = SqlOne(db_, "SELECT count(*) FROM spline_tables WHERE job_id = " + job);
  restart(std::string("when all tasks were done, ") +
          (reduced == "0" ? "before the table was stored" : "after the table was stored"));
  ASSERT_FALSE(HasFatalFailure());

  ASSERT_EQ(WaitForEnd(job, std::chrono::seconds(60)), "DONE")
      << SqlOne(db_, "SELECT reason FROM jobs WHERE id = " + job);
  for (const auto& k : kills) std::cout << "[ kill     ] " << k << "\n";
  {
    std::istringstream log(ReadAll(dir_.Path("coordinator.log")));
    int starts = 0;
    for (std::string line; std::getline(log, line);) {
      if (line.find("listening on") != std::string::npos) ++starts;
      if (line.find("reduced") != std::string::npos || line.find("expired") != std::string::npos ||
          line.find("failed") != std::string::npos) {
        std::cout << "[ log      ] " << line << "\n";
      }
    }
    EXPECT_EQ(starts, 4);
  }
  ExpectDatabaseSound(job);

  // A late, duplicate completion is ignored and stores nothing. (It comes
  // from a worker registered for it: the solving worker's secret is its own.)
  const auto solved = Sql(db_, "SELECT s.task_id, s.worker_id, t.attempts FROM solutions s JOIN "
                               "tasks t ON t.id = s.task_id WHERE s.job_id = " + job +
                                   " AND t.kind = 'neighbor' LIMIT 1");
  ASSERT_EQ(solved.size(), 1u);
  auto stub = v1::WorkerService::NewStub(grpc::CreateChannel(address_, grpc::InsecureChannelCredentials()));
  v1::RegisterWorkerResponse late_worker;
  {
    grpc::ClientContext c;
    SetDeadline(&c);
    v1::RegisterWorkerRequest r;
    r.set_hostname("late");
    ASSERT_TRUE(stub->RegisterWorker(&c, r, &late_worker).ok());
  }
  const auto before = DbFingerprint(db_);
  const std::string old_result =
      SqlOne(db_, "SELECT result_json FROM solutions WHERE task_id = " + solved[0][0]);
  v1::CompleteTaskRequest late;
  late.set_worker_id(late_worker.worker_id());
  late.set_worker_secret(late_worker.worker_secret());
  late.set_task_id(std::stoll(solved[0][0]));
  late.set_attempt(std::stoi(solved[0][2]));
  late.set_result_json(old_result);
  late.set_wall_s(1.0);
  grpc::ClientContext ctx;
  SetDeadline(&ctx);
  v1::CompleteTaskResponse response;
  const grpc::Status s = stub->CompleteTask(&ctx, late, &response);
  ASSERT_TRUE(s.ok()) << s.error_message();
  EXPECT_FALSE(response.accepted());
  EXPECT_EQ(DbFingerprint(db_), before);
  EXPECT_EQ(SqlOne(db_, "SELECT count(*) FROM solutions WHERE task_id = " + solved[0][0]), "1");

  ExpectTableEqualsReference(job);
}

// Issue 19, item 1, with real processes: a second gtgen-coordinator on the
// database of a running one exits 1 naming the holder's pid and address; one
// on its port exits 1 (cannot bind); a SIGKILLed holder leaves no stale lock.
TEST(OneCoordinatorProcessTest, SharedDatabaseOrPortIsRefusedAndAKilledHolderFreesTheDatabase) {
  ASSERT_TRUE(std::filesystem::exists(kCoordinatorBin)) << kCoordinatorBin;
  TempDir dir;
  const std::string db = dir.Path("a.db");
  auto start = [&](const std::string& db_path, const std::string& listen, const std::string& name) {
    std::filesystem::remove(dir.Path(name + ".port"));
    return std::make_unique<Process>(
        std::vector<std::string>{kCoordinatorBin, "--db", db_path, "--listen", listen,
                                 "--port-file", dir.Path(name + ".port")},
        dir.Path(name + ".log"));
  };
  auto port_of = [&](const std::string& name, Process* p) {
    int port = 0;
    EXPECT_TRUE(WaitFor(std::chrono::seconds(20), [&] {
      return std::filesystem::exists(dir.Path(name + ".port")) || !p->Alive();
    }));
    std::ifstream(dir.Path(name + ".port")) >> port;
    return port;
  };
  auto holder = start(db, "127.0.0.1:0", "holder");
  const int port = port_of("holder", holder.get());
  ASSERT_GT(port, 0) << ReadAll(dir.Path("holder.log"));
  const std::string address = "127.0.0.1:" + std::to_string(port);

  auto same_db = start(db, "127.0.0.1:0", "same-db");
  ASSERT_TRUE(WaitFor(std::chrono::seconds(20), [&] { return !same_db->Alive(); }))
      << "a second coordinator runs on " << db;
  EXPECT_EQ(same_db->exit_code(), 1);
  const std::string refused = ReadAll(dir.Path("same-db.log"));
  EXPECT_NE(refused.find("FAILED_PRECONDITION: db '" + db + "' is in use by another "
                         "gtgen-coordinator (pid " + std::to_string(holder->pid()) +
                         ", listening on " + address),
            std::string::npos)
      << refused;

  auto same_port = start(dir.Path("b.db"), address, "same-port");
  ASSERT_TRUE(WaitFor(std::chrono::seconds(20), [&] { return !same_port->Alive(); }))
      << "a second coordinator listens on " << address;
  EXPECT_EQ(same_port->exit_code(), 1);
  EXPECT_NE(ReadAll(dir.Path("same-port.log")).find("cannot bind"), std::string::npos)
      << ReadAll(dir.Path("same-port.log"));

  // SIGKILL: the kernel releases the lock; the lock file stays, unlocked.
  holder->Kill();
  ASSERT_TRUE(std::filesystem::exists(db + ".lock"));
  auto next = start(db, "127.0.0.1:0", "next");
  EXPECT_GT(port_of("next", next.get()), 0) << ReadAll(dir.Path("next.log"));
  EXPECT_TRUE(next->Alive()) << ReadAll(dir.Path("next.log"));
}

}  // namespace
}  // namespace gtgen::faults
