// A worker that stops gives back what it has not started (issue 18): on
// Stop() the tasks of its leased batch that wait behind the running solve go
// back to the queue at once, not counted as attempts; the running solve is
// finished and reported; a draining coordinator leases nothing but still
// takes results. Coordinator in-process (FakeJobNumerics) on loopback.
#include <chrono>
#include <condition_variable>
#include <memory>
#include <mutex>
#include <string>
#include <thread>

#include <gtest/gtest.h>

#include "proto/transport.h"
#include "server/service.h"
#include "tests/faults/faults_testing.h"
#include "tests/testing/fake_job_numerics.h"
#include "worker/worker.h"

namespace gtgen::faults {
namespace {

constexpr int kGridPoints = 10;          // 50 neighbor tasks
constexpr int kBatch = 16;
constexpr auto kSolve = std::chrono::milliseconds(400);  // each neighbor solve
constexpr auto kPrompt = std::chrono::milliseconds(300);  // "at once": well under one solve

// FakeSolver's results; neighbor solves take kSolve, and the first one tells
// the test it has begun.
class SlowSolver : public FakeSolver {
 public:
  absl::StatusOr<std::string> Solve(const v1::Task& task, const v1::JobContext& context) override {
    if (task.kind() == v1::TASK_KIND_NEIGHBOR) {
      {
        std::lock_guard<std::mutex> lock(mu);
        ++neighbor_started;
      }
      cv.notify_all();
      std::this_thread::sleep_for(kSolve);
    }
    return FakeSolver::Solve(task, context);
  }
  std::mutex mu;
  std::condition_variable cv;
  int neighbor_started = 0;
};

class ShutdownTest : public ::testing::Test {
 protected:
  void SetUp() override {
    server::ServerConfig config;
    config.db_path = dir_.Path("gtgen.db");
    config.listen = "127.0.0.1:0";
    config.coordinator.lease_ms = 120000;  // an expiry cannot explain a requeue
    auto server = server::CoordinatorServer::Start(config, std::make_unique<testing::FakeJobNumerics>());
    ASSERT_TRUE(server.ok()) << server.status();
    server_ = std::move(*server);
    auto channel = proto::MakeClientChannel(server_->address(), proto::ClientTransportOptions());
    ASSERT_TRUE(channel.ok());
    channel_ = *channel;
    v1::SubmitJobRequest r;
    r.mutable_aircraft()->set_builtin_name("f4");
    r.mutable_options()->set_grid_points(kGridPoints);
    v1::SubmitJobResponse out;
    grpc::ClientContext c;
    SetDeadline(&c);
    ASSERT_TRUE(v1::GainTableService::NewStub(channel_)->SubmitJob(&c, r, &out).ok());
    job_ = out.job_id();
  }
  void TearDown() override {
    if (server_) server_->Shutdown();
  }
  v1::JobStatus Status() {
    v1::GetJobRequest r;
    r.set_job_id(job_);
    v1::JobStatus s;
    grpc::ClientContext c;
    SetDeadline(&c);
    EXPECT_TRUE(v1::GainTableService::NewStub(channel_)->GetJob(&c, r, &s).ok());
    return s;
  }
  worker::WorkerOptions Options() {
    worker::WorkerOptions o;
    o.max_tasks_per_lease = kBatch;
    o.release_on_stop = true;
    o.verbose = false;
    return o;
  }

  TempDir dir_;
  std::unique_ptr<server::CoordinatorServer> server_;
  std::shared_ptr<grpc::Channel> channel_;
  std::string job_;
};

TEST_F(ShutdownTest, AStoppedWorkerGivesBackItsUnstartedTasksAtOnceAndFinishesTheRunningOne) {
  SlowSolver solver;
  worker::Worker w(channel_, &solver, Options());
  std::thread run([&] { EXPECT_TRUE(w.Run().ok()); });
  {
    std::unique_lock<std::mutex> lock(solver.mu);
    ASSERT_TRUE(solver.cv.wait_for(lock, std::chrono::seconds(20),
                                   [&] { return solver.neighbor_started > 0; }));
  }
  const v1::JobStatus before = Status();
  ASSERT_GT(before.tasks_running(), 1) << "the worker should hold a batch";
  const auto stop_at = std::chrono::steady_clock::now();
  w.Stop();
  // The tasks waiting behind the running solve are back before it ends.
  EXPECT_TRUE(WaitUntil(kPrompt, [&] { return Status().tasks_running() == 1; }))
      << Status().tasks_running() << " leased " << kPrompt.count() << " ms after Stop()";
  run.join();
  EXPECT_GE(std::chrono::steady_clock::now() - stop_at, kSolve / 2);  // it finished the solve
  const v1::JobStatus after = Status();
  EXPECT_EQ(after.tasks_running(), 0);
  EXPECT_EQ(after.tasks_done(), before.tasks_done() + 1) << "the running solve is reported";
  EXPECT_EQ(solver.neighbor_started, 1);
  EXPECT_EQ(after.state(), v1::JOB_STATE_RUNNING);

  // Another worker finishes the job; no task needed more than one counted lease.
  FakeSolver fast;
  worker::Worker w2(channel_, &fast, Options());
  std::thread run2([&] { EXPECT_TRUE(w2.Run().ok()); });
  EXPECT_TRUE(WaitUntil(std::chrono::seconds(30),
                        [&] { return Status().state() == v1::JOB_STATE_DONE; }));
  w2.Stop();
  run2.join();
  auto solutions = server_->store()->GetSolutions(std::stoll(job_));
  ASSERT_TRUE(solutions.ok());
  EXPECT_EQ(static_cast<int>(solutions->size()), 1 + 5 * kGridPoints);
  for (const storage::SolutionRow& row : *solutions) {
    auto task = server_->store()->GetTask(row.task_id);
    ASSERT_TRUE(task.ok());
    EXPECT_EQ(task->attempts, 1) << "task " << row.task_id;
  }
  EXPECT_EQ(fast.solves.load() + solver.solves.load(), 1 + 5 * kGridPoints)
      << "each task solved once";
}

TEST_F(ShutdownTest, ADrainingCoordinatorLeasesNothingButTakesResults) {
  auto stub = v1::WorkerService::NewStub(channel_);
  v1::RegisterWorkerResponse reg;
  {
    grpc::ClientContext c;
    SetDeadline(&c);
    ASSERT_TRUE(stub->RegisterWorker(&c, v1::RegisterWorkerRequest(), &reg).ok());
  }
  v1::LeaseTaskRequest lease;
  lease.set_worker_id(reg.worker_id());
  lease.set_worker_secret(reg.worker_secret());
  v1::LeaseTaskResponse leased;
  {
    grpc::ClientContext c;
    SetDeadline(&c);
    ASSERT_TRUE(stub->LeaseTask(&c, lease, &leased).ok());
    ASSERT_TRUE(leased.has_task());
  }
  server_->coordinator()->BeginDrain();
  auto n = server_->store()->CountLeasedTasks();
  ASSERT_TRUE(n.ok());
  EXPECT_EQ(*n, 1);
  {
    grpc::ClientContext c;
    SetDeadline(&c);
    v1::LeaseTaskResponse none;
    const grpc::Status s = stub->LeaseTask(&c, lease, &none);
    EXPECT_EQ(s.error_code(), grpc::StatusCode::UNAVAILABLE) << s.error_message();
  }
  FakeSolver solver;
  v1::CompleteTaskRequest done;
  done.set_worker_id(reg.worker_id());
  done.set_worker_secret(reg.worker_secret());
  done.set_task_id(leased.task().task_id());
  done.set_attempt(leased.task().attempt());
  done.set_result_json(*solver.Solve(leased.task(), leased.task().context()));
  *done.mutable_lease_next() = lease;
  v1::CompleteTaskResponse reply;
  {
    grpc::ClientContext c;
    SetDeadline(&c);
    ASSERT_TRUE(stub->CompleteTask(&c, done, &reply).ok());
  }
  EXPECT_TRUE(reply.accepted());
  EXPECT_FALSE(reply.has_next_task()) << "nothing leased while draining";
  n = server_->store()->CountLeasedTasks();
  ASSERT_TRUE(n.ok());
  EXPECT_EQ(*n, 0);
}

}  // namespace
}  // namespace gtgen::faults
