// --token-file: every call of both services must carry
// `authorization: Bearer <token>`. A missing or wrong token answers
// UNAUTHENTICATED and leaves the database as it was; the right token works
// for raw stubs, for the Worker and for the `gtgen` client commands; the
// standard health service stays open.
#include <gmock/gmock.h>
#include <grpcpp/generic/generic_stub.h>
#include <grpcpp/grpcpp.h>
#include <gtest/gtest.h>
#include <stdlib.h>

#include <condition_variable>
#include <mutex>
#include <thread>

#include "client/commands.h"
#include "proto/transport.h"
#include "server/service.h"
#include "tests/faults/faults_testing.h"
#include "tests/testing/fake_job_numerics.h"
#include "worker/worker.h"

namespace gtgen::faults {
namespace {

using ::testing::HasSubstr;

constexpr char kToken[] = "s3cret-token-0123456789";

class AuthTest : public ::testing::Test {
 protected:
  void SetUp() override {
    // Surrounding white space and the trailing newline are not part of the token.
    token_file_ = dir_.Write("token", std::string("  ") + kToken + "\n\n");
    wrong_file_ = dir_.Write("wrong", "not-the-token\n");
    server::ServerConfig config;
    config.db_path = dir_.Path("gtgen.db");
    config.listen = "127.0.0.1:0";
    config.coordinator.lease_ms = 2000;
    config.coordinator.heartbeat_interval_ms = 500;
    config.coordinator.reaper_interval_ms = 50;
    config.coordinator.watch_poll_ms = 100;
    config.transport.token_file = token_file_;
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

  TempDir dir_;
  std::string token_file_, wrong_file_;
  std::unique_ptr<server::CoordinatorServer> server_;
};

// Every RPC of both services, with the channel's credentials; returns codes.
std::vector<std::pair<std::string, grpc::StatusCode>> CallEverything(
    const std::shared_ptr<grpc::Channel>& channel) {
  auto client = v1::GainTableService::NewStub(channel);
  auto worker = v1::WorkerService::NewStub(channel);
  std::vector<std::pair<std::string, grpc::StatusCode>> codes;
  auto record = [&](const std::string& name, const grpc::Status& s) {
    codes.emplace_back(name, s.error_code());
  };
  {
    v1::SubmitJobRequest r;
    r.mutable_aircraft()->set_builtin_name("f4");
    r.mutable_options()->set_grid_points(2);
    v1::SubmitJobResponse out;
    grpc::ClientContext c;
    SetDeadline(&c);
    record("SubmitJob", client->SubmitJob(&c, r, &out));
  }
  {
    v1::GetJobRequest r;
    r.set_job_id("1");
    v1::JobStatus out;
    grpc::ClientContext c;
    SetDeadline(&c);
    record("GetJob", client->GetJob(&c, r, &out));
  }
  {
    v1::WatchJobRequest r;
    r.set_job_id("1");
    grpc::ClientContext c;
    SetDeadline(&c);
    auto reader = client->WatchJob(&c, r);
    v1::JobStatus out;
    while (reader->Read(&out)) {
    }
    record("WatchJob", reader->Finish());
  }
  {
    v1::CancelJobRequest r;
    r.set_job_id("1");
    v1::JobStatus out;
    grpc::ClientContext c;
    SetDeadline(&c);
    record("CancelJob", client->CancelJob(&c, r, &out));
  }
  {
    v1::ListJobsRequest r;
    v1::ListJobsResponse out;
    grpc::ClientContext c;
    SetDeadline(&c);
    record("ListJobs", client->ListJobs(&c, r, &out));
  }
  {
    v1::QueryGainsRequest r;
    r.set_job_id("1");
    r.set_energy_to_go_ft(10);
    v1::GainPoint out;
    grpc::ClientContext c;
    SetDeadline(&c);
    record("QueryGains", client->QueryGains(&c, r, &out));
  }
  {
    v1::ExportTableRequest r;
    r.set_job_id("1");
    r.set_format(v1::EXPORT_FORMAT_CSV);
    v1::ExportTableResponse out;
    grpc::ClientContext c;
    SetDeadline(&c);
    record("ExportTable", client->ExportTable(&c, r, &out));
  }
  {
    v1::RegisterWorkerRequest r;
    r.set_hostname("intruder");
    r.set_threads(1);
    v1::RegisterWorkerResponse out;
    grpc::ClientContext c;
    SetDeadline(&c);
    record("RegisterWorker", worker->RegisterWorker(&c, r, &out));
  }
  {
    v1::LeaseTaskRequest r;
    r.set_worker_id("worker-1");
    v1::LeaseTaskResponse out;
    grpc::ClientContext c;
    SetDeadline(&c);
    record("LeaseTask", worker->LeaseTask(&c, r, &out));
  }
  {
    v1::HeartbeatRequest r;
    r.set_worker_id("worker-1");
    r.add_task_ids(1);
    v1::HeartbeatResponse out;
    grpc::ClientContext c;
    SetDeadline(&c);
    record("Heartbeat", worker->Heartbeat(&c, r, &out));
  }
  {
    v1::CompleteTaskRequest r;
    r.set_worker_id("worker-1");
    r.set_task_id(1);
    r.set_attempt(1);
    r.set_result_json("{\"grid_points\": 2}");
    v1::CompleteTaskResponse out;
    grpc::ClientContext c;
    SetDeadline(&c);
    record("CompleteTask", worker->CompleteTask(&c, r, &out));
  }
  {
    v1::FailTaskRequest r;
    r.set_worker_id("worker-1");
    r.set_task_id(1);
    r.set_attempt(1);
    r.set_message("x");
    r.set_permanent(true);
    v1::FailTaskResponse out;
    grpc::ClientContext c;
    SetDeadline(&c);
    record("FailTask", worker->FailTask(&c, r, &out));
  }
  return codes;
}

TEST_F(AuthTest, MissingOrWrongTokenIsUnauthenticatedOnEveryCallAndChangesNothing) {
  // A job and a worker exist, so that the refused calls have something to change.
  auto good = Channel(token_file_);
  auto worker_stub = v1::WorkerService::NewStub(good);
  {
    v1::RegisterWorkerRequest r;
    r.set_hostname("legit");
    r.set_threads(1);
    v1::RegisterWorkerResponse out;
    grpc::ClientContext c;
    SetDeadline(&c);
    ASSERT_TRUE(worker_stub->RegisterWorker(&c, r, &out).ok());
    ASSERT_EQ(out.worker_id(), "worker-1");
  }
  {
    v1::SubmitJobRequest r;
    r.mutable_aircraft()->set_builtin_name("f4");
    r.mutable_options()->set_grid_points(2);
    v1::SubmitJobResponse out;
    grpc::ClientContext c;
    SetDeadline(&c);
    ASSERT_TRUE(v1::GainTableService::NewStub(good)->SubmitJob(&c, r, &out).ok());
    ASSERT_EQ(out.job_id(), "1");
  }
  const auto before = DbFingerprint(dir_.Path("gtgen.db"));
  ASSERT_EQ(before.at("jobs"), 1);
  ASSERT_EQ(before.at("workers"), 1);
  ASSERT_EQ(before.at("tasks"), 1);

  for (const std::string& file : {std::string(), wrong_file_}) {
    SCOPED_TRACE(file.empty() ? "no token" : "wrong token");
    const auto codes = CallEverything(Channel(file));
    ASSERT_EQ(codes.size(), 12u);
    for (const auto& [rpc, code] : codes) {
      EXPECT_EQ(code, grpc::StatusCode::UNAUTHENTICATED) << rpc;
    }
    EXPECT_EQ(DbFingerprint(dir_.Path("gtgen.db")), before);
  }
  // The nominal task is still queued, never leased: LeaseTask was refused.
  auto job = server_->coordinator()->GetJob("1");
  ASSERT_TRUE(job.ok());
  EXPECT_EQ(job->state(), v1::JOB_STATE_QUEUED);
  EXPECT_EQ(job->tasks_running(), 0);
}

TEST_F(AuthTest, WrongTokenMessagesSayWhatIsWrong) {
  auto check = [&](const std::shared_ptr<grpc::Channel>& channel, const std::string& expect) {
    v1::ListJobsResponse out;
    grpc::ClientContext c;
    SetDeadline(&c);
    const grpc::Status s =
        v1::GainTableService::NewStub(channel)->ListJobs(&c, v1::ListJobsRequest(), &out);
    EXPECT_EQ(s.error_code(), grpc::StatusCode::UNAUTHENTICATED);
    EXPECT_THAT(s.error_message(), HasSubstr(expect));
    // The message never echoes a token.
    EXPECT_THAT(s.error_message(), ::testing::Not(HasSubstr(kToken)));
  };
  check(Channel(""), "missing authorization");
  check(Channel(wrong_file_), "wrong bearer token");
  // A prefix of the right token, or the token without "Bearer ", is wrong too.
  for (const std::string& value :
       {std::string("Bearer s3cret"), std::string(kToken), std::string("Bearer ") + kToken + "x",
        std::string("bearer ") + kToken}) {
    auto stub = v1::GainTableService::NewStub(Channel(""));
    grpc::ClientContext c;
    SetDeadline(&c);
    c.AddMetadata("authorization", value);
    v1::ListJobsResponse out;
    EXPECT_EQ(stub->ListJobs(&c, v1::ListJobsRequest(), &out).error_code(),
              grpc::StatusCode::UNAUTHENTICATED)
        << value;
  }
}

TEST_F(AuthTest, RightTokenWorksForEveryCall) {
  const auto codes = CallEverything(Channel(token_file_));
  for (const auto& [rpc, code] : codes) {
    EXPECT_NE(code, grpc::StatusCode::UNAUTHENTICATED) << rpc;
  }
  // The same metadata set by hand is accepted as well.
  auto stub = v1::GainTableService::NewStub(Channel(""));
  grpc::ClientContext c;
  SetDeadline(&c);
  c.AddMetadata("authorization", std::string("Bearer ") + kToken);
  v1::ListJobsResponse out;
  EXPECT_TRUE(stub->ListJobs(&c, v1::ListJobsRequest(), &out).ok());
  EXPECT_EQ(out.jobs_size(), 1);  // the job CallEverything submitted
}

TEST_F(AuthTest, HealthServiceStaysOpenForProbes) {
  auto channel = Channel("");
  grpc::GenericStub generic(channel);
  // grpc.health.v1.Health/Check with an empty request (service "").
  grpc::ClientContext c;
  SetDeadline(&c);
  grpc::Slice empty("");  // an empty HealthCheckRequest: service ""
  grpc::ByteBuffer request(&empty, 1), response;
  grpc::Status status;
  std::mutex mu;
  std::condition_variable cv;
  bool done = false;
  generic.UnaryCall(&c, "/grpc.health.v1.Health/Check", grpc::StubOptions(), &request, &response,
                    [&](grpc::Status s) {
                      std::lock_guard<std::mutex> lock(mu);
                      status = s;
                      done = true;
                      cv.notify_all();
                    });
  std::unique_lock<std::mutex> lock(mu);
  cv.wait(lock, [&] { return done; });
  EXPECT_TRUE(status.ok()) << status.error_message();
}

TEST_F(AuthTest, WorkersWithTheTokenFinishAJobAndWithoutItCannotRegister) {
  FakeSolver solver;
  worker::WorkerOptions options;
  options.lease_wait_ms = 300;
  options.verbose = false;
  {
    worker::Worker intruder(Channel(wrong_file_), &solver, options);
    const absl::Status s = intruder.Run();
    EXPECT_EQ(s.code(), absl::StatusCode::kUnauthenticated) << s;
    EXPECT_EQ(DbFingerprint(dir_.Path("gtgen.db")).at("workers"), 0);
  }
  worker::Worker legit(Channel(token_file_), &solver, options);
  std::thread run([&] { EXPECT_TRUE(legit.Run().ok()); });
  auto stub = v1::GainTableService::NewStub(Channel(token_file_));
  v1::SubmitJobRequest r;
  r.mutable_aircraft()->set_builtin_name("f4");
  r.mutable_options()->set_grid_points(3);
  v1::SubmitJobResponse submitted;
  {
    grpc::ClientContext c;
    SetDeadline(&c);
    ASSERT_TRUE(stub->SubmitJob(&c, r, &submitted).ok());
  }
  v1::WatchJobRequest w;
  w.set_job_id(submitted.job_id());
  grpc::ClientContext c;
  SetDeadline(&c, 60000);
  auto reader = stub->WatchJob(&c, w);
  v1::JobStatus status, last;
  while (reader->Read(&status)) last = status;
  EXPECT_TRUE(reader->Finish().ok());
  legit.Stop();
  run.join();
  EXPECT_EQ(last.state(), v1::JOB_STATE_DONE);
  EXPECT_EQ(last.tasks_done(), 1 + 5 * 3);
  EXPECT_EQ(solver.solves.load(), 1 + 5 * 3);
}

TEST_F(AuthTest, ClientCommandsSendTheTokenFromTheFlagOrTheEnvironment) {
  const std::string address = server_->address();
  ::testing::internal::CaptureStderr();
  int rc = client::RunServiceCommand("jobs", {"--coordinator", address, "--json"});
  std::string err = ::testing::internal::GetCapturedStderr();
  EXPECT_EQ(rc, cli::kExitDenied);
  EXPECT_THAT(err, HasSubstr("gtgen jobs: UNAUTHENTICATED: missing authorization"));

  ::testing::internal::CaptureStderr();
  rc = client::RunServiceCommand(
      "submit", {"--coordinator", address, "--grid", "2", "--token-file", wrong_file_});
  err = ::testing::internal::GetCapturedStderr();
  EXPECT_EQ(rc, cli::kExitDenied);
  EXPECT_THAT(err, HasSubstr("gtgen submit: UNAUTHENTICATED"));
  EXPECT_EQ(DbFingerprint(dir_.Path("gtgen.db")).at("jobs"), 0);

  ::testing::internal::CaptureStdout();
  rc = client::RunServiceCommand(
      "submit", {"--coordinator", address, "--grid", "2", "--json", "--token-file", token_file_});
  std::string out = ::testing::internal::GetCapturedStdout();
  EXPECT_EQ(rc, 0);
  EXPECT_EQ(out, "{\"job_id\":\"1\"}\n");

  setenv("GTGEN_TOKEN_FILE", token_file_.c_str(), 1);
  ::testing::internal::CaptureStdout();
  rc = client::RunServiceCommand("status", {"1", "--coordinator", address, "--json"});
  out = ::testing::internal::GetCapturedStdout();
  unsetenv("GTGEN_TOKEN_FILE");
  EXPECT_EQ(rc, 0);
  EXPECT_THAT(out, HasSubstr("\"job_id\": \"1\""));

  ::testing::internal::CaptureStderr();
  rc = client::RunServiceCommand("jobs",
                                 {"--coordinator", address, "--token-file", dir_.Path("nope")});
  err = ::testing::internal::GetCapturedStderr();
  EXPECT_EQ(rc, cli::kExitNotFound);  // the file named by the flag does not exist
  EXPECT_THAT(err, HasSubstr("--token-file"));
}

TEST(AuthConfigTest, EmptyOrMissingTokenFileIsAStartupError) {
  TempDir dir;
  server::ServerConfig config;
  config.db_path = dir.Path("gtgen.db");
  config.listen = "127.0.0.1:0";
  config.transport.token_file = dir.Write("empty", " \n\t\n");
  auto server = server::CoordinatorServer::Start(config, std::make_unique<testing::FakeJobNumerics>());
  ASSERT_FALSE(server.ok());
  EXPECT_EQ(server.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(std::string(server.status().message()), HasSubstr("token is empty"));
  config.transport.token_file = dir.Path("missing");
  server = server::CoordinatorServer::Start(config, std::make_unique<testing::FakeJobNumerics>());
  ASSERT_FALSE(server.ok());
  EXPECT_THAT(std::string(server.status().message()), HasSubstr("--token-file"));
}

}  // namespace
}  // namespace gtgen::faults
