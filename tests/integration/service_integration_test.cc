// The service end to end in one process: a CoordinatorServer on an
// OS-chosen loopback port with its SQLite file in a temp dir, two Workers over
// real gRPC channels, and the client commands. The numerical core is replaced
// by fakes (tests/testing/fake_job_numerics.h), so this checks the distribution:
// task flow, leases, restarts, error codes, CLI output.
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <mutex>
#include <optional>
#include <thread>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <grpcpp/generic/generic_stub.h>
#include <grpcpp/grpcpp.h>
#include <nlohmann/json.hpp>

#include "client/commands.h"
#include "proto/gtgen.grpc.pb.h"
#include "proto/transport.h"
#include "server/service.h"
#include "tests/testing/fake_job_numerics.h"
#include "worker/worker.h"

namespace gtgen {
namespace {

using ::testing::HasSubstr;
using ::testing::Not;

constexpr auto kJobTimeout = std::chrono::seconds(60);

// Fake solves: the nominal "result" tells the fake planner the grid size.
class FakeSolver : public worker::TaskSolver {
 public:
  explicit FakeSolver(int solve_ms) : solve_ms_(solve_ms) {}
  absl::StatusOr<std::string> Solve(const v1::Task& task, const v1::JobContext& context) override {
    std::this_thread::sleep_for(std::chrono::milliseconds(solve_ms_));
    ++solves;
    if (task.kind() == v1::TASK_KIND_NOMINAL) {
      const int n = nlohmann::json::parse(context.options_json()).at("grid_points").get<int>();
      return nlohmann::json{{"grid_points", n}}.dump();
    }
    if (context.nominal_result_json().empty()) {
      return absl::FailedPreconditionError("neighbor task without nominal");
    }
    if (hook) {
      if (auto r = hook(task)) return *r;
    }
    return std::string("{\"converged\": true}");
  }
  std::atomic<int> solves{0};
  // Neighbor tasks: a result of its own instead of the fake one (set before
  // the worker starts; called from the worker's thread).
  std::function<std::optional<absl::StatusOr<std::string>>(const v1::Task&)> hook;

 private:
  int solve_ms_;
};

class TempDir {
 public:
  TempDir() {
    char pattern[] = "/tmp/gtgen_integration_XXXXXX";
    path_ = mkdtemp(pattern);
  }
  ~TempDir() { std::filesystem::remove_all(path_); }
  std::string Path(const std::string& name) const { return path_ + "/" + name; }

 private:
  std::string path_;
};

// The worker service of a coordinator older than CompleteTasks (and than
// LeaseTaskRequest.max_tasks): every other call goes to the real service;
// gRPC answers CompleteTasks UNIMPLEMENTED.
class OldWorkerService : public v1::WorkerService::Service {
 public:
  explicit OldWorkerService(server::Coordinator* coordinator) : impl_(coordinator) {}
  grpc::Status RegisterWorker(grpc::ServerContext* c, const v1::RegisterWorkerRequest* q,
                              v1::RegisterWorkerResponse* r) override {
    return impl_.RegisterWorker(c, q, r);
  }
  grpc::Status LeaseTask(grpc::ServerContext* c, const v1::LeaseTaskRequest* q,
                         v1::LeaseTaskResponse* r) override {
    v1::LeaseTaskRequest old = *q;
    old.clear_max_tasks();  // unknown to the old coordinator
    return impl_.LeaseTask(c, &old, r);
  }
  grpc::Status Heartbeat(grpc::ServerContext* c, const v1::HeartbeatRequest* q,
                         v1::HeartbeatResponse* r) override {
    return impl_.Heartbeat(c, q, r);
  }
  grpc::Status CompleteTask(grpc::ServerContext* c, const v1::CompleteTaskRequest* q,
                            v1::CompleteTaskResponse* r) override {
    v1::CompleteTaskRequest old = *q;
    old.mutable_lease_next()->clear_max_tasks();
    return impl_.CompleteTask(c, &old, r);
  }
  grpc::Status FailTask(grpc::ServerContext* c, const v1::FailTaskRequest* q,
                        v1::FailTaskResponse* r) override {
    return impl_.FailTask(c, q, r);
  }

 private:
  server::WorkerServiceImpl impl_;
};

class ServiceTest : public ::testing::Test {
 protected:
  void StartServer(const std::string& listen = "127.0.0.1:0", int64_t lease_ms = 2000) {
    server::ServerConfig config;
    config.db_path = dir_.Path("gtgen.db");
    config.listen = listen;
    config.coordinator.lease_ms = lease_ms;
    config.coordinator.heartbeat_interval_ms = static_cast<int>(lease_ms / 4);
    config.coordinator.reaper_interval_ms = 50;
    config.coordinator.watch_poll_ms = 100;
    auto server = server::CoordinatorServer::Start(config, std::make_unique<testing::FakeJobNumerics>());
    ASSERT_TRUE(server.ok()) << server.status();
    server_ = std::move(*server);
    address_ = server_->address();
    stub_ = v1::GainTableService::NewStub(
        grpc::CreateChannel(address_, grpc::InsecureChannelCredentials()));
  }

  // The channel gtgen-worker makes (proto::MakeClientChannel).
  std::shared_ptr<grpc::Channel> WorkerChannel() {
    auto channel = proto::MakeClientChannel(address_, proto::ClientTransportOptions{});
    EXPECT_TRUE(channel.ok()) << channel.status();
    return *channel;
  }

  // max_tasks_per_lease 0: the worker's default.
  void StartWorkers(int count, int solve_ms, bool lease_with_completion = true,
                    int max_tasks_per_lease = 0) {
    for (int i = 0; i < count; ++i) {
      solvers_.push_back(std::make_unique<FakeSolver>(solve_ms));
      worker::WorkerOptions options;
      options.lease_with_completion = lease_with_completion;
      if (max_tasks_per_lease > 0) options.max_tasks_per_lease = max_tasks_per_lease;
      options.hostname = "worker-host-" + std::to_string(i);
      options.lease_wait_ms = 500;
      options.verbose = false;
      workers_.push_back(
          std::make_unique<worker::Worker>(WorkerChannel(), solvers_.back().get(), options));
      worker::Worker* w = workers_.back().get();
      threads_.emplace_back([w] {
        const absl::Status s = w->Run();
        EXPECT_TRUE(s.ok()) << s;
      });
    }
  }

  // One worker on `solver` (owned by the caller, e.g. solvers_).
  void StartWorkerWithSolver(FakeSolver* solver, int max_tasks_per_lease) {
    worker::WorkerOptions options;
    options.hostname = "worker-host-hooked";
    options.lease_wait_ms = 500;
    options.verbose = false;
    options.max_tasks_per_lease = max_tasks_per_lease;
    workers_.push_back(std::make_unique<worker::Worker>(WorkerChannel(), solver, options));
    worker::Worker* w = workers_.back().get();
    threads_.emplace_back([w] {
      const absl::Status s = w->Run();
      EXPECT_TRUE(s.ok()) << s;
    });
  }

  void TearDown() override {
    for (auto& w : workers_) w->Stop();
    for (auto& t : threads_) t.join();
    if (server_) server_->Shutdown();
  }

  std::string Submit(int grid_points) {
    v1::SubmitJobRequest request;
    request.mutable_aircraft()->set_builtin_name("f4");
    request.mutable_options()->set_grid_points(grid_points);
    v1::SubmitJobResponse response;
    grpc::ClientContext ctx;
    const grpc::Status s = stub_->SubmitJob(&ctx, request, &response);
    EXPECT_TRUE(s.ok()) << s.error_message();
    return response.job_id();
  }

  v1::JobStatus WatchToEnd(const std::string& job_id) {
    v1::WatchJobRequest request;
    request.set_job_id(job_id);
    grpc::ClientContext ctx;
    ctx.set_deadline(std::chrono::system_clock::now() + kJobTimeout);
    auto reader = stub_->WatchJob(&ctx, request);
    v1::JobStatus status, last;
    while (reader->Read(&status)) last = status;
    const grpc::Status s = reader->Finish();
    EXPECT_TRUE(s.ok()) << s.error_message();
    return last;
  }

  v1::JobStatus Get(const std::string& job_id) {
    v1::GetJobRequest request;
    request.set_job_id(job_id);
    v1::JobStatus status;
    grpc::ClientContext ctx;
    EXPECT_TRUE(stub_->GetJob(&ctx, request, &status).ok());
    return status;
  }

  TempDir dir_;
  std::unique_ptr<server::CoordinatorServer> server_;
  std::string address_;
  std::unique_ptr<v1::GainTableService::Stub> stub_;
  std::vector<std::unique_ptr<FakeSolver>> solvers_;
  std::vector<std::unique_ptr<worker::Worker>> workers_;
  std::vector<std::thread> threads_;
};

TEST_F(ServiceTest, TwoWorkersRunAJobToDone) {
  StartServer();
  StartWorkers(2, 5);
  const std::string job = Submit(6);
  const v1::JobStatus done = WatchToEnd(job);
  EXPECT_EQ(done.state(), v1::JOB_STATE_DONE) << done.reason();
  EXPECT_EQ(done.tasks_total(), 31);
  EXPECT_EQ(done.tasks_done(), 31);
  EXPECT_EQ(done.grid().energy_to_go_ft_size(), 6);
  ASSERT_EQ(done.workers_size(), 2);
  EXPECT_GT(done.workers(0).tasks_done(), 0);
  EXPECT_GT(done.workers(1).tasks_done(), 0);
  EXPECT_EQ(solvers_[0]->solves + solvers_[1]->solves, 31);

  v1::QueryGainsRequest q;
  q.set_job_id(job);
  q.set_energy_to_go_ft(50.0);
  v1::GainPoint p;
  {
    grpc::ClientContext ctx;
    ASSERT_TRUE(stub_->QueryGains(&ctx, q, &p).ok());
    EXPECT_EQ(p.cl(), 100.0);
  }
  q.set_energy_to_go_ft(0.5);
  grpc::ClientContext ctx;
  const grpc::Status s = stub_->QueryGains(&ctx, q, &p);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::OUT_OF_RANGE);
  EXPECT_THAT(s.error_message(), HasSubstr("[1, 100]"));
}

// Workers of every leasing kind on one job: one task per call with a separate
// lease, one task per call leased with the completion, batches of 8 (leased
// and reported together).
TEST_F(ServiceTest, WorkersLeasingEitherWayShareAJob) {
  StartServer();
  StartWorkers(1, 5, /*lease_with_completion=*/false, /*max_tasks_per_lease=*/1);
  StartWorkers(1, 5, /*lease_with_completion=*/true, /*max_tasks_per_lease=*/1);
  StartWorkers(1, 5, /*lease_with_completion=*/true, /*max_tasks_per_lease=*/8);
  const std::string job = Submit(12);
  const v1::JobStatus done = WatchToEnd(job);
  EXPECT_EQ(done.state(), v1::JOB_STATE_DONE) << done.reason();
  EXPECT_EQ(done.tasks_done(), 61);
  ASSERT_EQ(done.workers_size(), 3);
  int solves = 0;
  for (int i = 0; i < 3; ++i) {
    EXPECT_GT(done.workers(i).tasks_done(), 0) << done.workers(i).worker_id();
    solves += solvers_[i]->solves;
  }
  EXPECT_EQ(solves, 61);  // every task solved once: no lease lost, none solved twice
}

TEST_F(ServiceTest, ErrorsCrossTheWireWithTheirCodes) {
  StartServer();
  {
    v1::GetJobRequest request;
    request.set_job_id("999");
    v1::JobStatus status;
    grpc::ClientContext ctx;
    const grpc::Status s = stub_->GetJob(&ctx, request, &status);
    EXPECT_EQ(s.error_code(), grpc::StatusCode::NOT_FOUND);
    EXPECT_EQ(s.error_message(), "job 999 not found");
  }
  {
    v1::SubmitJobRequest request;
    request.mutable_aircraft()->set_builtin_name("f4");
    request.mutable_options()->set_grid_points(1);
    v1::SubmitJobResponse response;
    grpc::ClientContext ctx;
    const grpc::Status s = stub_->SubmitJob(&ctx, request, &response);
    EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
    EXPECT_THAT(s.error_message(), HasSubstr("grid_points=1"));
  }
  auto worker_stub = v1::WorkerService::NewStub(
      grpc::CreateChannel(address_, grpc::InsecureChannelCredentials()));
  v1::LeaseTaskRequest lease;
  lease.set_worker_id("worker-404");
  v1::LeaseTaskResponse response;
  grpc::ClientContext ctx;
  EXPECT_EQ(worker_stub->LeaseTask(&ctx, lease, &response).error_code(),
            grpc::StatusCode::NOT_FOUND);
}

TEST_F(ServiceTest, LeaseOfADeadWorkerExpiresAndAnotherFinishes) {
  StartServer("127.0.0.1:0", /*lease_ms=*/300);
  const std::string job = Submit(2);
  // A worker that leases the nominal and dies (no heartbeat, no result).
  auto worker_stub = v1::WorkerService::NewStub(
      grpc::CreateChannel(address_, grpc::InsecureChannelCredentials()));
  v1::RegisterWorkerResponse reg;
  {
    grpc::ClientContext ctx;
    ASSERT_TRUE(worker_stub->RegisterWorker(&ctx, v1::RegisterWorkerRequest(), &reg).ok());
  }
  v1::LeaseTaskRequest lease;
  lease.set_worker_id(reg.worker_id());
  lease.set_worker_secret(reg.worker_secret());
  v1::LeaseTaskResponse leased;
  {
    grpc::ClientContext ctx;
    ASSERT_TRUE(worker_stub->LeaseTask(&ctx, lease, &leased).ok());
    ASSERT_TRUE(leased.has_task());
  }
  StartWorkers(1, 1);
  const v1::JobStatus done = WatchToEnd(job);
  EXPECT_EQ(done.state(), v1::JOB_STATE_DONE) << done.reason();
  auto task = server_->store()->GetTask(leased.task().task_id());
  ASSERT_TRUE(task.ok());
  EXPECT_EQ(task->attempts, 2);

  // The dead worker's late result is refused.
  v1::CompleteTaskRequest late;
  late.set_worker_id(reg.worker_id());
  late.set_worker_secret(reg.worker_secret());
  late.set_task_id(leased.task().task_id());
  late.set_result_json("{\"grid_points\": 2}");
  v1::CompleteTaskResponse ignored;
  grpc::ClientContext ctx;
  const grpc::Status s = worker_stub->CompleteTask(&ctx, late, &ignored);
  EXPECT_TRUE(s.ok());  // the task is DONE: a duplicate, ignored
  EXPECT_FALSE(ignored.accepted());
}

TEST_F(ServiceTest, CoordinatorRestartCarriesOn) {
  StartServer();
  const std::string address = address_;
  StartWorkers(2, 20);
  const std::string job = Submit(8);
  // Let some tasks finish, then restart the coordinator on the same port.
  const auto until = std::chrono::steady_clock::now() + kJobTimeout;
  while (Get(job).tasks_done() < 5 && std::chrono::steady_clock::now() < until) {
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  server_->Shutdown();
  server_.reset();
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  StartServer(address);
  ASSERT_EQ(address_, address);
  const v1::JobStatus done = WatchToEnd(job);
  EXPECT_EQ(done.state(), v1::JOB_STATE_DONE) << done.reason();
  EXPECT_EQ(done.tasks_done(), 41);
}

// A neighbor result solved while the coordinator is down for 35 s is reported
// when it is back (proto::kWorkerReportPolicy waits at least 60 s; the loops
// before gave up after 8 retries, 12 s of backoff, some 26 s at most even on
// a channel with gRPC's retry policy): the task is stored from its first
// attempt, not solved again after its lease (2 min here) expires.
TEST_F(ServiceTest, AResultFinishedDuringACoordinatorOutageIsReportedWhenItIsBack) {
  constexpr int64_t kLeaseMs = 120000;
  constexpr auto kOutage = std::chrono::seconds(35);
  StartServer("127.0.0.1:0", kLeaseMs);
  const std::string address = address_;
  struct Gate {
    std::atomic<bool> holding{false};
    std::atomic<bool> open{false};
  };
  auto gate = std::make_shared<Gate>();
  solvers_.push_back(std::make_unique<FakeSolver>(0));
  FakeSolver* solver = solvers_.back().get();
  // The first neighbor solve ends only once the coordinator is gone.
  solver->hook = [gate](const v1::Task&) -> std::optional<absl::StatusOr<std::string>> {
    if (!gate->holding.exchange(true)) {
      while (!gate->open) std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
    return std::nullopt;
  };
  StartWorkerWithSolver(solver, /*max_tasks_per_lease=*/1);
  const std::string job = Submit(8);
  const auto until = std::chrono::steady_clock::now() + kJobTimeout;
  while (!gate->holding && std::chrono::steady_clock::now() < until) {
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  ASSERT_TRUE(gate->holding) << "no neighbor task was solved";
  server_->Shutdown();
  server_.reset();
  gate->open = true;  // its result is reported to no one
  std::this_thread::sleep_for(kOutage);
  StartServer(address, kLeaseMs);
  ASSERT_EQ(address_, address);
  const v1::JobStatus done = WatchToEnd(job);
  EXPECT_EQ(done.state(), v1::JOB_STATE_DONE) << done.reason();
  EXPECT_EQ(done.tasks_done(), 41);
  EXPECT_EQ(solver->solves.load(), 41) << "a task was solved twice";
}

TEST_F(ServiceTest, CancelStopsTheJob) {
  StartServer();
  StartWorkers(1, 50);
  const std::string job = Submit(20);
  while (Get(job).tasks_done() < 2) std::this_thread::sleep_for(std::chrono::milliseconds(10));
  v1::CancelJobRequest request;
  request.set_job_id(job);
  v1::JobStatus status;
  {
    grpc::ClientContext ctx;
    ASSERT_TRUE(stub_->CancelJob(&ctx, request, &status).ok());
  }
  EXPECT_EQ(status.state(), v1::JOB_STATE_CANCELLED);
  const v1::JobStatus end = WatchToEnd(job);
  EXPECT_EQ(end.state(), v1::JOB_STATE_CANCELLED);
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  EXPECT_LT(Get(job).tasks_done(), 101);
  EXPECT_EQ(Get(job).tasks_running(), 0);
}

// A worker holding a batch stops solving it when the job is cancelled: the
// next heartbeat reports the batch's tasks lost, and those still waiting are
// skipped instead of solved.
TEST_F(ServiceTest, CancelledTasksWaitingInABatchAreSkipped) {
  StartServer("127.0.0.1:0", /*lease_ms=*/400);  // heartbeats every 100 ms
  StartWorkers(1, 100, /*lease_with_completion=*/true, /*max_tasks_per_lease=*/16);
  const std::string job = Submit(20);  // 100 neighbor tasks: a first batch of 16
  const auto until = std::chrono::steady_clock::now() + kJobTimeout;
  while (solvers_[0]->solves < 3 && std::chrono::steady_clock::now() < until) {
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  v1::CancelJobRequest request;
  request.set_job_id(job);
  v1::JobStatus status;
  {
    grpc::ClientContext ctx;
    ASSERT_TRUE(stub_->CancelJob(&ctx, request, &status).ok());
  }
  const int at_cancel = solvers_[0]->solves;
  // Solving the rest of the batch would take 13 x 100 ms.
  std::this_thread::sleep_for(std::chrono::milliseconds(2500));
  EXPECT_LE(solvers_[0]->solves - at_cancel, 5)
      << "solves after the cancel: the batch's lost tasks were solved, not skipped";
  EXPECT_EQ(Get(job).state(), v1::JOB_STATE_CANCELLED);
  EXPECT_EQ(Get(job).tasks_running(), 0);
}

// Issue 20: a task the coordinator takes back is logged by the worker with
// the coordinator's reason (HeartbeatResponse.lost_tasks,
// TaskResultOutcome.loss_reason): a cancelled job, a failed job and an
// expired lease each read as such, and none as the generic "no longer leased
// to this worker". Saying why stores nothing: what the store holds afterwards
// is what it held when the task was lost.
class TaskLossLogTest : public ServiceTest {
 protected:
  static constexpr int64_t kLeaseMs = 400;  // heartbeats every 100 ms
  static constexpr auto kHoldSolve = std::chrono::milliseconds(600);  // 6 heartbeats

  // One worker, leasing 4 neighbor tasks at a time, whose first two neighbor
  // solves take kHoldSolve each (the rest none), the first failing for good
  // at once instead if fail_first_.
  void StartHoldingWorker() {
    solvers_.push_back(std::make_unique<FakeSolver>(0));
    solvers_.back()->hook = [this](const v1::Task&) -> std::optional<absl::StatusOr<std::string>> {
      const int n = ++neighbor_solves_;
      if (fail_first_ && n == 1) {
        return absl::InvalidArgumentError("injected: a permanent solve failure");
      }
      if (n <= 2) std::this_thread::sleep_for(kHoldSolve);
      return std::nullopt;
    };
    StartWorkerWithSolver(solvers_.back().get(), /*max_tasks_per_lease=*/4);
  }

  // Waits (at most kJobTimeout) until `done` holds.
  static bool WaitFor(const std::function<bool()>& done) {
    const auto until = std::chrono::steady_clock::now() + kJobTimeout;
    while (!done() && std::chrono::steady_clock::now() < until) {
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
    return done();
  }

  // The job's stored solutions (one per completed task).
  size_t StoredSolutions(const std::string& job) {
    auto rows = server_->store()->GetSolutions(std::stoll(job));
    EXPECT_TRUE(rows.ok()) << rows.status();
    return rows.ok() ? rows->size() : 0;
  }

  std::atomic<int> neighbor_solves_{0};
  bool fail_first_ = false;  // the first neighbor solve fails for good (the job FAILS)
};

TEST_F(TaskLossLogTest, AJobCancelledWhileItsTaskIsSolvedIsLoggedAsCancelled) {
  StartServer("127.0.0.1:0", kLeaseMs);
  ::testing::internal::CaptureStderr();
  StartHoldingWorker();
  const std::string job = Submit(4);
  ASSERT_TRUE(WaitFor([&] { return neighbor_solves_ >= 1; }));
  v1::CancelJobRequest request;
  request.set_job_id(job);
  v1::JobStatus at_cancel;
  grpc::ClientContext ctx;
  ASSERT_TRUE(stub_->CancelJob(&ctx, request, &at_cancel).ok());
  ASSERT_TRUE(WaitFor([&] { return workers_[0]->tasks_cancelled() >= 1; }));
  std::this_thread::sleep_for(std::chrono::milliseconds(200));  // the batch's waiting tasks
  const std::string log = ::testing::internal::GetCapturedStderr();
  EXPECT_THAT(log, HasSubstr("s: job " + job + " cancelled"));  // "solve stopped after S s: ..."
  EXPECT_THAT(log, HasSubstr("skipped, not solved: job " + job + " cancelled"));
  EXPECT_THAT(log, Not(HasSubstr(": lease expired, task requeued")));
  EXPECT_THAT(log, Not(HasSubstr("no longer leased")));
  const v1::JobStatus after = Get(job);
  EXPECT_EQ(after.state(), v1::JOB_STATE_CANCELLED);
  EXPECT_EQ(after.reason(), at_cancel.reason());
  EXPECT_EQ(after.tasks_done(), at_cancel.tasks_done());
  EXPECT_EQ(StoredSolutions(job), static_cast<size_t>(at_cancel.tasks_done()));
}

TEST_F(TaskLossLogTest, ATaskOfAJobThatFailedIsLoggedAsTheJobsFailure) {
  StartServer("127.0.0.1:0", kLeaseMs);
  fail_first_ = true;
  ::testing::internal::CaptureStderr();
  StartHoldingWorker();
  const std::string job = Submit(4);
  const v1::JobStatus failed = WatchToEnd(job);
  ASSERT_EQ(failed.state(), v1::JOB_STATE_FAILED);
  // The batch's next task is being solved when the job fails: stopped.
  ASSERT_TRUE(WaitFor([&] { return workers_[0]->tasks_cancelled() >= 1; }));
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  const std::string log = ::testing::internal::GetCapturedStderr();
  EXPECT_THAT(log, HasSubstr("injected: a permanent solve failure"));
  EXPECT_THAT(log, HasSubstr("s: job " + job + " FAILED"));
  EXPECT_THAT(log, Not(HasSubstr(": job " + job + " cancelled")));
  EXPECT_THAT(log, Not(HasSubstr(": lease expired, task requeued")));
  EXPECT_THAT(log, Not(HasSubstr("no longer leased")));
  const v1::JobStatus after = Get(job);
  EXPECT_EQ(after.state(), v1::JOB_STATE_FAILED);
  EXPECT_EQ(after.reason(), failed.reason());
  EXPECT_EQ(after.tasks_done(), failed.tasks_done());
  EXPECT_EQ(StoredSolutions(job), static_cast<size_t>(failed.tasks_done()));
}

TEST_F(TaskLossLogTest, ALeaseThatExpiredWhileItsTaskIsSolvedIsLoggedAsExpired) {
  StartServer("127.0.0.1:0", kLeaseMs);
  ::testing::internal::CaptureStderr();
  StartHoldingWorker();
  const std::string job = Submit(4);
  ASSERT_TRUE(WaitFor([&] { return neighbor_solves_ >= 1; }));
  // The leases expire as if their heartbeats had not arrived for an hour.
  const int64_t hour_later_ms =
      std::chrono::duration_cast<std::chrono::milliseconds>(
          (std::chrono::system_clock::now() + std::chrono::hours(1)).time_since_epoch())
          .count();
  auto expired = server_->store()->ExpireLeases(hour_later_ms, /*max_attempts=*/3);
  ASSERT_TRUE(expired.ok()) << expired.status();
  ASSERT_FALSE(expired->empty());
  // The requeued tasks are leased again and solved: the job ends as any other.
  const v1::JobStatus done = WatchToEnd(job);
  const std::string log = ::testing::internal::GetCapturedStderr();
  EXPECT_THAT(log, HasSubstr("s: lease expired, task requeued"));  // the solve held
  EXPECT_THAT(log, HasSubstr("skipped, not solved: lease expired, task requeued"));
  EXPECT_THAT(log, Not(HasSubstr(": job " + job + " cancelled")));
  EXPECT_THAT(log, Not(HasSubstr("no longer leased")));
  EXPECT_EQ(done.state(), v1::JOB_STATE_DONE) << done.reason();
  EXPECT_EQ(done.tasks_done(), 21);
  EXPECT_EQ(StoredSolutions(job), 21u);  // each task once: no result of a lost lease
}

// Results solved early in a batch of slow solves are stored within about a
// second, not held until the whole batch is solved.
TEST_F(ServiceTest, SlowSolvesInABatchAreReportedBeforeTheBatchEnds) {
  StartServer();
  StartWorkers(1, 300, /*lease_with_completion=*/true, /*max_tasks_per_lease=*/16);
  const auto start = std::chrono::steady_clock::now();
  const std::string job = Submit(20);  // a first batch of 16: 4.8 s of solves
  // The nominal at 0.3 s; the batch's first result at 0.6 s is sent with the
  // first result solved after it has waited 1 s, at about 1.8 s.
  int done = 0;
  while (std::chrono::steady_clock::now() - start < std::chrono::milliseconds(3000)) {
    done = Get(job).tasks_done();
    if (done >= 3) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  EXPECT_GE(done, 3) << "the batch's first results were held back";
  EXPECT_LT(solvers_[0]->solves, 1 + 16) << "the whole first batch was solved already";
  v1::CancelJobRequest request;
  request.set_job_id(job);
  v1::JobStatus status;
  grpc::ClientContext ctx;
  ASSERT_TRUE(stub_->CancelJob(&ctx, request, &status).ok());
}

// A retryable failure in the middle of a batch is reported at once and the
// task requeued; the batch's other results are stored with the batch.
TEST_F(ServiceTest, ARetryableFailureInABatchIsRequeuedAndTheRestOfTheBatchIsStored) {
  StartServer();
  solvers_.push_back(std::make_unique<FakeSolver>(2));
  std::atomic<int> neighbors{0};
  std::atomic<int64_t> failed_task{0};
  solvers_.back()->hook = [&](const v1::Task& t) -> std::optional<absl::StatusOr<std::string>> {
    if (++neighbors == 3) {
      failed_task = t.task_id();
      return absl::UnavailableError("injected: solver restarted");
    }
    return std::nullopt;
  };
  StartWorkerWithSolver(solvers_.back().get(), /*max_tasks_per_lease=*/16);
  const std::string job = Submit(4);
  const v1::JobStatus done = WatchToEnd(job);
  EXPECT_EQ(done.state(), v1::JOB_STATE_DONE) << done.reason();
  EXPECT_EQ(done.tasks_done(), 21);
  EXPECT_EQ(solvers_.back()->solves, 22);  // the failed attempt and its retry
  EXPECT_NE(failed_task, 0);
}

// A result the coordinator cannot read, in a batch: refused alone, reported
// by the worker as a failure naming it, and the job fails with that reason.
TEST_F(ServiceTest, AnUnreadableResultInABatchFailsTheJobNamingIt) {
  StartServer();
  solvers_.push_back(std::make_unique<FakeSolver>(2));
  std::atomic<int> neighbors{0};
  solvers_.back()->hook = [&](const v1::Task&) -> std::optional<absl::StatusOr<std::string>> {
    if (++neighbors == 3) return std::string("not json");
    return std::nullopt;
  };
  StartWorkerWithSolver(solvers_.back().get(), /*max_tasks_per_lease=*/16);
  const std::string job = Submit(4);
  const v1::JobStatus end = WatchToEnd(job);
  EXPECT_EQ(end.state(), v1::JOB_STATE_FAILED);
  EXPECT_THAT(end.reason(), HasSubstr("result refused"));
  EXPECT_THAT(end.reason(), HasSubstr("result_json"));
  // The batch's readable results were stored before the failure was reported.
  EXPECT_GE(end.tasks_done(), 1 + 2);
}

// The worker service, recording every result document a worker sends in a
// CompleteTasks call; `without_field`: answers RegisterWorker as a
// coordinator before RegisterWorkerResponse.converged_results_without_solution.
class RecordingWorkerService : public v1::WorkerService::Service {
 public:
  RecordingWorkerService(server::Coordinator* coordinator, bool without_field)
      : impl_(coordinator), without_field_(without_field) {}
  grpc::Status RegisterWorker(grpc::ServerContext* c, const v1::RegisterWorkerRequest* q,
                              v1::RegisterWorkerResponse* r) override {
    grpc::Status s = impl_.RegisterWorker(c, q, r);
    if (without_field_) r->clear_converged_results_without_solution();
    return s;
  }
  grpc::Status LeaseTask(grpc::ServerContext* c, const v1::LeaseTaskRequest* q,
                         v1::LeaseTaskResponse* r) override {
    return impl_.LeaseTask(c, q, r);
  }
  grpc::Status Heartbeat(grpc::ServerContext* c, const v1::HeartbeatRequest* q,
                         v1::HeartbeatResponse* r) override {
    return impl_.Heartbeat(c, q, r);
  }
  grpc::Status CompleteTask(grpc::ServerContext* c, const v1::CompleteTaskRequest* q,
                            v1::CompleteTaskResponse* r) override {
    return impl_.CompleteTask(c, q, r);
  }
  grpc::Status CompleteTasks(grpc::ServerContext* c, const v1::CompleteTasksRequest* q,
                             v1::CompleteTasksResponse* r) override {
    {
      std::lock_guard<std::mutex> lock(mu_);
      for (const v1::TaskResult& result : q->results()) sent_[result.task_id()] = result.result_json();
    }
    return impl_.CompleteTasks(c, q, r);
  }
  grpc::Status FailTask(grpc::ServerContext* c, const v1::FailTaskRequest* q,
                        v1::FailTaskResponse* r) override {
    return impl_.FailTask(c, q, r);
  }
  std::map<int64_t, std::string> Sent() {
    std::lock_guard<std::mutex> lock(mu_);
    return sent_;
  }

 private:
  server::WorkerServiceImpl impl_;
  const bool without_field_;
  std::mutex mu_;
  std::map<int64_t, std::string> sent_;  // task id -> result_json
};

// A solver whose neighbor results carry a solution, as the core's do, and a
// summary with the reduction's fields (those of the real worker's results).
// The results of grid point 1's plus_h task do not converge.
class SolutionSolver : public FakeSolver {
 public:
  SolutionSolver() : FakeSolver(1) {
    hook = [](const v1::Task& task) -> std::optional<absl::StatusOr<std::string>> {
      const nlohmann::json payload = nlohmann::json::parse(task.payload_json());
      return nlohmann::json{{"converged", !Fails(payload)},
                            {"solution", {{"node_times_s", {0.0, 1.0}}, {"nodes", {{0.5, 1.5}}}}},
                            {"task", payload}}
          .dump();
    };
  }
  static bool Fails(const nlohmann::json& payload) {
    return payload.value("grid_index", -1) == 1 && payload.value("perturbation", "") == "plus_h";
  }
  std::optional<v1::ResultSummary> Summarize(const v1::Task& task,
                                             const std::string& result_json) override {
    if (task.kind() != v1::TASK_KIND_NEIGHBOR) return std::nullopt;
    const nlohmann::json doc = nlohmann::json::parse(result_json);
    v1::ResultSummary s;
    s.set_grid_index(doc["task"].value("grid_index", -1));
    s.set_perturbation(doc["task"].value("perturbation", ""));
    s.set_converged(doc.value("converged", false));
    s.set_termination(s.converged() ? "converged" : "max_iterations");
    s.set_iterations(3);
    s.mutable_reduction()->set_system("constant_weight");
    s.mutable_reduction()->set_cl0(0.5);
    return s;
  }
};

// A worker leaves a converged neighbor result's solution out of what it sends
// when the coordinator says it may (it stores it without: nothing reads those
// nodes); to a coordinator before that field it sends every result whole,
// and the coordinator stores a converged one without its solution all the
// same. A failed result goes and is stored whole: its nodes are its
// diagnostics.
TEST_F(ServiceTest, AConvergedResultsSolutionIsNeitherSentNorStoredAndAFailedOnesIs) {
  for (const bool old_coordinator : {false, true}) {
    SCOPED_TRACE(old_coordinator ? "a coordinator before the field" : "this coordinator");
    StartServer();
    RecordingWorkerService recording(server_->coordinator(), old_coordinator);
    grpc::ServerBuilder builder;
    int port = 0;
    builder.AddListeningPort("127.0.0.1:0", grpc::InsecureServerCredentials(), &port);
    builder.RegisterService(&recording);
    std::unique_ptr<grpc::Server> recording_server = builder.BuildAndStart();
    ASSERT_NE(recording_server, nullptr);
    address_ = "127.0.0.1:" + std::to_string(port);  // the worker's address
    SolutionSolver solver;
    StartWorkerWithSolver(&solver, /*max_tasks_per_lease=*/8);
    const std::string job = Submit(3);
    const v1::JobStatus end = WatchToEnd(job);
    // Grid point 1's plus_h did not converge: the fake reduction fails the job.
    EXPECT_EQ(end.state(), v1::JOB_STATE_FAILED) << end.reason();
    for (auto& w : workers_) w->Stop();
    for (auto& t : threads_) t.join();
    workers_.clear();
    threads_.clear();

    const std::map<int64_t, std::string> sent = recording.Sent();
    auto rows = server_->store()->GetSolutions(std::stoll(job));
    ASSERT_TRUE(rows.ok()) << rows.status();
    ASSERT_EQ(rows->size(), 16u);
    int converged = 0, failed = 0;
    for (const storage::SolutionRow& row : *rows) {
      auto task = server_->store()->GetTask(row.task_id);
      ASSERT_TRUE(task.ok());
      if (task->kind != storage::TaskKind::kNeighbor) continue;
      SCOPED_TRACE(absl::StrCat("grid point ", task->grid_index, ", ", task->perturbation));
      ASSERT_EQ(sent.count(row.task_id), 1u);
      const nlohmann::json sent_doc = nlohmann::json::parse(sent.at(row.task_id));
      const nlohmann::json stored = nlohmann::json::parse(row.solution.result_json);
      EXPECT_EQ(stored.value("task", nlohmann::json()), sent_doc.value("task", nlohmann::json()));
      if (row.solution.converged) {
        ++converged;
        EXPECT_EQ(sent_doc.contains("solution"), old_coordinator);
        EXPECT_FALSE(stored.contains("solution"));
      } else {
        ++failed;
        EXPECT_TRUE(sent_doc.contains("solution"));
        EXPECT_EQ(row.solution.result_json, sent.at(row.task_id));
      }
    }
    EXPECT_EQ(converged, 14);
    EXPECT_EQ(failed, 1);
    recording_server->Shutdown();
    server_->Shutdown();
    server_.reset();
  }
}

// A batching worker against a coordinator without CompleteTasks: its first
// batch call is answered UNIMPLEMENTED, and it reports each result by itself
// from then on; nothing is lost or solved twice.
TEST_F(ServiceTest, ABatchingWorkerFallsBackToOneResultPerCallForAnOlderCoordinator) {
  StartServer();
  OldWorkerService old_service(server_->coordinator());
  grpc::ServerBuilder builder;
  int old_port = 0;
  builder.AddListeningPort("127.0.0.1:0", grpc::InsecureServerCredentials(), &old_port);
  builder.RegisterService(&old_service);
  std::unique_ptr<grpc::Server> old_server = builder.BuildAndStart();
  ASSERT_NE(old_server, nullptr);
  ASSERT_GT(old_port, 0);
  address_ = "127.0.0.1:" + std::to_string(old_port);  // the workers' address
  StartWorkers(1, 2, /*lease_with_completion=*/true, /*max_tasks_per_lease=*/16);
  const std::string job = Submit(4);
  const v1::JobStatus done = WatchToEnd(job);
  EXPECT_EQ(done.state(), v1::JOB_STATE_DONE) << done.reason();
  EXPECT_EQ(done.tasks_done(), 21);
  EXPECT_EQ(solvers_[0]->solves, 21);
  for (auto& w : workers_) w->Stop();
  for (auto& t : threads_) t.join();
  // Counted once each call has returned (the job may be DONE before that).
  EXPECT_EQ(workers_[0]->tasks_completed(), 21);
  workers_.clear();
  threads_.clear();
  old_server->Shutdown();
}

TEST_F(ServiceTest, HealthServiceReportsServing) {
  StartServer();
  // grpc.health.v1.Health/Check with an empty HealthCheckRequest; the
  // response HealthCheckResponse{status: SERVING = 1} encodes as 08 01.
  auto channel = grpc::CreateChannel(address_, grpc::InsecureChannelCredentials());
  grpc::GenericStub generic(channel);
  grpc::ClientContext ctx;
  ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(10));
  grpc::CompletionQueue cq;
  grpc::ByteBuffer request, response;
  grpc::Slice empty("", 0);
  request = grpc::ByteBuffer(&empty, 1);
  auto call = generic.PrepareUnaryCall(&ctx, "/grpc.health.v1.Health/Check", request, &cq);
  call->StartCall();
  grpc::Status status;
  call->Finish(&response, &status, reinterpret_cast<void*>(1));
  void* tag = nullptr;
  bool ok = false;
  ASSERT_TRUE(cq.Next(&tag, &ok));
  ASSERT_TRUE(ok);
  ASSERT_TRUE(status.ok()) << status.error_message();
  std::vector<grpc::Slice> slices;
  ASSERT_TRUE(response.Dump(&slices).ok());
  std::string bytes;
  for (const auto& s : slices) bytes.append(reinterpret_cast<const char*>(s.begin()), s.size());
  EXPECT_EQ(bytes, std::string("\x08\x01", 2));
}

// The CLI against the live coordinator: the --json outputs a script reads.
TEST_F(ServiceTest, ClientCommandsPrintMachineReadableJson) {
  StartServer();
  StartWorkers(2, 2);
  setenv("GTGEN_COORDINATOR", address_.c_str(), 1);

  ::testing::internal::CaptureStdout();
  int rc = client::RunServiceCommand("submit", {"--aircraft", "f4", "--grid", "4", "--json"});
  const std::string submitted = ::testing::internal::GetCapturedStdout();
  ASSERT_EQ(rc, 0) << submitted;
  const std::string job = nlohmann::json::parse(submitted).at("job_id").get<std::string>();

  ::testing::internal::CaptureStdout();
  rc = client::RunServiceCommand("watch", {job});
  const std::string watched = ::testing::internal::GetCapturedStdout();
  EXPECT_EQ(rc, 0) << watched;
  EXPECT_THAT(watched, HasSubstr("DONE"));

  ::testing::internal::CaptureStdout();
  rc = client::RunServiceCommand("status", {job, "--json"});
  const nlohmann::json status = nlohmann::json::parse(::testing::internal::GetCapturedStdout());
  EXPECT_EQ(rc, 0);
  EXPECT_EQ(status["job_id"], job);
  EXPECT_EQ(status["state"], "DONE");
  EXPECT_EQ(status["tasks_total"], 21);
  EXPECT_EQ(status["tasks_done"], 21);
  EXPECT_EQ(status["tasks_failed"], 0);

  ::testing::internal::CaptureStdout();
  rc = client::RunServiceCommand("query", {job, "--energy-to-go", "25", "--json"});
  const nlohmann::json gains = nlohmann::json::parse(::testing::internal::GetCapturedStdout());
  EXPECT_EQ(rc, 0);
  EXPECT_EQ(gains["cl"], 50.0);
  for (const char* key : {"energy_ft", "energy_to_go_ft", "h_ft", "gamma_rad", "cl",
                          "dcl_dh_per_ft", "dcl_dgamma_per_rad", "agreement_digits_h",
                          "agreement_digits_gamma", "exact_dcl_dh_per_ft",
                          "exact_dcl_dgamma_per_rad"}) {
    EXPECT_TRUE(gains.contains(key)) << key;
  }

  ::testing::internal::CaptureStderr();
  rc = client::RunServiceCommand("query", {job, "--energy-to-go", "5000"});
  const std::string out_of_range = ::testing::internal::GetCapturedStderr();
  EXPECT_EQ(rc, cli::kExitNotFound);
  EXPECT_THAT(out_of_range, HasSubstr("OUT_OF_RANGE"));

  const std::string out = dir_.Path("table.json");
  rc = client::RunServiceCommand("export", {job, "--format", "json", "--out", out});
  EXPECT_EQ(rc, 0);
  std::ifstream file(out);
  const nlohmann::json table = nlohmann::json::parse(file);
  EXPECT_EQ(table["table"], "fake");

  ::testing::internal::CaptureStderr();
  rc = client::RunServiceCommand("status", {"12345"});
  const std::string missing = ::testing::internal::GetCapturedStderr();
  EXPECT_EQ(rc, cli::kExitNotFound);
  EXPECT_EQ(missing, "gtgen status: NOT_FOUND: job 12345 not found\n");

  ::testing::internal::CaptureStdout();
  rc = client::RunServiceCommand("jobs", {"--json"});
  const nlohmann::json jobs = nlohmann::json::parse(::testing::internal::GetCapturedStdout());
  EXPECT_EQ(rc, 0);
  EXPECT_EQ(jobs["jobs"].size(), 1u);
  unsetenv("GTGEN_COORDINATOR");
}

TEST_F(ServiceTest, ClientGivesUpOnAnUnreachableCoordinatorWithUnavailable) {
  ::testing::internal::CaptureStderr();
  const auto start = std::chrono::steady_clock::now();
  const int rc = client::RunServiceCommand("status", {"1", "--coordinator", "127.0.0.1:1"});
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  const std::string err = ::testing::internal::GetCapturedStderr();
  EXPECT_EQ(rc, cli::kExitUnreachable);
  EXPECT_THAT(err, HasSubstr("UNAVAILABLE"));
  // Within seconds, with the address tried and how to start a coordinator.
  EXPECT_LT(seconds, 5.0);
  EXPECT_THAT(err, HasSubstr("127.0.0.1:1"));
  EXPECT_THAT(err, HasSubstr("gtgen-coordinator --db"));
  EXPECT_THAT(err, HasSubstr("GTGEN_COORDINATOR"));
}

}  // namespace
}  // namespace gtgen
