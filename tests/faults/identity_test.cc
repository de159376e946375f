// Issue 19, item 2: worker identity.
//  - Separate credentials: with --worker-token-file the workers' token opens
//    WorkerService only and the clients' token (--token-file) the
//    GainTableService only; one token for both when only --token-file is given
//    (auth_test.cc).
//  - Each worker's calls are bound to the secret RegisterWorker issued it:
//    a caller holding the token but not worker-1's secret cannot fail,
//    complete, renew or lease as worker-1 (PERMISSION_DENIED, nothing changes).
//  - A result must fit the leased task: its attempt, grid index and
//    perturbation label (INVALID_ARGUMENT naming the field, nothing stored, the
//    lease kept; the right result is accepted afterwards).
//  - A worker whose token is refused (the coordinator restarted with another
//    one) stops with UNAUTHENTICATED (gtgen-worker exits 1) instead of
//    retrying for ever.
#include <gmock/gmock.h>
#include <grpcpp/grpcpp.h>
#include <gtest/gtest.h>

#include <chrono>
#include <future>
#include <nlohmann/json.hpp>
#include <thread>

#include "absl/strings/str_cat.h"
#include "core/result_json.h"
#include "proto/transport.h"
#include "server/core_job_numerics.h"
#include "server/service.h"
#include "tests/faults/faults_testing.h"
#include "tests/testing/fake_job_numerics.h"
#include "worker/worker.h"

namespace gtgen::faults {
namespace {

using ::testing::HasSubstr;

constexpr char kClientToken[] = "client-token-0123456789";
constexpr char kWorkerToken[] = "worker-token-9876543210";

class IdentityTest : public ::testing::Test {
 protected:
  void Start(bool separate_tokens, const std::string& listen = "127.0.0.1:0") {
    client_token_file_ = dir_.Write("client-token", std::string(kClientToken) + "\n");
    worker_token_file_ = dir_.Write("worker-token", std::string(kWorkerToken) + "\n");
    server::ServerConfig config;
    config.db_path = dir_.Path("gtgen.db");
    config.listen = listen;
    config.coordinator.lease_ms = 60000;
    config.coordinator.heartbeat_interval_ms = 200;
    config.coordinator.watch_poll_ms = 100;
    config.transport.token_file = client_token_file_;
    if (separate_tokens) config.transport.worker_token_file = worker_token_file_;
    auto server =
        server::CoordinatorServer::Start(config, std::make_unique<testing::FakeJobNumerics>());
    ASSERT_TRUE(server.ok()) << server.status();
    server_ = std::move(*server);
  }
  void TearDown() override {
    if (server_) server_->Shutdown();
  }

  std::shared_ptr<grpc::Channel> Channel(const std::string& token_file) {
    proto::ClientTransportOptions transport;
    transport.token_file = token_file;
    auto channel = proto::MakeClientChannel(server_->address(), transport);
    EXPECT_TRUE(channel.ok()) << channel.status();
    return *channel;
  }

  grpc::Status Submit(const std::string& token_file, int grid_points, std::string* job = nullptr) {
    v1::SubmitJobRequest r;
    r.mutable_aircraft()->set_builtin_name("f4");
    r.mutable_options()->set_grid_points(grid_points);
    v1::SubmitJobResponse out;
    grpc::ClientContext c;
    SetDeadline(&c);
    const grpc::Status s = v1::GainTableService::NewStub(Channel(token_file))->SubmitJob(&c, r, &out);
    if (job) *job = out.job_id();
    return s;
  }

  TempDir dir_;
  std::string client_token_file_, worker_token_file_;
  std::unique_ptr<server::CoordinatorServer> server_;
};

grpc::Status Complete(v1::WorkerService::Stub* stub, const std::string& worker_id,
                      const std::string& secret, int64_t task_id, int attempt,
                      const std::string& result, v1::CompleteTaskResponse* out) {
  v1::CompleteTaskRequest r;
  r.set_worker_id(worker_id);
  r.set_worker_secret(secret);
  r.set_task_id(task_id);
  r.set_attempt(attempt);
  r.set_result_json(result);
  r.set_wall_s(0.1);
  grpc::ClientContext c;
  SetDeadline(&c);
  return stub->CompleteTask(&c, r, out);
}

std::string NeighborResult(int grid_index, const std::string& perturbation) {
  return nlohmann::json{{"converged", true},
                        {"task", {{"grid_index", grid_index}, {"perturbation", perturbation}}}}
      .dump();
}

TEST_F(IdentityTest, ClientsAndWorkersHaveSeparateTokens) {
  Start(/*separate_tokens=*/true);
  auto as_client = Channel(client_token_file_);
  auto as_worker = Channel(worker_token_file_);
  // The clients' token opens the client service only.
  EXPECT_TRUE(Submit(client_token_file_, 2).ok());
  {
    v1::RegisterWorkerResponse out;
    grpc::ClientContext c;
    SetDeadline(&c);
    const grpc::Status s =
        v1::WorkerService::NewStub(as_client)->RegisterWorker(&c, v1::RegisterWorkerRequest(), &out);
    EXPECT_EQ(s.error_code(), grpc::StatusCode::UNAUTHENTICATED);
    EXPECT_THAT(s.error_message(), HasSubstr("--worker-token-file"));
  }
  // The workers' token opens the worker service only.
  const grpc::Status s = Submit(worker_token_file_, 2);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::UNAUTHENTICATED);
  EXPECT_THAT(s.error_message(), HasSubstr("--token-file"));
  EXPECT_EQ(DbFingerprint(dir_.Path("gtgen.db")).at("jobs"), 1);
  EXPECT_EQ(DbFingerprint(dir_.Path("gtgen.db")).at("workers"), 0);

  // A Worker with the workers' token finishes the job.
  FakeSolver solver;
  worker::WorkerOptions options;
  options.lease_wait_ms = 200;
  options.verbose = false;
  worker::Worker worker(as_worker, &solver, options);
  std::thread run([&] { EXPECT_TRUE(worker.Run().ok()); });
  v1::WatchJobRequest w;
  w.set_job_id("1");
  grpc::ClientContext c;
  SetDeadline(&c, 60000);
  auto reader = v1::GainTableService::NewStub(as_client)->WatchJob(&c, w);
  v1::JobStatus status, last;
  while (reader->Read(&status)) last = status;
  EXPECT_TRUE(reader->Finish().ok());
  worker.Stop();
  run.join();
  EXPECT_EQ(last.state(), v1::JOB_STATE_DONE) << last.reason();
}

TEST(IdentityConfigTest, TheSameTokenForClientsAndWorkersIsAStartupError) {
  TempDir dir;
  server::ServerConfig config;
  config.db_path = dir.Path("gtgen.db");
  config.listen = "127.0.0.1:0";
  config.transport.token_file = dir.Write("a", "same-token\n");
  config.transport.worker_token_file = dir.Write("b", "  same-token  \n");
  auto server =
      server::CoordinatorServer::Start(config, std::make_unique<testing::FakeJobNumerics>());
  ASSERT_FALSE(server.ok());
  EXPECT_EQ(server.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(std::string(server.status().message()), HasSubstr("--worker-token-file"));
  config.transport.worker_token_file = dir.Path("missing");
  server = server::CoordinatorServer::Start(config, std::make_unique<testing::FakeJobNumerics>());
  ASSERT_FALSE(server.ok());
  EXPECT_THAT(std::string(server.status().message()), HasSubstr("--worker-token-file"));
}

// The attack: with the one token, FailTask(worker_id="worker-1",
// permanent) from anyone failed worker-1's job, and a forged result went into
// the table.
TEST_F(IdentityTest, NoCallerSpeaksForAnotherWorker) {
  Start(/*separate_tokens=*/false);
  auto channel = Channel(client_token_file_);
  auto stub = v1::WorkerService::NewStub(channel);
  const v1::RegisterWorkerResponse legit = RegisterTestWorker(stub.get(), "legit");
  ASSERT_EQ(legit.worker_id(), "worker-1");
  EXPECT_EQ(legit.worker_secret().size(), 2u * server::kWorkerSecretBytes);
  ASSERT_TRUE(Submit(client_token_file_, 2).ok());
  const v1::LeaseTaskResponse leased = LeaseTestTasks(stub.get(), legit);
  ASSERT_TRUE(leased.has_task());
  const v1::Task& task = leased.task();
  // The intruder registers itself: it has a secret, but not worker-1's.
  const v1::RegisterWorkerResponse intruder = RegisterTestWorker(stub.get(), "intruder");
  ASSERT_NE(intruder.worker_secret(), legit.worker_secret());
  const auto before = DbFingerprint(dir_.Path("gtgen.db"));

  for (const std::string& secret :
       {std::string(), std::string("0123"), intruder.worker_secret(),
        legit.worker_secret().substr(0, legit.worker_secret().size() - 1) + "x"}) {
    SCOPED_TRACE("secret '" + secret + "'");
    {
      v1::FailTaskRequest r;
      r.set_worker_id("worker-1");
      r.set_worker_secret(secret);
      r.set_task_id(task.task_id());
      r.set_attempt(task.attempt());
      r.set_message("forged");
      r.set_permanent(true);
      v1::FailTaskResponse out;
      grpc::ClientContext c;
      SetDeadline(&c);
      const grpc::Status s = stub->FailTask(&c, r, &out);
      EXPECT_EQ(s.error_code(), grpc::StatusCode::PERMISSION_DENIED) << s.error_message();
      EXPECT_THAT(s.error_message(), HasSubstr("worker_secret"));
      EXPECT_THAT(s.error_message(), ::testing::Not(HasSubstr(legit.worker_secret())));
    }
    {
      v1::CompleteTaskResponse out;
      const grpc::Status s = Complete(stub.get(), "worker-1", secret, task.task_id(),
                                      task.attempt(), "{\"grid_points\": 2}", &out);
      EXPECT_EQ(s.error_code(), grpc::StatusCode::PERMISSION_DENIED) << s.error_message();
    }
    {
      v1::CompleteTasksRequest r;
      r.set_worker_id("worker-1");
      r.set_worker_secret(secret);
      v1::TaskResult* result = r.add_results();
      result->set_task_id(task.task_id());
      result->set_attempt(task.attempt());
      result->set_result_json("{\"grid_points\": 2}");
      v1::CompleteTasksResponse out;
      grpc::ClientContext c;
      SetDeadline(&c);
      EXPECT_EQ(stub->CompleteTasks(&c, r, &out).error_code(), grpc::StatusCode::PERMISSION_DENIED);
    }
    {
      v1::HeartbeatRequest r;
      r.set_worker_id("worker-1");
      r.set_worker_secret(secret);
      r.add_task_ids(task.task_id());
      v1::HeartbeatResponse out;
      grpc::ClientContext c;
      SetDeadline(&c);
      EXPECT_EQ(stub->Heartbeat(&c, r, &out).error_code(), grpc::StatusCode::PERMISSION_DENIED);
    }
    {
      v1::LeaseTaskRequest r;
      r.set_worker_id("worker-1");
      r.set_worker_secret(secret);
      v1::LeaseTaskResponse out;
      grpc::ClientContext c;
      SetDeadline(&c);
      EXPECT_EQ(stub->LeaseTask(&c, r, &out).error_code(), grpc::StatusCode::PERMISSION_DENIED);
    }
    EXPECT_EQ(DbFingerprint(dir_.Path("gtgen.db")), before);
  }
  auto job = server_->coordinator()->GetJob("1");
  ASSERT_TRUE(job.ok());
  EXPECT_EQ(job->state(), v1::JOB_STATE_RUNNING);
  auto stored = server_->store()->GetTask(task.task_id());
  ASSERT_TRUE(stored.ok());
  EXPECT_EQ(stored->lease_owner, "worker-1");
  EXPECT_EQ(stored->attempts, 1);
  // The real worker-1 still completes its task.
  v1::CompleteTaskResponse done;
  ASSERT_TRUE(Complete(stub.get(), "worker-1", legit.worker_secret(), task.task_id(),
                       task.attempt(), "{\"grid_points\": 2}", &done)
                  .ok());
  EXPECT_TRUE(done.accepted());
}

// A minus_h result for a plus_h task was accepted and failed the whole job
// at reduction; attempt 0 skipped the stale-attempt check.
TEST_F(IdentityTest, AResultThatDoesNotFitItsLeasedTaskIsRefusedNamingTheField) {
  Start(/*separate_tokens=*/false);
  auto stub = v1::WorkerService::NewStub(Channel(client_token_file_));
  const v1::RegisterWorkerResponse w = RegisterTestWorker(stub.get(), "w");
  std::string job;
  ASSERT_TRUE(Submit(client_token_file_, 2, &job).ok());
  const v1::LeaseTaskResponse nominal = LeaseTestTasks(stub.get(), w);
  ASSERT_TRUE(nominal.has_task());
  {
    v1::CompleteTaskResponse out;
    // attempt 0 of the nominal: refused, not taken as "any attempt".
    grpc::Status s = Complete(stub.get(), w.worker_id(), w.worker_secret(),
                              nominal.task().task_id(), 0, "{\"grid_points\": 2}", &out);
    EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << s.error_message();
    EXPECT_THAT(s.error_message(), HasSubstr("attempt=0"));
    ASSERT_TRUE(Complete(stub.get(), w.worker_id(), w.worker_secret(), nominal.task().task_id(),
                         nominal.task().attempt(), "{\"grid_points\": 2}", &out)
                    .ok());
  }
  const v1::LeaseTaskResponse leased = LeaseTestTasks(stub.get(), w, /*max_tasks=*/10);
  ASSERT_TRUE(leased.has_task());
  std::vector<v1::Task> tasks = {leased.task()};
  for (const v1::Task& t : leased.more_tasks()) tasks.push_back(t);
  ASSERT_GE(tasks.size(), 2u);
  const auto payload = [](const v1::Task& t) { return nlohmann::json::parse(t.payload_json()); };
  const v1::Task& task = tasks[0];
  const int grid = payload(task).at("grid_index").get<int>();
  const std::string perturbation = payload(task).at("perturbation").get<std::string>();
  const std::string other = perturbation == "minus_h" ? "plus_h" : "minus_h";
  const auto before = DbFingerprint(dir_.Path("gtgen.db"));

  struct Case {
    std::string name;
    int attempt;
    int result_grid;  // the labels of the result (and of its summary)
    std::string result_perturbation;
    std::string field;          // named in the error
    std::string summary_field;  // named in the error when sent with a summary
  };
  const std::vector<Case> cases = {
      {"other perturbation", task.attempt(), grid, other, "task.perturbation",
       "summary.perturbation"},
      {"other grid point", task.attempt(), grid + 1, perturbation, "task.grid_index",
       "summary.grid_index"},
      {"attempt 0", 0, grid, perturbation, "attempt=0", "attempt=0"},
      {"negative attempt", -3, grid, perturbation, "attempt=-3", "attempt=-3"},
      {"a later attempt", task.attempt() + 1, grid, perturbation, "attempt=2", "attempt=2"},
  };
  for (const Case& c : cases) {
    SCOPED_TRACE(c.name);
    const std::string result = NeighborResult(c.result_grid, c.result_perturbation);
    v1::CompleteTaskResponse out;
    const grpc::Status s = Complete(stub.get(), w.worker_id(), w.worker_secret(), task.task_id(),
                                    c.attempt, result, &out);
    EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << s.error_message();
    EXPECT_THAT(s.error_message(), HasSubstr(c.field));
    EXPECT_THAT(s.error_message(), HasSubstr(absl::StrCat("task ", task.task_id())));
    // The same in a batch: that result alone is refused.
    v1::CompleteTasksRequest batch;
    batch.set_worker_id(w.worker_id());
    batch.set_worker_secret(w.worker_secret());
    v1::TaskResult* r = batch.add_results();
    r->set_task_id(task.task_id());
    r->set_attempt(c.attempt);
    r->set_result_json(result);
    for (const bool summarized : {false, true}) {
      SCOPED_TRACE(summarized ? "with its summary" : "without a summary");
      if (summarized) {
        // The summary of the result's own labels: checked without the
        // result being read.
        r->mutable_summary()->set_grid_index(c.result_grid);
        r->mutable_summary()->set_perturbation(c.result_perturbation);
        r->mutable_summary()->set_converged(true);
        r->mutable_summary()->set_termination("converged");
      }
      v1::CompleteTasksResponse batch_out;
      grpc::ClientContext ctx;
      SetDeadline(&ctx);
      ASSERT_TRUE(stub->CompleteTasks(&ctx, batch, &batch_out).ok());
      ASSERT_EQ(batch_out.outcomes_size(), 1);
      EXPECT_FALSE(batch_out.outcomes(0).accepted());
      EXPECT_EQ(batch_out.outcomes(0).error_code(),
                static_cast<int>(grpc::StatusCode::INVALID_ARGUMENT));
      EXPECT_THAT(batch_out.outcomes(0).error_message(),
                  HasSubstr(summarized ? c.summary_field : c.field));
      EXPECT_THAT(batch_out.outcomes(0).error_message(),
                  HasSubstr(absl::StrCat("task ", task.task_id())));
      EXPECT_EQ(DbFingerprint(dir_.Path("gtgen.db")), before);
    }
  }
  {
    // A failure report of attempt 0 is refused as well.
    v1::FailTaskRequest r;
    r.set_worker_id(w.worker_id());
    r.set_worker_secret(w.worker_secret());
    r.set_task_id(task.task_id());
    r.set_message("x");
    v1::FailTaskResponse out;
    grpc::ClientContext c;
    SetDeadline(&c);
    const grpc::Status s = stub->FailTask(&c, r, &out);
    EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
    EXPECT_THAT(s.error_message(), HasSubstr("attempt=0"));
  }
  // Nothing was lost: the task is still leased to the worker, its attempt
  // unchanged, and the right results are accepted; the job runs on.
  auto stored = server_->store()->GetTask(task.task_id());
  ASSERT_TRUE(stored.ok());
  EXPECT_EQ(storage::TaskStateName(stored->state), std::string("LEASED"));
  EXPECT_EQ(stored->lease_owner, w.worker_id());
  EXPECT_EQ(stored->attempts, task.attempt());
  for (const v1::Task& t : tasks) {
    v1::CompleteTaskResponse out;
    const grpc::Status s =
        Complete(stub.get(), w.worker_id(), w.worker_secret(), t.task_id(), t.attempt(),
                 NeighborResult(payload(t).at("grid_index").get<int>(),
                                payload(t).at("perturbation").get<std::string>()),
                 &out);
    EXPECT_TRUE(s.ok()) << s.error_message();
    EXPECT_TRUE(out.accepted());
  }
  auto status = server_->coordinator()->GetJob(job);
  ASSERT_TRUE(status.ok());
  EXPECT_EQ(status->state(), v1::JOB_STATE_RUNNING);
  EXPECT_EQ(status->tasks_done(), 1 + static_cast<int>(tasks.size()));
}

// The production numerics read the label from the core's result document.
TEST(IdentityNumericsTest, CoreResultsOfAnotherTaskAreRefusedNamingTheField) {
  core::NeighborResult result;
  result.task.grid_index = 3;
  result.task.perturbation = core::Perturbation::kMinusH;
  result.solution.node_times_s = {0.0, 1.0};  // one arc of the constant-weight system
  result.solution.nodes.push_back(Eigen::VectorXd::Zero(6));
  const std::string json = core::ToJson(result).dump();
  storage::TaskRecord task;
  task.id = 7;
  task.kind = storage::TaskKind::kNeighbor;
  task.grid_index = 3;
  task.perturbation = "minus_h";
  server::CoreJobNumerics numerics;
  auto same = numerics.Summarize(task, json);
  ASSERT_TRUE(same.ok()) << same.status();
  task.perturbation = "plus_h";
  auto other = numerics.Summarize(task, json);
  EXPECT_EQ(other.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(std::string(other.status().message()), HasSubstr("task.perturbation='minus_h'"));
  task.perturbation = "minus_h";
  task.grid_index = 4;
  other = numerics.Summarize(task, json);
  EXPECT_EQ(other.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(std::string(other.status().message()), HasSubstr("task.grid_index=3"));
}

// A result stored with a summary that was not its own (the coordinator does
// not read a summarized result when it is stored): the reduction finds it and
// names the field.
TEST(IdentityNumericsTest, AStoredResultThatIsNotOfItsTaskIsFoundByTheReduction) {
  core::NeighborResult result;
  result.task.grid_index = 3;
  result.task.perturbation = core::Perturbation::kMinusH;
  result.report.termination = core::Termination::kConverged;
  storage::TaskRecord task;
  task.id = 7;
  task.job_id = 2;
  task.kind = storage::TaskKind::kNeighbor;
  task.grid_index = 3;
  task.perturbation = "minus_h";
  EXPECT_TRUE(server::CheckStoredNeighborResult(task, /*stored_converged=*/true, result).ok());
  struct Case {
    std::string name;
    storage::TaskRecord task;
    bool stored_converged;
    std::string field;
  };
  storage::TaskRecord other_grid = task, other_heading = task, other_perturbation = task;
  other_grid.grid_index = 4;
  other_heading.heading_index = 1;
  other_perturbation.perturbation = "plus_h";
  for (const Case& c : std::vector<Case>{
           {"grid point", other_grid, true, "task.grid_index=3"},
           {"heading", other_heading, true, "task.heading_index=0"},
           {"perturbation", other_perturbation, true, "task.perturbation='minus_h'"},
           {"convergence", task, false, "report.termination='converged'"}}) {
    SCOPED_TRACE(c.name);
    const absl::Status s = server::CheckStoredNeighborResult(c.task, c.stored_converged, result);
    EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument) << s;
    EXPECT_THAT(std::string(s.message()), HasSubstr(c.field));
    EXPECT_THAT(std::string(s.message()), HasSubstr("job 2, task 7: result_json"));
  }
}

// The token is rotated while a worker runs (the coordinator restarts with
// another one): the worker's calls are refused UNAUTHENTICATED, and it stops
// with that error instead of retrying its leases for ever.
TEST_F(IdentityTest, AWorkerWhoseTokenIsRefusedStopsWithTheError) {
  Start(/*separate_tokens=*/false);
  const std::string address = server_->address();
  FakeSolver solver;
  worker::WorkerOptions options;
  options.lease_wait_ms = 200;
  options.verbose = false;
  worker::Worker worker(Channel(client_token_file_), &solver, options);
  auto run = std::async(std::launch::async, [&] { return worker.Run(); });
  ASSERT_TRUE(WaitUntil(std::chrono::seconds(20), [&] { return !worker.worker_id().empty(); }));
  server_->Shutdown();
  server_.reset();
  // The same database and address, another token.
  const std::string rotated = dir_.Write("rotated", "rotated-token-000\n");
  server::ServerConfig config;
  config.db_path = dir_.Path("gtgen.db");
  config.listen = address;
  config.transport.token_file = rotated;
  auto server =
      server::CoordinatorServer::Start(config, std::make_unique<testing::FakeJobNumerics>());
  ASSERT_TRUE(server.ok()) << server.status();
  server_ = std::move(*server);
  if (run.wait_for(std::chrono::seconds(30)) != std::future_status::ready) {
    worker.Stop();
    run.wait();
    FAIL() << "the worker kept retrying with a refused token";
  }
  const absl::Status s = run.get();
  EXPECT_EQ(s.code(), absl::StatusCode::kUnauthenticated) << s;
  EXPECT_THAT(std::string(s.message()), HasSubstr("refused this worker's token"));
  EXPECT_THAT(std::string(s.message()), HasSubstr("--token-file"));
}

}  // namespace
}  // namespace gtgen::faults
