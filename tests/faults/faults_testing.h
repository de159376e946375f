// Helpers of the fault tests: a temp dir, a fake worker solver, and a
// fingerprint of the coordinator's SQLite file (row counts of every table)
// read over a separate connection, to show that a refused call changed
// nothing.
#ifndef GTGEN_TESTS_FAULTS_FAULTS_TESTING_H_
#define GTGEN_TESTS_FAULTS_FAULTS_TESTING_H_

#include <gtest/gtest.h>
#include <sqlite3.h>
#include <stdlib.h>

#include <atomic>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <string>
#include <thread>

#include "proto/gtgen.grpc.pb.h"
#include "proto/transport.h"
#include "worker/solver.h"

namespace gtgen::faults {

class TempDir {
 public:
  TempDir() {
    char pattern[] = "/tmp/gtgen_faults_XXXXXX";
    const char* made = mkdtemp(pattern);
    path_ = made ? made : "";
  }
  ~TempDir() {
    std::error_code ignored;
    if (!path_.empty()) std::filesystem::remove_all(path_, ignored);
  }
  std::string Path(const std::string& name) const { return path_ + "/" + name; }
  std::string Write(const std::string& name, const std::string& text) const {
    std::ofstream(Path(name), std::ios::binary) << text;
    return Path(name);
  }

 private:
  std::string path_;
};

// Solves instantly; the nominal "result" tells FakeJobNumerics the grid size,
// a neighbor result names its task as the core's do (FakeJobNumerics checks it).
class FakeSolver : public worker::TaskSolver {
 public:
  absl::StatusOr<std::string> Solve(const v1::Task& task, const v1::JobContext& context) override {
    ++solves;
    if (task.kind() == v1::TASK_KIND_NOMINAL) {
      const int n = nlohmann::json::parse(context.options_json()).at("grid_points").get<int>();
      return nlohmann::json{{"grid_points", n}}.dump();
    }
    const nlohmann::json payload = nlohmann::json::parse(task.payload_json());
    return nlohmann::json{{"converged", true},
                          {"task",
                           {{"grid_index", payload.at("grid_index")},
                            {"perturbation", payload.at("perturbation")}}}}
        .dump();
  }
  std::atomic<int> solves{0};
};

// Table name -> row count, over its own read-only connection.
inline std::map<std::string, int64_t> DbFingerprint(const std::string& db_path) {
  std::map<std::string, int64_t> counts;
  sqlite3* db = nullptr;
  if (sqlite3_open_v2(db_path.c_str(), &db, SQLITE_OPEN_READONLY, nullptr) != SQLITE_OK) {
    ADD_FAILURE() << "cannot open " << db_path;
    sqlite3_close(db);
    return counts;
  }
  sqlite3_busy_timeout(db, 5000);
  for (const char* table :
       {"aircraft", "jobs", "workers", "tasks", "solutions", "gain_points", "spline_tables"}) {
    sqlite3_stmt* stmt = nullptr;
    const std::string sql = std::string("SELECT count(*) FROM ") + table;
    if (sqlite3_prepare_v2(db, sql.c_str(), -1, &stmt, nullptr) == SQLITE_OK &&
        sqlite3_step(stmt) == SQLITE_ROW) {
      counts[table] = sqlite3_column_int64(stmt, 0);
    } else {
      ADD_FAILURE() << sql << ": " << sqlite3_errmsg(db);
    }
    sqlite3_finalize(stmt);
  }
  sqlite3_close(db);
  return counts;
}

// A raw channel's arguments with the service's message-size limit.
inline grpc::ChannelArguments BigMessages() {
  grpc::ChannelArguments args;
  args.SetMaxReceiveMessageSize(proto::kMaxMessageBytes);
  args.SetMaxSendMessageSize(proto::kMaxMessageBytes);
  return args;
}

// Polls `done` every 20 ms until it is true or `timeout` has passed.
template <typename Duration, typename Fn>
bool WaitUntil(Duration timeout, Fn done) {
  const auto end = std::chrono::steady_clock::now() + timeout;
  while (std::chrono::steady_clock::now() < end) {
    if (done()) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  return done();
}

inline void SetDeadline(grpc::ClientContext* ctx, int ms = 10000) {
  ctx->set_deadline(std::chrono::system_clock::now() + std::chrono::milliseconds(ms));
}

// RegisterWorker on `stub` as host `host` (one thread); a failed call is a
// test failure.
inline v1::RegisterWorkerResponse RegisterTestWorker(v1::WorkerService::Stub* stub,
                                                     const std::string& host) {
  v1::RegisterWorkerRequest r;
  r.set_hostname(host);
  r.set_threads(1);
  v1::RegisterWorkerResponse out;
  grpc::ClientContext c;
  SetDeadline(&c);
  const grpc::Status s = stub->RegisterWorker(&c, r, &out);
  EXPECT_TRUE(s.ok()) << s.error_message();
  return out;
}

// LeaseTask of up to `max_tasks` tasks for the registered worker `w`; a
// failed call is a test failure.
inline v1::LeaseTaskResponse LeaseTestTasks(v1::WorkerService::Stub* stub,
                                            const v1::RegisterWorkerResponse& w,
                                            int max_tasks = 1) {
  v1::LeaseTaskRequest r;
  r.set_worker_id(w.worker_id());
  r.set_worker_secret(w.worker_secret());
  r.set_max_tasks(max_tasks);
  v1::LeaseTaskResponse out;
  grpc::ClientContext c;
  SetDeadline(&c);
  const grpc::Status s = stub->LeaseTask(&c, r, &out);
  EXPECT_TRUE(s.ok()) << s.error_message();
  return out;
}

}  // namespace gtgen::faults

#endif  // GTGEN_TESTS_FAULTS_FAULTS_TESTING_H_
