// Issue 19, items 4-7 (label faults). Each test names its item.
//  4. final_time_s bounded by what the aircraft can fly; a cancelled or lost
//     task stops its solve within a second of the worker learning it, and the
//     next queued job starts.
//  5. per-field string limits, per-method request limits, short quoting of
//     bad input; `gtgen jobs` survives huge stored failure messages.
//  6. perturbations below the noise floor refused; points whose one-sided
//     quotients agree to < 2 digits flagged.
//  7. a finished result survives a coordinator outage longer than the lease
//     without costing an attempt; WatchJob streams capped; strict job ids;
//     unparsable requests INVALID_ARGUMENT; reflection off by default; token
//     warnings.
#include <gmock/gmock.h>
#include <grpcpp/generic/generic_stub.h>
#include <grpcpp/grpcpp.h>
#include <gtest/gtest.h>
#include <sqlite3.h>
#include <sys/stat.h>

#include <chrono>
#include <future>
#include <mutex>
#include <nlohmann/json.hpp>
#include <thread>

#include "absl/strings/str_cat.h"
#include "core/aircraft.h"
#include "core/cancellation.h"
#include "core/final_time_bound.h"
#include "core/nominal_solve.h"
#include "core/perturbation_checks.h"
#include "core/problem_options.h"
#include "proto/transport.h"
#include "server/core_job_numerics.h"
#include "server/request_limits.h"
#include "server/service.h"
#include "tests/faults/faults_testing.h"
#include "tests/testing/fake_job_numerics.h"
#include "worker/core_solver.h"
#include "worker/worker.h"

namespace gtgen::faults {
namespace {

using ::testing::HasSubstr;
using ::testing::Not;
using Clock = std::chrono::steady_clock;

core::Aircraft F4() {
  auto a = core::Aircraft::Load("f4");
  EXPECT_TRUE(a.ok()) << a.status();
  return *a;
}

// An in-process coordinator over loopback gRPC.
class Service {
 public:
  explicit Service(std::unique_ptr<server::JobNumerics> numerics,
                   std::function<void(server::ServerConfig*)> configure = nullptr,
                   const std::string& listen = "127.0.0.1:0", const std::string& db = "") {
    config_.db_path = db.empty() ? dir_.Path("gtgen.db") : db;
    config_.listen = listen;
    config_.coordinator.lease_ms = 30000;
    config_.coordinator.heartbeat_interval_ms = 200;
    config_.coordinator.watch_poll_ms = 100;
    if (configure) configure(&config_);
    auto server = server::CoordinatorServer::Start(config_, std::move(numerics));
    EXPECT_TRUE(server.ok()) << server.status();
    if (server.ok()) server_ = std::move(*server);
    auto channel = proto::MakeClientChannel(server_->address(), {});
    EXPECT_TRUE(channel.ok()) << channel.status();
    channel_ = *channel;
    client_ = v1::GainTableService::NewStub(channel_);
    worker_ = v1::WorkerService::NewStub(channel_);
  }
  ~Service() {
    if (server_) server_->Shutdown();
  }
  server::CoordinatorServer* server() { return server_.get(); }
  const server::ServerConfig& config() const { return config_; }
  std::shared_ptr<grpc::Channel> channel() { return channel_; }
  v1::GainTableService::Stub* client() { return client_.get(); }
  v1::WorkerService::Stub* worker() { return worker_.get(); }
  const TempDir& dir() const { return dir_; }

  grpc::Status Submit(const v1::SubmitJobRequest& r, std::string* job_id = nullptr) {
    v1::SubmitJobResponse out;
    grpc::ClientContext c;
    SetDeadline(&c, 30000);
    const grpc::Status s = client_->SubmitJob(&c, r, &out);
    if (job_id) *job_id = out.job_id();
    return s;
  }
  v1::JobStatus Get(const std::string& job_id, grpc::Status* status = nullptr) {
    v1::GetJobRequest r;
    r.set_job_id(job_id);
    v1::JobStatus out;
    grpc::ClientContext c;
    SetDeadline(&c);
    const grpc::Status s = client_->GetJob(&c, r, &out);
    if (status) *status = s;
    return out;
  }
  grpc::Status Cancel(const std::string& job_id) {
    v1::CancelJobRequest r;
    r.set_job_id(job_id);
    v1::JobStatus out;
    grpc::ClientContext c;
    SetDeadline(&c);
    return client_->CancelJob(&c, r, &out);
  }
  v1::RegisterWorkerResponse Register(const std::string& host = "test-host") {
    return RegisterTestWorker(worker_.get(), host);
  }
  v1::LeaseTaskResponse Lease(const v1::RegisterWorkerResponse& w) {
    return LeaseTestTasks(worker_.get(), w);
  }

 private:
  TempDir dir_;
  server::ServerConfig config_;
  std::unique_ptr<server::CoordinatorServer> server_;
  std::shared_ptr<grpc::Channel> channel_;
  std::unique_ptr<v1::GainTableService::Stub> client_;
  std::unique_ptr<v1::WorkerService::Stub> worker_;
};

v1::SubmitJobRequest F4Job(int grid_points = 2) {
  v1::SubmitJobRequest r;
  r.mutable_aircraft()->set_builtin_name("f4");
  r.mutable_options()->set_grid_points(grid_points);
  return r;
}

// ---------------------------------------------------------------- item 4

TEST(FinalTimeBound, AboveTheMultipleOfTheEnergyClimbTimeIsRefusedNamingIt) {
  const core::Aircraft f4 = F4();
  const absl::StatusOr<double> climb_s = core::EnergyClimbTimeS(f4);
  ASSERT_TRUE(climb_s.ok()) << climb_s.status();
  const double max_s = core::kMaxFinalTimePerEnergyClimbTime * *climb_s;
  std::cerr << "  F-4 energy-climb time " << *climb_s << " s, final_time_s bound " << max_s
            << " s\n";
  // The default (auto) and the final time it chooses (497.2 s) are allowed.
  core::ProblemOptions o;
  EXPECT_TRUE(core::ValidateOptionsFor(f4, o).ok());
  o.final_time_s = 497.198;
  EXPECT_TRUE(core::ValidateOptionsFor(f4, o).ok()) << core::ValidateOptionsFor(f4, o);
  EXPECT_GT(max_s, 2 * 497.198);
  for (const double t : {1e4, 1e6, max_s * 1.001}) {
    o.final_time_s = t;
    const absl::Status s = core::ValidateOptionsFor(f4, o);
    EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument) << t;
    EXPECT_THAT(s.message(), HasSubstr("final_time_s"));
    EXPECT_THAT(s.message(), HasSubstr("kMaxFinalTimePerEnergyClimbTime"));
    EXPECT_THAT(s.message(), HasSubstr("energy-climb time"));
  }
  // Through the service: refused at submission, nothing stored.
  Service service(std::make_unique<server::CoreJobNumerics>());
  const auto before = DbFingerprint(service.config().db_path);
  v1::SubmitJobRequest r = F4Job(4);
  r.mutable_options()->set_final_time_s(1e6);
  const grpc::Status s = service.Submit(r);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_THAT(s.error_message(), HasSubstr("final_time_s"));
  EXPECT_EQ(DbFingerprint(service.config().db_path), before);
}

// The nominal solve of the default F-4 job, cancelled 0.5 s in, returns
// within a second of the cancel (it takes several seconds uncancelled).
TEST(Cancellation, ACancelledNominalSolveStopsWithinASecond) {
  const core::Aircraft f4 = F4();
  core::ProblemOptions o;
  o.grid_points = 8;
  core::Cancellation cancel;
  Clock::time_point cancelled_at;
  std::thread canceller([&] {
    std::this_thread::sleep_for(std::chrono::milliseconds(500));
    cancelled_at = Clock::now();
    cancel.Cancel();
  });
  const auto start = Clock::now();
  absl::StatusOr<core::NominalResult> nominal;
  {
    core::ScopedCancellation scope(&cancel);
    nominal = core::SolveNominal(f4, o);
  }
  const auto end = Clock::now();
  canceller.join();
  const double after_cancel_s = std::chrono::duration<double>(end - cancelled_at).count();
  std::cerr << "  solve returned " << std::chrono::duration<double>(end - start).count()
            << " s after its start, " << after_cancel_s << " s after the cancel: "
            << (nominal.ok() ? "OK" : nominal.status().ToString().substr(0, 200)) << "\n";
  EXPECT_FALSE(nominal.ok()) << "the solve ran to its end";
  EXPECT_LT(after_cancel_s, 1.0);
  EXPECT_THAT(nominal.status().ToString(), HasSubstr("cancel"));
}

// A solver that records when each solve ended.
class TimedSolver : public worker::TaskSolver {
 public:
  absl::StatusOr<std::string> Solve(const v1::Task& task, const v1::JobContext& context) override {
    {
      std::lock_guard<std::mutex> lock(mu);
      started[task.job_id()] = Clock::now();
    }
    absl::StatusOr<std::string> r = core_.Solve(task, context);
    std::lock_guard<std::mutex> lock(mu);
    ended[task.job_id()] = Clock::now();
    return r;
  }
  std::mutex mu;
  std::map<std::string, Clock::time_point> started, ended;

 private:
  worker::CoreSolver core_;
};

// `gtgen cancel` of a job whose nominal is being solved: the worker's solve
// stops within heartbeat + 1 s, it is counted as cancelled (not failed), and
// the next queued job's nominal starts at once.
TEST(Cancellation, CancelStopsTheWorkersSolveAndTheNextJobStarts) {
  Service service(std::make_unique<server::CoreJobNumerics>());
  TimedSolver solver;
  worker::WorkerOptions wo;
  wo.lease_wait_ms = 200;
  auto worker = std::make_unique<worker::Worker>(service.channel(), &solver, wo);
  std::thread run([&] { EXPECT_TRUE(worker->Run().ok()); });
  std::string first, second;
  ASSERT_TRUE(service.Submit(F4Job(8), &first).ok());
  v1::SubmitJobRequest next = F4Job(2);
  next.mutable_options()->set_reuse_nominal(false);  // does not wait for the first's nominal
  ASSERT_TRUE(service.Submit(next, &second).ok());
  ASSERT_TRUE(WaitUntil(std::chrono::seconds(20), [&] {
    std::lock_guard<std::mutex> lock(solver.mu);
    return solver.started.count(first) > 0;
  }));
  std::this_thread::sleep_for(std::chrono::milliseconds(500));
  {
    std::lock_guard<std::mutex> lock(solver.mu);
    ASSERT_EQ(solver.ended.count(first), 0u) << "the nominal ended before the cancel";
  }
  const auto cancelled_at = Clock::now();
  ASSERT_TRUE(service.Cancel(first).ok());
  ASSERT_TRUE(WaitUntil(std::chrono::seconds(30), [&] {
    std::lock_guard<std::mutex> lock(solver.mu);
    return solver.started.count(second) > 0;
  }));
  double stop_s, next_s;
  {
    std::lock_guard<std::mutex> lock(solver.mu);
    stop_s = std::chrono::duration<double>(solver.ended[first] - cancelled_at).count();
    next_s = std::chrono::duration<double>(solver.started[second] - cancelled_at).count();
  }
  std::cerr << "  cancelled solve stopped " << stop_s << " s after the cancel; next job's "
            << "nominal started after " << next_s << " s\n";
  const double heartbeat_s = service.config().coordinator.heartbeat_interval_ms / 1000.0;
  EXPECT_LT(stop_s, heartbeat_s + 1.0);
  EXPECT_LT(next_s, heartbeat_s + 1.5);
  EXPECT_TRUE(WaitUntil(std::chrono::seconds(5), [&] { return worker->tasks_cancelled() == 1; }));
  EXPECT_EQ(worker->tasks_failed(), 0);
  EXPECT_EQ(service.Get(first).state(), v1::JOB_STATE_CANCELLED);
  service.Cancel(second);
  worker->Stop();
  run.join();
}

// ---------------------------------------------------------------- item 5

TEST(StringLimits, OversizedOrBinaryFieldsAreRefusedNamingTheFieldAndQuotedShortly) {
  Service service(std::make_unique<testing::FakeJobNumerics>());
  // Hostname: too long, and with a NUL byte.
  for (const std::string& host : {std::string(300, 'h'), std::string("host\0name", 9)}) {
    v1::RegisterWorkerRequest r;
    r.set_hostname(host);
    v1::RegisterWorkerResponse out;
    grpc::ClientContext c;
    SetDeadline(&c);
    const grpc::Status s = service.worker()->RegisterWorker(&c, r, &out);
    EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
    EXPECT_THAT(s.error_message(), HasSubstr("hostname"));
    EXPECT_EQ(s.error_message().find('\0'), std::string::npos);
  }
  std::string job;
  ASSERT_TRUE(service.Submit(F4Job(2), &job).ok());
  const v1::RegisterWorkerResponse w = service.Register();
  const v1::LeaseTaskResponse lease = service.Lease(w);
  ASSERT_TRUE(lease.has_task());
  const auto before = DbFingerprint(service.config().db_path);
  // A FailTask message over 4 KiB, and one with a NUL byte.
  for (const std::string& message :
       {std::string(server::kMaxFailMessageBytes + 1, 'm'), std::string("bad\0news", 8)}) {
    v1::FailTaskRequest r;
    r.set_worker_id(w.worker_id());
    r.set_worker_secret(w.worker_secret());
    r.set_task_id(lease.task().task_id());
    r.set_attempt(lease.task().attempt());
    r.set_message(message);
    r.set_permanent(true);
    v1::FailTaskResponse out;
    grpc::ClientContext c;
    SetDeadline(&c);
    const grpc::Status s = service.worker()->FailTask(&c, r, &out);
    EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
    EXPECT_THAT(s.error_message(), HasSubstr("message"));
  }
  // A nominal result padded past its limit.
  {
    v1::CompleteTaskRequest r;
    r.set_worker_id(w.worker_id());
    r.set_worker_secret(w.worker_secret());
    r.set_task_id(lease.task().task_id());
    r.set_attempt(lease.task().attempt());
    r.set_result_json(std::string(server::kMaxNominalResultBytes + 1, ' ') + "{\"grid_points\": 2}");
    v1::CompleteTaskResponse out;
    grpc::ClientContext c;
    SetDeadline(&c, 30000);
    const grpc::Status s = service.worker()->CompleteTask(&c, r, &out);
    EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
    EXPECT_THAT(s.error_message(), HasSubstr("result_json"));
  }
  EXPECT_EQ(DbFingerprint(service.config().db_path), before);
  EXPECT_EQ(service.Get(job).state(), v1::JOB_STATE_RUNNING);
  // An 8 KB job id with NUL bytes: NOT_FOUND quoting a short prefix, no NUL.
  std::string id = std::string("1\0", 2) + std::string(8 << 10, '7');
  grpc::Status s;
  service.Get(id, &s);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::NOT_FOUND);
  EXPECT_LT(s.error_message().size(), 200u) << s.error_message().substr(0, 300);
  EXPECT_EQ(s.error_message().find('\0'), std::string::npos);
  EXPECT_THAT(s.error_message(), HasSubstr("\\x00"));
  // A forged worker id of 1 MB is refused naming the field.
  {
    v1::HeartbeatRequest r;
    r.set_worker_id(std::string(1 << 20, 'w'));
    v1::HeartbeatResponse out;
    grpc::ClientContext c;
    SetDeadline(&c);
    const grpc::Status h = service.worker()->Heartbeat(&c, r, &out);
    EXPECT_NE(h.error_code(), grpc::StatusCode::OK);
    EXPECT_LT(h.error_message().size(), 200u);
  }
}

TEST(MessageLimits, EachMethodRefusesARequestAboveItsLimit) {
  Service service(std::make_unique<testing::FakeJobNumerics>());
  // A 1 MiB job id: over GetJob's 64 KiB.
  {
    grpc::Status s;
    service.Get(std::string(1 << 20, '9'), &s);
    EXPECT_EQ(s.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED);
    EXPECT_THAT(s.error_message(), HasSubstr("GetJob"));
    EXPECT_THAT(s.error_message(), HasSubstr(std::to_string(server::kMaxSmallRequestBytes)));
  }
  // 100 MiB: over the server's receive limit, refused by gRPC before parsing.
  {
    grpc::ChannelArguments args = BigMessages();
    auto channel = grpc::CreateCustomChannel(service.server()->address(),
                                             grpc::InsecureChannelCredentials(), args);
    auto stub = v1::GainTableService::NewStub(channel);
    v1::CancelJobRequest r;
    r.set_job_id(std::string(100 << 20, '9'));
    v1::JobStatus out;
    grpc::ClientContext c;
    SetDeadline(&c, 30000);
    EXPECT_EQ(stub->CancelJob(&c, r, &out).error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED);
  }
  // The coordinator still serves.
  EXPECT_TRUE(service.Submit(F4Job(2)).ok());
}

// Twelve 22 MiB failure reasons stored (by a coordinator before these
// limits): `gtgen jobs` (ListJobs) still answers, each reason cut.
TEST(MessageLimits, ListJobsSurvivesHugeStoredFailureReasons) {
  Service service(std::make_unique<testing::FakeJobNumerics>());
  for (int i = 0; i < 12; ++i) ASSERT_TRUE(service.Submit(F4Job(2)).ok());
  {
    sqlite3* db = nullptr;
    ASSERT_EQ(sqlite3_open(service.config().db_path.c_str(), &db), SQLITE_OK);
    sqlite3_busy_timeout(db, 10000);
    sqlite3_stmt* st = nullptr;
    ASSERT_EQ(sqlite3_prepare_v2(db, "UPDATE jobs SET state = 'FAILED', reason = ?", -1, &st,
                                 nullptr),
              SQLITE_OK);
    const std::string huge(22u << 20, 'r');
    sqlite3_bind_text(st, 1, huge.data(), static_cast<int>(huge.size()), SQLITE_TRANSIENT);
    EXPECT_EQ(sqlite3_step(st), SQLITE_DONE) << sqlite3_errmsg(db);
    sqlite3_finalize(st);
    sqlite3_close(db);
  }
  v1::ListJobsResponse out;
  grpc::ClientContext c;
  SetDeadline(&c, 60000);
  const grpc::Status s = service.client()->ListJobs(&c, v1::ListJobsRequest(), &out);
  ASSERT_TRUE(s.ok()) << s.error_code() << ": " << s.error_message().substr(0, 200);
  ASSERT_EQ(out.jobs_size(), 12);
  EXPECT_LT(out.ByteSizeLong(), size_t{1} << 20);
  EXPECT_THAT(out.jobs(0).reason(), HasSubstr(absl::StrCat("(", 22u << 20, " bytes)")));
}

// ---------------------------------------------------------------- item 6

TEST(PerturbationFloor, PerturbationsBelowTheNoiseFloorAreRefusedNamingIt) {
  const core::Aircraft f4 = F4();
  const auto floor = core::PerturbationNoiseFloorFor(f4);
  ASSERT_TRUE(floor.ok()) << floor.status();
  std::cerr << "  F-4 noise floors: delta_h_ft " << floor->delta_h_ft << ", delta_gamma_rad "
            << floor->delta_gamma_rad << ", delta_psi_rad " << floor->delta_psi_rad << "\n";
  core::ProblemOptions o;
  EXPECT_TRUE(core::ValidateOptionsFor(f4, o).ok());  // the defaults
  o.delta_h_ft = 5e-5;  // the smallest step docs/accuracy.md measured (5.75 digits)
  EXPECT_TRUE(core::ValidateOptionsFor(f4, o).ok());
  Service service(std::make_unique<server::CoreJobNumerics>());
  const auto before = DbFingerprint(service.config().db_path);
  struct Case {
    std::function<void(v1::ProblemOptions*)> set;
    const char* field;
  };
  const Case cases[] = {
      {[](v1::ProblemOptions* p) { p->set_delta_h_ft(5e-324); }, "delta_h_ft"},
      {[](v1::ProblemOptions* p) { p->set_delta_h_ft(1e-12); }, "delta_h_ft"},
      {[](v1::ProblemOptions* p) { p->set_delta_gamma_rad(1e-15); }, "delta_gamma_rad"},
      {[](v1::ProblemOptions* p) {
         p->add_heading_to_go_deg(0);
         p->add_heading_to_go_deg(10);
         p->set_delta_psi_rad(1e-16);
       },
       "delta_psi_rad"},
  };
  for (const Case& c : cases) {
    v1::SubmitJobRequest r = F4Job(4);
    c.set(r.mutable_options());
    const grpc::Status s = service.Submit(r);
    EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << c.field;
    EXPECT_THAT(s.error_message(), HasSubstr(c.field));
    EXPECT_THAT(s.error_message(), HasSubstr("noise floor"));
  }
  EXPECT_EQ(DbFingerprint(service.config().db_path), before);
}

TEST(PerturbationFloor, PointsWhoseQuotientsAgreeToFewerThanTwoDigitsAreFlagged) {
  std::vector<core::GridPoint> points(4);
  for (int k = 0; k < 4; ++k) {
    points[k].index = k;
    points[k].energy_to_go_ft = 100.0 * (k + 1);
    points[k].agreement_digits_h = 5.0;
    points[k].agreement_digits_gamma = 6.0;
  }
  EXPECT_TRUE(core::LowAgreementPoints(points).is_null());  // none flagged: no key
  points[1].agreement_digits_h = 1.9;
  points[3].agreement_digits_gamma = 0.0;
  points[2].agreement_digits_h = core::kMinAgreementDigits;  // exactly 2: not flagged
  const nlohmann::json low = core::LowAgreementPoints(points);
  ASSERT_FALSE(low.is_null());
  EXPECT_EQ(low.at("count"), 2);
  EXPECT_EQ(low.at("min_digits"), core::kMinAgreementDigits);
  EXPECT_EQ(low.at("points")[0].at("grid_index"), 1);
  EXPECT_EQ(low.at("points")[0].at("perturbation"), "h");
  EXPECT_EQ(low.at("points")[1].at("grid_index"), 3);
  EXPECT_EQ(low.at("points")[1].at("perturbation"), "gamma");
  std::vector<core::LatticePoint> lattice(1);
  lattice[0].agreement_digits_h = 3.0;
  lattice[0].agreement_digits_gamma = std::numeric_limits<double>::quiet_NaN();  // n/a
  lattice[0].agreement_digits_psi = 1.0;
  const nlohmann::json low3 = core::LowAgreementPoints(lattice);
  ASSERT_FALSE(low3.is_null());
  EXPECT_EQ(low3.at("count"), 1);
  EXPECT_EQ(low3.at("points")[0].at("perturbation"), "psi");
}

// ---------------------------------------------------------------- item 7

// Solves instantly, but the first nominal result is held until released.
class HeldSolver : public FakeSolver {
 public:
  absl::StatusOr<std::string> Solve(const v1::Task& task, const v1::JobContext& context) override {
    if (task.kind() == v1::TASK_KIND_NOMINAL && !held_.exchange(true)) {
      solving.set_value();
      release_future.wait();
    }
    return FakeSolver::Solve(task, context);
  }
  std::promise<void> solving, release;
  std::shared_future<void> release_future = release.get_future().share();

 private:
  std::atomic<bool> held_{false};
};

// The coordinator is down for longer than the lease while a worker holds a
// finished nominal: the result is accepted after the restart and the task
// keeps its one attempt (max_attempts = 1 would fail the job otherwise).
TEST(Outage, AFinishedResultOutlivesACoordinatorOutageLongerThanTheLease) {
  TempDir dir;
  const std::string db = dir.Path("gtgen.db");
  auto configure = [](server::ServerConfig* c) {
    c->coordinator.lease_ms = 1500;
    c->coordinator.heartbeat_interval_ms = 200;
    c->coordinator.max_attempts = 1;
  };
  auto service =
      std::make_unique<Service>(std::make_unique<testing::FakeJobNumerics>(), configure,
                                "127.0.0.1:0", db);
  const std::string address = service->server()->address();
  std::string job;
  ASSERT_TRUE(service->Submit(F4Job(2), &job).ok());
  HeldSolver solver;
  auto channel = proto::MakeClientChannel(address, {});
  ASSERT_TRUE(channel.ok());
  worker::WorkerOptions wo;
  wo.lease_wait_ms = 200;
  worker::Worker worker(*channel, &solver, wo);
  std::thread run([&] { EXPECT_TRUE(worker.Run().ok()); });
  ASSERT_EQ(solver.solving.get_future().wait_for(std::chrono::seconds(10)),
            std::future_status::ready);
  service.reset();  // the coordinator goes away
  solver.release.set_value();  // the result is finished during the outage
  std::this_thread::sleep_for(std::chrono::milliseconds(4000));  // 2.7 leases
  service = std::make_unique<Service>(std::make_unique<testing::FakeJobNumerics>(), configure,
                                      address, db);
  EXPECT_TRUE(WaitUntil(std::chrono::seconds(30), [&] {
    return service->Get(job).state() == v1::JOB_STATE_DONE;
  })) << v1::JobState_Name(service->Get(job).state()) << ": " << service->Get(job).reason();
  EXPECT_EQ(solver.solves.load(), 1 + 5 * 2) << "the nominal was solved twice";
  worker.Stop();
  run.join();
}

TEST(WatchStreams, StreamsBeyondTheCapAreRefusedWithResourceExhausted) {
  Service service(std::make_unique<testing::FakeJobNumerics>(),
                  [](server::ServerConfig* c) { c->max_watch_streams = 3; });
  std::string job;
  ASSERT_TRUE(service.Submit(F4Job(2), &job).ok());  // no worker: it stays QUEUED
  struct Watch {
    grpc::ClientContext ctx;
    std::unique_ptr<grpc::ClientReader<v1::JobStatus>> reader;
  };
  auto open = [&](Watch* w) {
    v1::WatchJobRequest r;
    r.set_job_id(job);
    SetDeadline(&w->ctx, 10000);  // a stream the cap should have refused ends anyway
    w->reader = service.client()->WatchJob(&w->ctx, r);
    v1::JobStatus first;
    return w->reader->Read(&first);
  };
  std::vector<std::unique_ptr<Watch>> watches;
  for (int i = 0; i < 3; ++i) {
    watches.push_back(std::make_unique<Watch>());
    ASSERT_TRUE(open(watches.back().get())) << "stream " << i;
  }
  {
    Watch extra;
    EXPECT_FALSE(open(&extra));
    const grpc::Status s = extra.reader->Finish();
    EXPECT_EQ(s.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED);
    EXPECT_THAT(s.error_message(), HasSubstr("--max-watches"));
  }
  // Closing one frees its slot.
  watches[0]->ctx.TryCancel();
  watches[0]->reader->Finish();
  watches.erase(watches.begin());
  EXPECT_TRUE(WaitUntil(std::chrono::seconds(5), [&] {
    Watch again;
    const bool ok = open(&again);
    again.ctx.TryCancel();
    again.reader->Finish();
    return ok;
  }));
  for (auto& w : watches) {
    w->ctx.TryCancel();
    w->reader->Finish();
  }
}

TEST(JobIds, OnlyTheCanonicalSpellingResolves) {
  Service service(std::make_unique<testing::FakeJobNumerics>());
  std::string job;
  ASSERT_TRUE(service.Submit(F4Job(2), &job).ok());
  ASSERT_EQ(job, "1");
  grpc::Status s;
  service.Get("1", &s);
  EXPECT_TRUE(s.ok());
  for (const std::string& id : {std::string(" 1"), std::string("+1"), std::string("01"),
                                std::string("1 "), std::string("1\0", 2), std::string("0x1"),
                                std::string("-1"), std::string("99999999999999999999")}) {
    service.Get(id, &s);
    EXPECT_EQ(s.error_code(), grpc::StatusCode::NOT_FOUND) << "'" << id << "'";
    EXPECT_EQ(service.Cancel(id).error_code(), grpc::StatusCode::NOT_FOUND) << "'" << id << "'";
  }
  EXPECT_EQ(service.Get("1").state(), v1::JOB_STATE_QUEUED);  // not cancelled by an alias
}

// One unary call of raw bytes.
grpc::Status RawUnary(std::shared_ptr<grpc::Channel> channel, const std::string& method,
                      const std::string& bytes) {
  grpc::GenericStub stub(channel);
  grpc::CompletionQueue cq;
  grpc::ClientContext ctx;
  SetDeadline(&ctx);
  grpc::Slice slice(bytes);
  grpc::ByteBuffer request(&slice, 1), response;
  auto call = stub.PrepareUnaryCall(&ctx, method, request, &cq);
  call->StartCall();
  grpc::Status status;
  call->Finish(&response, &status, reinterpret_cast<void*>(1));
  void* tag = nullptr;
  bool ok = false;
  cq.Next(&tag, &ok);
  cq.Shutdown();
  while (cq.Next(&tag, &ok)) {
  }
  return status;
}

// One message on a bidirectional stream (reflection), the status at its end.
grpc::Status RawBidiOnce(std::shared_ptr<grpc::Channel> channel, const std::string& method,
                         const std::string& bytes, bool* got_reply) {
  grpc::GenericStub stub(channel);
  grpc::CompletionQueue cq;
  grpc::ClientContext ctx;
  SetDeadline(&ctx);
  void* tag = nullptr;
  bool ok = false;
  auto call = stub.PrepareCall(&ctx, method, &cq);
  call->StartCall(reinterpret_cast<void*>(1));
  cq.Next(&tag, &ok);
  grpc::Slice slice(bytes);
  grpc::ByteBuffer request(&slice, 1), response;
  call->Write(request, reinterpret_cast<void*>(2));
  cq.Next(&tag, &ok);
  call->WritesDone(reinterpret_cast<void*>(3));
  cq.Next(&tag, &ok);
  call->Read(&response, reinterpret_cast<void*>(4));
  cq.Next(&tag, &ok);
  *got_reply = ok;
  grpc::Status status;
  call->Finish(&status, reinterpret_cast<void*>(5));
  cq.Next(&tag, &ok);
  cq.Shutdown();
  while (cq.Next(&tag, &ok)) {
  }
  return status;
}

TEST(GarbageRequests, AreInvalidArgumentWithAMessage) {
  Service service(std::make_unique<testing::FakeJobNumerics>());
  const std::string garbage("\xff\xff\xff\xff\xff\xff\xff\xff\xff\xff\x01", 11);
  for (const char* method : {"/gtgen.v1.GainTableService/GetJob",
                             "/gtgen.v1.GainTableService/SubmitJob",
                             "/gtgen.v1.WorkerService/RegisterWorker",
                             "/gtgen.v1.WorkerService/CompleteTask"}) {
    const grpc::Status s = RawUnary(service.channel(), method, garbage);
    EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << method;
    EXPECT_THAT(s.error_message(), HasSubstr("not a valid protobuf message")) << method;
  }
  // A well-formed empty request still gets its own answer.
  EXPECT_EQ(RawUnary(service.channel(), "/gtgen.v1.GainTableService/GetJob", "").error_code(),
            grpc::StatusCode::NOT_FOUND);
  // Nothing was registered by the garbage.
  EXPECT_EQ(DbFingerprint(service.config().db_path).at("workers"), 0);
}

// ServerReflectionRequest{list_services: ""} (field 7).
const std::string kListServices("\x3a\x00", 2);
constexpr char kReflectionMethod[] = "/grpc.reflection.v1alpha.ServerReflection/ServerReflectionInfo";

TEST(Reflection, IsOffByDefaultAndOnlyWithTheFlag) {
  {
    Service service(std::make_unique<testing::FakeJobNumerics>());
    bool reply = true;
    const grpc::Status s = RawBidiOnce(service.channel(), kReflectionMethod, kListServices, &reply);
    EXPECT_EQ(s.error_code(), grpc::StatusCode::UNIMPLEMENTED) << s.error_message();
    EXPECT_FALSE(reply);
  }
  {
    Service service(std::make_unique<testing::FakeJobNumerics>(),
                    [](server::ServerConfig* c) { c->reflection = true; });
    bool reply = false;
    const grpc::Status s = RawBidiOnce(service.channel(), kReflectionMethod, kListServices, &reply);
    EXPECT_TRUE(reply) << s.error_code() << ": " << s.error_message();
  }
}

TEST(TokenWarnings, WorldReadableTokenFilesAndPlaintextTokensAreWarnedAbout) {
  TempDir dir;
  const std::string open = dir.Write("open-token", "secret-token\n");
  ASSERT_EQ(chmod(open.c_str(), 0644), 0);
  const std::string closed = dir.Write("closed-token", "secret-token\n");
  ASSERT_EQ(chmod(closed.c_str(), 0600), 0);
  EXPECT_THAT(proto::TokenFileWarning("token-file", open), HasSubstr("chmod 600"));
  EXPECT_THAT(proto::TokenFileWarning("token-file", open), HasSubstr("--token-file"));
  EXPECT_EQ(proto::TokenFileWarning("token-file", closed), "");
  proto::ClientTransportOptions plain;
  plain.token_file = closed;
  for (const char* remote : {"10.1.2.3:50051", "coordinator.example:50051", "[2001:db8::1]:5"}) {
    EXPECT_THAT(proto::PlaintextTokenWarning(remote, plain), HasSubstr("plaintext")) << remote;
  }
  for (const char* local : {"127.0.0.1:50051", "localhost:5", "[::1]:5", "unix:/tmp/s"}) {
    EXPECT_EQ(proto::PlaintextTokenWarning(local, plain), "") << local;
  }
  proto::ClientTransportOptions tls = plain;
  tls.tls_ca = closed;
  EXPECT_EQ(proto::PlaintextTokenWarning("10.1.2.3:50051", tls), "");
  proto::ClientTransportOptions no_token;
  EXPECT_EQ(proto::PlaintextTokenWarning("10.1.2.3:50051", no_token), "");
}

}  // namespace
}  // namespace gtgen::faults
