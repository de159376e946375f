// The coordinator's state machine with fake numerics (FakeJobNumerics): fabricated JSON
// payloads stand in for the numerical core's results.
#include "server/coordinator.h"

#include <algorithm>
#include <atomic>
#include <limits>
#include <map>
#include <set>
#include <thread>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "absl/strings/str_cat.h"
#include "tests/testing/fake_job_numerics.h"

namespace gtgen::server {
namespace {

using ::testing::HasSubstr;
using gtgen::testing::FakeJobNumerics;

constexpr int64_t kLeaseMs = 1000;

class CoordinatorTest : public ::testing::Test {
 protected:
  void SetUp() override {
    auto store = storage::Store::Open(":memory:");
    ASSERT_TRUE(store.ok()) << store.status();
    store_ = std::move(*store);
    options_.lease_ms = kLeaseMs;
    options_.max_attempts = 2;
    options_.watch_poll_ms = 50;
    options_.clock = [this] { return now_ms_.load(); };
    coordinator_ = std::make_unique<Coordinator>(store_.get(), &numerics_, options_);
  }

  std::string Submit(int grid_points) {
    v1::SubmitJobRequest request;
    request.mutable_aircraft()->set_builtin_name("f4");
    request.mutable_options()->set_grid_points(grid_points);
    auto response = coordinator_->SubmitJob(request);
    EXPECT_TRUE(response.ok()) << response.status();
    return response.ok() ? response->job_id() : "";
  }

  std::string Register(const std::string& host) {
    v1::RegisterWorkerRequest request;
    request.set_hostname(host);
    request.set_threads(1);
    auto response = coordinator_->RegisterWorker(request);
    EXPECT_TRUE(response.ok()) << response.status();
    secrets_[response->worker_id()] = response->worker_secret();
    return response->worker_id();
  }
  // The secret RegisterWorker issued to `worker` ("" for an unknown one).
  std::string Secret(const std::string& worker) {
    auto it = secrets_.find(worker);
    return it == secrets_.end() ? "" : it->second;
  }

  absl::StatusOr<v1::LeaseTaskResponse> Lease(const std::string& worker, int wait_ms = 0) {
    v1::LeaseTaskRequest request;
    request.set_worker_id(worker);
    request.set_worker_secret(Secret(worker));
    request.set_wait_ms(wait_ms);
    return coordinator_->LeaseTask(request, nullptr);
  }

  absl::StatusOr<v1::CompleteTaskResponse> Complete(const std::string& worker, const v1::Task& task,
                                                    const std::string& result) {
    v1::CompleteTaskRequest request;
    request.set_worker_id(worker);
    request.set_worker_secret(Secret(worker));
    request.set_task_id(task.task_id());
    request.set_attempt(task.attempt());
    request.set_result_json(result);
    request.set_wall_s(0.5);
    return coordinator_->CompleteTask(request);
  }

  // Leases and completes every task with `result(task)`; alternates workers.
  void RunAll(const std::vector<std::string>& workers,
              const std::function<std::string(const v1::Task&)>& result) {
    for (int i = 0;; ++i) {
      const std::string& w = workers[i % workers.size()];
      auto lease = Lease(w);
      ASSERT_TRUE(lease.ok()) << lease.status();
      if (!lease->has_task()) return;
      auto done = Complete(w, lease->task(), result(lease->task()));
      ASSERT_TRUE(done.ok()) << done.status();
      EXPECT_TRUE(done->accepted());
    }
  }

  std::map<std::string, std::string> secrets_;  // worker id -> secret
  std::atomic<int64_t> now_ms_{1'000'000};
  std::unique_ptr<storage::Store> store_;
  FakeJobNumerics numerics_;
  CoordinatorOptions options_;
  std::unique_ptr<Coordinator> coordinator_;
};

std::string NominalResult(int grid_points) {
  return nlohmann::json{{"grid_points", grid_points}}.dump();
}

TEST_F(CoordinatorTest, InvalidSubmissionStoresNothing) {
  v1::SubmitJobRequest request;
  request.mutable_aircraft()->set_builtin_name("f4");
  request.mutable_options()->set_grid_points(1);
  auto response = coordinator_->SubmitJob(request);
  ASSERT_FALSE(response.ok());
  EXPECT_EQ(response.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(std::string(response.status().message()), HasSubstr("grid_points=1"));

  request.mutable_options()->clear_grid_points();
  request.mutable_aircraft()->set_builtin_name("f5");
  EXPECT_EQ(coordinator_->SubmitJob(request).status().code(), absl::StatusCode::kInvalidArgument);
  request.clear_aircraft();
  response = coordinator_->SubmitJob(request);
  EXPECT_EQ(response.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(std::string(response.status().message()), HasSubstr("aircraft"));

  auto jobs = coordinator_->ListJobs(v1::ListJobsRequest());
  ASSERT_TRUE(jobs.ok());
  EXPECT_EQ(jobs->jobs_size(), 0);
}

TEST_F(CoordinatorTest, UnknownJobIsNotFound) {
  for (const char* id : {"42", "abc", "", "-1"}) {
    EXPECT_EQ(coordinator_->GetJob(id).status().code(), absl::StatusCode::kNotFound) << id;
    EXPECT_EQ(coordinator_->CancelJob(id).status().code(), absl::StatusCode::kNotFound) << id;
  }
  v1::QueryGainsRequest q;
  q.set_job_id("42");
  q.set_energy_to_go_ft(10);
  EXPECT_EQ(coordinator_->QueryGains(q).status().code(), absl::StatusCode::kNotFound);
  EXPECT_EQ(coordinator_->GetJob("42").status().message(), "job 42 not found");
}

TEST_F(CoordinatorTest, WorkerCallsNeedTheSecretIssuedAtRegistration) {
  const std::string w1 = Register("a"), w2 = Register("b");
  EXPECT_NE(Secret(w1), Secret(w2));
  EXPECT_EQ(Secret(w1).size(), 2u * kWorkerSecretBytes);
  Submit(2);
  v1::LeaseTaskRequest request;
  request.set_worker_id(w1);
  for (const std::string& secret : {std::string(), Secret(w2), std::string("x")}) {
    request.set_worker_secret(secret);
    auto refused = coordinator_->LeaseTask(request, nullptr);
    EXPECT_EQ(refused.status().code(), absl::StatusCode::kPermissionDenied) << secret;
    EXPECT_THAT(std::string(refused.status().message()), HasSubstr("worker_secret"));
  }
  request.set_worker_secret(Secret(w1));
  auto leased = coordinator_->LeaseTask(request, nullptr);
  ASSERT_TRUE(leased.ok()) << leased.status();
  EXPECT_TRUE(leased->has_task());
}

TEST_F(CoordinatorTest, CachedContextsAndTablesStayWithinTheBudget) {
  constexpr size_t kFileBytes = 10000;
  options_.cache_budget_bytes = 3 * kFileBytes + 1000;  // about three contexts
  coordinator_ = std::make_unique<Coordinator>(store_.get(), &numerics_, options_);
  const std::string w = Register("a");
  std::vector<std::string> jobs;
  for (int i = 0; i < 6; ++i) {
    v1::SubmitJobRequest request;
    request.mutable_options()->set_grid_points(2);
    auto* d = request.mutable_aircraft()->mutable_document();
    d->set_aircraft_json(absl::StrCat("{\"name\": \"a", i, "\", \"tables\": {\"cd0\": \"cd0.csv\"}}"));
    (*d->mutable_files())["cd0.csv"] = std::string(kFileBytes, static_cast<char>('a' + i));
    auto submitted = coordinator_->SubmitJob(request);
    ASSERT_TRUE(submitted.ok()) << submitted.status();
    jobs.push_back(submitted->job_id());
    RunAll({w}, [](const v1::Task& t) {
      return t.kind() == v1::TASK_KIND_NOMINAL ? NominalResult(2) : std::string("{}");
    });
    EXPECT_LE(coordinator_->cache_stats().bytes, options_.cache_budget_bytes);
  }
  auto stats = coordinator_->cache_stats();
  EXPECT_GT(stats.evictions, 0u);
  EXPECT_LE(stats.entries, 4u);
  // Evicted entries are read from the store again: every table answers.
  for (const std::string& job : jobs) {
    v1::QueryGainsRequest q;
    q.set_job_id(job);
    q.set_energy_to_go_ft(10);
    EXPECT_TRUE(coordinator_->QueryGains(q).ok()) << job;
  }
  EXPECT_LE(coordinator_->cache_stats().bytes, options_.cache_budget_bytes);
}

TEST_F(CoordinatorTest, AnAircraftFileItsJsonDoesNotNameIsRefused) {
  v1::SubmitJobRequest request;
  request.mutable_options()->set_grid_points(2);
  auto* d = request.mutable_aircraft()->mutable_document();
  d->set_aircraft_json("{\"name\": \"a\", \"tables\": {\"cd0\": \"cd0.csv\"}}");
  (*d->mutable_files())["cd0.csv"] = "mach,cd0\n";
  (*d->mutable_files())["extra.csv"] = std::string(1000, 'x');
  auto refused = coordinator_->SubmitJob(request);
  EXPECT_EQ(refused.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(std::string(refused.status().message()), HasSubstr("files[extra.csv]"));
  d->mutable_files()->erase("extra.csv");
  EXPECT_TRUE(coordinator_->SubmitJob(request).ok());
}

TEST_F(CoordinatorTest, UnregisteredWorkerIsNotFound) {
  auto lease = Lease("worker-9");
  EXPECT_EQ(lease.status().code(), absl::StatusCode::kNotFound);
  EXPECT_THAT(std::string(lease.status().message()), HasSubstr("worker-9"));
}

TEST_F(CoordinatorTest, JobRunsNominalThenNeighborsThenReduces) {
  const std::string job = Submit(3);
  auto status = coordinator_->GetJob(job);
  ASSERT_TRUE(status.ok());
  EXPECT_EQ(status->state(), v1::JOB_STATE_QUEUED);
  EXPECT_EQ(status->tasks_total(), 16);
  EXPECT_EQ(status->options().grid_points(), 3);

  const std::string w1 = Register("a"), w2 = Register("b");
  auto nominal = Lease(w1);
  ASSERT_TRUE(nominal.ok() && nominal->has_task());
  EXPECT_EQ(nominal->task().kind(), v1::TASK_KIND_NOMINAL);
  EXPECT_EQ(nominal->task().attempt(), 1);
  EXPECT_EQ(nominal->task().context().aircraft().aircraft_json(), "{\"name\": \"f4\"}");
  EXPECT_TRUE(nominal->task().context().nominal_result_json().empty());
  EXPECT_EQ(nominal->task().lease_deadline_unix_ms(), now_ms_ + kLeaseMs);
  // Nothing else to do until the nominal is done.
  EXPECT_FALSE(Lease(w2)->has_task());
  EXPECT_EQ(coordinator_->GetJob(job)->state(), v1::JOB_STATE_RUNNING);

  auto done = Complete(w1, nominal->task(), NominalResult(3));
  ASSERT_TRUE(done.ok()) << done.status();
  status = coordinator_->GetJob(job);
  EXPECT_EQ(status->tasks_total(), 16);
  EXPECT_EQ(status->tasks_done(), 1);
  EXPECT_EQ(status->grid().energy_to_go_ft_size(), 3);
  EXPECT_EQ(status->grid().heading_to_go_deg_size(), 1);

  // Neighbor tasks carry the nominal result, unless the worker has it cached.
  v1::LeaseTaskRequest cached;
  cached.set_worker_id(w2);
  cached.set_worker_secret(Secret(w2));
  cached.add_cached_job_ids(job);
  auto first = coordinator_->LeaseTask(cached, nullptr);
  ASSERT_TRUE(first.ok() && first->has_task());
  EXPECT_EQ(first->task().kind(), v1::TASK_KIND_NEIGHBOR);
  EXPECT_FALSE(first->task().has_context());
  ASSERT_TRUE(Complete(w2, first->task(), "{}").ok());
  auto second = Lease(w1);
  ASSERT_TRUE(second.ok() && second->has_task());
  EXPECT_EQ(second->task().context().nominal_result_json(), NominalResult(3));
  ASSERT_TRUE(Complete(w1, second->task(), "{}").ok());

  RunAll({w1, w2}, [](const v1::Task&) { return std::string("{}"); });
  status = coordinator_->GetJob(job);
  EXPECT_EQ(status->state(), v1::JOB_STATE_DONE) << status->reason();
  EXPECT_EQ(status->tasks_done(), 16);
  EXPECT_EQ(status->tasks_failed(), 0);
  ASSERT_EQ(status->workers_size(), 2);
  EXPECT_GT(status->workers(0).tasks_done(), 0);
  EXPECT_GT(status->workers(1).tasks_done(), 0);
  EXPECT_EQ(numerics_.reductions, 1);

  v1::QueryGainsRequest q;
  q.set_job_id(job);
  q.set_energy_to_go_ft(10.0);
  auto gains = coordinator_->QueryGains(q);
  ASSERT_TRUE(gains.ok()) << gains.status();
  EXPECT_EQ(gains->cl(), 20.0);
  q.set_energy_to_go_ft(1000.0);
  gains = coordinator_->QueryGains(q);
  EXPECT_EQ(gains.status().code(), absl::StatusCode::kOutOfRange);
  EXPECT_THAT(std::string(gains.status().message()), HasSubstr("[1, 100]"));
  q.set_energy_to_go_ft(std::nan(""));
  EXPECT_EQ(coordinator_->QueryGains(q).status().code(), absl::StatusCode::kInvalidArgument);

  v1::ExportTableRequest e;
  e.set_job_id(job);
  e.set_format(v1::EXPORT_FORMAT_JSON);
  auto exported = coordinator_->ExportTable(e);
  ASSERT_TRUE(exported.ok()) << exported.status();
  EXPECT_EQ(nlohmann::json::parse(exported->content())["neighbors"], 15);
  e.set_format(v1::EXPORT_FORMAT_CSV);
  EXPECT_EQ(coordinator_->ExportTable(e)->media_type(), "text/csv");
  e.set_format(v1::EXPORT_FORMAT_UNSPECIFIED);
  EXPECT_EQ(coordinator_->ExportTable(e).status().code(), absl::StatusCode::kInvalidArgument);

  auto points = store_->GetGainPoints(std::stoll(job));
  ASSERT_TRUE(points.ok());
  EXPECT_EQ(points->size(), 1u);
  EXPECT_EQ(store_->GetSolutions(std::stoll(job))->size(), 16u);
}

TEST_F(CoordinatorTest, QueryBeforeDoneIsFailedPrecondition) {
  const std::string job = Submit(2);
  v1::QueryGainsRequest q;
  q.set_job_id(job);
  q.set_energy_to_go_ft(10.0);
  auto gains = coordinator_->QueryGains(q);
  EXPECT_EQ(gains.status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_THAT(std::string(gains.status().message()), HasSubstr("QUEUED"));
}

TEST_F(CoordinatorTest, DuplicateCompletionIsIgnored) {
  Submit(2);
  const std::string w = Register("a");
  auto nominal = Lease(w);
  ASSERT_TRUE(Complete(w, nominal->task(), NominalResult(2))->accepted());
  auto again = Complete(w, nominal->task(), NominalResult(2));
  ASSERT_TRUE(again.ok()) << again.status();
  EXPECT_FALSE(again->accepted());
  EXPECT_EQ(coordinator_->GetJob("1")->tasks_total(), 11);
}

TEST_F(CoordinatorTest, ExpiredLeaseIsRequeuedAndLateResultRefused) {
  Submit(2);
  const std::string w1 = Register("a"), w2 = Register("b");
  auto nominal = Lease(w1);
  ASSERT_TRUE(nominal->has_task());
  // A heartbeat keeps it.
  now_ms_ += kLeaseMs - 10;
  v1::HeartbeatRequest hb;
  hb.set_worker_id(w1);
  hb.set_worker_secret(Secret(w1));
  hb.add_task_ids(nominal->task().task_id());
  auto beat = coordinator_->Heartbeat(hb);
  ASSERT_TRUE(beat.ok());
  EXPECT_EQ(beat->lost_task_ids_size(), 0);
  now_ms_ += kLeaseMs - 10;
  ASSERT_TRUE(coordinator_->ExpireLeases().ok());
  EXPECT_FALSE(Lease(w2)->has_task());
  // Silence: the lease expires and the task goes to the other worker.
  now_ms_ += kLeaseMs + 1;
  ASSERT_TRUE(coordinator_->ExpireLeases().ok());
  auto retry = Lease(w2);
  ASSERT_TRUE(retry.ok() && retry->has_task());
  EXPECT_EQ(retry->task().task_id(), nominal->task().task_id());
  EXPECT_EQ(retry->task().attempt(), 2);
  beat = coordinator_->Heartbeat(hb);
  ASSERT_EQ(beat->lost_task_ids_size(), 1);

  auto late = Complete(w1, nominal->task(), NominalResult(2));
  EXPECT_EQ(late.status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_THAT(std::string(late.status().message()), HasSubstr("lease lost"));
  EXPECT_TRUE(Complete(w2, retry->task(), NominalResult(2))->accepted());
}

TEST_F(CoordinatorTest, LeaseExpiringTooOftenFailsTheJob) {
  const std::string job = Submit(2);
  const std::string w = Register("a");
  for (int attempt = 1; attempt <= 2; ++attempt) {
    ASSERT_TRUE(Lease(w)->has_task());
    now_ms_ += 2 * kLeaseMs;
    ASSERT_TRUE(coordinator_->ExpireLeases().ok());
  }
  auto status = coordinator_->GetJob(job);
  EXPECT_EQ(status->state(), v1::JOB_STATE_FAILED);
  EXPECT_THAT(status->reason(), HasSubstr("expired"));
  EXPECT_EQ(status->tasks_failed(), 1);
}

TEST_F(CoordinatorTest, UnconvergedNeighborFailsTheJobAtReduction) {
  const std::string job = Submit(2);
  const std::string w = Register("a");
  RunAll({w}, [](const v1::Task& t) {
    if (t.kind() == v1::TASK_KIND_NOMINAL) return NominalResult(2);
    const auto p = nlohmann::json::parse(t.payload_json());
    const bool bad = p["grid_index"] == 1 && p["perturbation"] == "plus_h";
    return nlohmann::json{{"converged", !bad}}.dump();
  });
  auto status = coordinator_->GetJob(job);
  EXPECT_EQ(status->state(), v1::JOB_STATE_FAILED);
  EXPECT_THAT(status->reason(), HasSubstr("grid point 1, plus_h: did not converge"));
  EXPECT_EQ(status->tasks_failed(), 1);
  EXPECT_EQ(status->tasks_done(), 11);
}

TEST_F(CoordinatorTest, PermanentFailureFailsJobRetryableRequeues) {
  const std::string job = Submit(2);
  const std::string w = Register("a");
  auto t = Lease(w);
  v1::FailTaskRequest fail;
  fail.set_worker_id(w);
  fail.set_worker_secret(Secret(w));
  fail.set_task_id(t->task().task_id());
  fail.set_attempt(t->task().attempt());
  fail.set_message("worker ran out of memory");
  auto r = coordinator_->FailTask(fail);
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_TRUE(r->requeued());
  t = Lease(w);
  fail.set_attempt(t->task().attempt());
  fail.set_message("dash point: newton did not converge (residual 1e-3)");
  fail.set_permanent(true);
  r = coordinator_->FailTask(fail);
  ASSERT_TRUE(r.ok());
  EXPECT_FALSE(r->requeued());
  auto status = coordinator_->GetJob(job);
  EXPECT_EQ(status->state(), v1::JOB_STATE_FAILED);
  EXPECT_THAT(status->reason(), HasSubstr("dash point"));
}

TEST_F(CoordinatorTest, UnparseableResultIsInvalidArgument) {
  Submit(2);
  const std::string w = Register("a");
  auto t = Lease(w);
  auto done = Complete(w, t->task(), "not json");
  EXPECT_EQ(done.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(std::string(done.status().message()), HasSubstr("result_json"));
}

TEST_F(CoordinatorTest, CancelledJobRefusesResultsAndLosesLeases) {
  const std::string job = Submit(2);
  const std::string w = Register("a");
  auto t = Lease(w);
  auto cancelled = coordinator_->CancelJob(job);
  ASSERT_TRUE(cancelled.ok());
  EXPECT_EQ(cancelled->state(), v1::JOB_STATE_CANCELLED);
  EXPECT_EQ(Complete(w, t->task(), NominalResult(2)).status().code(),
            absl::StatusCode::kFailedPrecondition);
  v1::HeartbeatRequest hb;
  hb.set_worker_id(w);
  hb.set_worker_secret(Secret(w));
  hb.add_task_ids(t->task().task_id());
  EXPECT_EQ(coordinator_->Heartbeat(hb)->lost_task_ids_size(), 1);
  EXPECT_FALSE(Lease(w)->has_task());
}

// A job's nominal task carries the most recent stored nominal of the same
// aircraft and nominal problem (the worker checks and completes it,
// core::ReuseNominal); the first job's has none.
TEST_F(CoordinatorTest, NominalTaskIsOfferedTheStoredNominalOfAnEarlierJob) {
  const std::string w = Register("a");
  const std::string first = Submit(2);
  auto t1 = Lease(w);
  ASSERT_TRUE(t1.ok() && t1->has_task()) << t1.status();
  EXPECT_EQ(t1->task().kind(), v1::TASK_KIND_NOMINAL);
  EXPECT_TRUE(t1->task().context().reusable_nominal_json().empty());
  ASSERT_TRUE(Complete(w, t1->task(), NominalResult(2)).ok());
  // The nominal stays stored when its job ends otherwise.
  ASSERT_TRUE(coordinator_->CancelJob(first).ok());
  const std::string second = Submit(3);
  auto t2 = Lease(w);
  ASSERT_TRUE(t2.ok() && t2->has_task()) << t2.status();
  EXPECT_EQ(t2->task().job_id(), second);
  EXPECT_EQ(t2->task().kind(), v1::TASK_KIND_NOMINAL);
  EXPECT_EQ(t2->task().context().reusable_nominal_json(), NominalResult(2));
  EXPECT_EQ(t2->task().context().reusable_nominal_job_id(), first);
  EXPECT_FALSE(t2->task().context().reusable_nominal_options_json().empty());
}

// Two jobs of the same aircraft and nominal problem submitted together: the
// second's nominal waits while the first's is solved, then reuses it.
TEST_F(CoordinatorTest, AConcurrentJobWaitsForTheSameNominalAndReusesIt) {
  const std::string w1 = Register("a"), w2 = Register("b");
  const std::string first = Submit(2);
  const std::string second = Submit(3);
  auto t1 = Lease(w1);
  ASSERT_TRUE(t1.ok() && t1->has_task()) << t1.status();
  EXPECT_EQ(t1->task().job_id(), first);
  auto idle = Lease(w2);  // the second job's nominal waits
  ASSERT_TRUE(idle.ok()) << idle.status();
  EXPECT_FALSE(idle->has_task());
  auto waiting = coordinator_->GetJob(second);
  ASSERT_TRUE(waiting.ok()) << waiting.status();
  EXPECT_EQ(waiting->state(), v1::JOB_STATE_QUEUED);
  EXPECT_EQ(waiting->waiting_for_nominal_of_job_id(), first);
  EXPECT_TRUE(coordinator_->GetJob(first)->waiting_for_nominal_of_job_id().empty());
  ASSERT_TRUE(Complete(w1, t1->task(), NominalResult(2)).ok());
  // The first job's neighbor tasks come first (the older job), then the
  // second job's nominal, offered the first job's.
  int neighbors = 0;
  while (true) {
    auto t = Lease(w2);
    ASSERT_TRUE(t.ok() && t->has_task()) << t.status();
    if (t->task().kind() == v1::TASK_KIND_NOMINAL) {
      EXPECT_EQ(t->task().job_id(), second);
      EXPECT_TRUE(coordinator_->GetJob(second)->waiting_for_nominal_of_job_id().empty());
      EXPECT_EQ(t->task().context().reusable_nominal_json(), NominalResult(2));
      EXPECT_EQ(t->task().context().reusable_nominal_job_id(), first);
      break;
    }
    EXPECT_EQ(t->task().job_id(), first);
    ++neighbors;
  }
  EXPECT_EQ(neighbors, 10);
}

TEST_F(CoordinatorTest, LongPollWakesWhenAJobArrives) {
  const std::string w = Register("a");
  auto empty = Lease(w, 20);
  ASSERT_TRUE(empty.ok());
  EXPECT_FALSE(empty->has_task());
  absl::StatusOr<v1::LeaseTaskResponse> waited;
  std::thread poller([&] { waited = Lease(w, 5000); });
  std::this_thread::sleep_for(std::chrono::milliseconds(50));
  Submit(2);
  poller.join();
  ASSERT_TRUE(waited.ok()) << waited.status();
  EXPECT_TRUE(waited->has_task());
}

TEST_F(CoordinatorTest, WatchStreamsProgressUntilDone) {
  const std::string job = Submit(2);
  const std::string w = Register("a");
  std::vector<v1::JobStatus> seen;
  std::thread watcher([&] {
    absl::Status s = coordinator_->WatchJob(
        job, [&](const v1::JobStatus& st) { seen.push_back(st); return true; }, nullptr);
    EXPECT_TRUE(s.ok()) << s;
  });
  std::this_thread::sleep_for(std::chrono::milliseconds(30));
  RunAll({w}, [](const v1::Task& t) {
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
    return t.kind() == v1::TASK_KIND_NOMINAL ? NominalResult(2) : std::string("{}");
  });
  watcher.join();
  ASSERT_GE(seen.size(), 2u);
  EXPECT_EQ(seen.front().state(), v1::JOB_STATE_QUEUED);
  EXPECT_EQ(seen.back().state(), v1::JOB_STATE_DONE);
  for (size_t i = 1; i < seen.size(); ++i) {
    EXPECT_GE(seen[i].tasks_done(), seen[i - 1].tasks_done());
  }
}

// A completion with lease_next leases the worker's next task in the same call:
// as LeaseTask would (attempt 1, the context unless cached), never another
// worker's, and nothing when the queue is empty or the completion is refused.
TEST_F(CoordinatorTest, CompletionLeasesTheNextTaskInTheSameCall) {
  const std::string job = Submit(2);
  const std::string w1 = Register("a"), w2 = Register("b");
  auto nominal = Lease(w1);
  ASSERT_TRUE(nominal.ok() && nominal->has_task());
  auto complete = [&](const std::string& worker, const v1::Task& task, const std::string& result,
                      bool cached) {
    v1::CompleteTaskRequest request;
    request.set_worker_id(worker);
    request.set_worker_secret(Secret(worker));
    request.set_task_id(task.task_id());
    request.set_attempt(task.attempt());
    request.set_result_json(result);
    request.mutable_lease_next()->set_worker_id(w2);
    request.mutable_lease_next()->set_wait_ms(5000);  // ignored: no waiting
    if (cached) request.mutable_lease_next()->add_cached_job_ids(job);
    return coordinator_->CompleteTask(request);
  };
  auto done = complete(w1, nominal->task(), NominalResult(2), /*cached=*/false);
  ASSERT_TRUE(done.ok()) << done.status();
  EXPECT_TRUE(done->accepted());
  ASSERT_TRUE(done->has_next_task());
  v1::Task next = done->next_task();
  EXPECT_EQ(next.kind(), v1::TASK_KIND_NEIGHBOR);
  EXPECT_EQ(next.attempt(), 1);
  EXPECT_EQ(next.context().nominal_result_json(), NominalResult(2));
  EXPECT_EQ(next.lease_deadline_unix_ms(), now_ms_ + kLeaseMs);
  auto stored = store_->GetTask(next.task_id());
  ASSERT_TRUE(stored.ok());
  EXPECT_EQ(stored->state, storage::TaskState::kLeased);
  EXPECT_EQ(stored->lease_owner, w1);
  // Another worker cannot complete it, and the refused completion leases nothing.
  auto refused = complete(w2, next, "{}", /*cached=*/true);
  EXPECT_EQ(refused.status().code(), absl::StatusCode::kFailedPrecondition);
  // Cached context: omitted. Every task of the job goes to w1 this way.
  int tasks = 1;
  while (true) {
    done = complete(w1, next, "{}", /*cached=*/true);
    ASSERT_TRUE(done.ok()) << done.status();
    EXPECT_TRUE(done->accepted());
    ++tasks;
    if (!done->has_next_task()) break;
    next = done->next_task();
    EXPECT_FALSE(next.has_context());
  }
  EXPECT_EQ(tasks, 11);  // the nominal and 2 grid points x 5 perturbations
  EXPECT_FALSE(Lease(w2)->has_task());
  auto status = coordinator_->GetJob(job);
  EXPECT_EQ(status->state(), v1::JOB_STATE_DONE) << status->reason();
  ASSERT_EQ(status->workers_size(), 1);
  EXPECT_EQ(status->workers(0).tasks_done(), 11);
}

// A worker leases several neighbor tasks at once and reports them in one call;
// each result gets its own outcome, and the job runs to its end this way.
TEST_F(CoordinatorTest, BatchedLeasesAndCompletionsRunAJob) {
  const std::string job = Submit(4);  // the nominal and 4 x 5 neighbor tasks
  const std::string w1 = Register("a"), w2 = Register("b");
  v1::LeaseTaskRequest bad_lease;
  bad_lease.set_worker_id(w1);
  bad_lease.set_worker_secret(Secret(w1));
  bad_lease.set_max_tasks(-1);
  auto refused = coordinator_->LeaseTask(bad_lease, nullptr);
  EXPECT_EQ(refused.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(std::string(refused.status().message()), HasSubstr("max_tasks"));

  v1::LeaseTaskRequest lease;
  lease.set_worker_id(w1);
  lease.set_worker_secret(Secret(w1));
  lease.set_max_tasks(8);
  auto nominal = coordinator_->LeaseTask(lease, nullptr);
  ASSERT_TRUE(nominal.ok() && nominal->has_task()) << nominal.status();
  EXPECT_EQ(nominal->task().kind(), v1::TASK_KIND_NOMINAL);
  EXPECT_EQ(nominal->more_tasks_size(), 0);  // a nominal task is leased alone

  auto batch_of = [&](const std::string& worker, const std::vector<v1::Task>& tasks,
                      const std::function<std::string(const v1::Task&)>& result) {
    v1::CompleteTasksRequest request;
    request.set_worker_id(worker);
    request.set_worker_secret(Secret(worker));
    for (const v1::Task& t : tasks) {
      v1::TaskResult* r = request.add_results();
      r->set_task_id(t.task_id());
      r->set_attempt(t.attempt());
      r->set_result_json(result(t));
      r->set_wall_s(0.25);
    }
    request.mutable_lease_next()->set_max_tasks(8);
    request.mutable_lease_next()->add_cached_job_ids(job);
    return coordinator_->CompleteTasks(request);
  };
  v1::CompleteTasksRequest empty;
  empty.set_worker_id(w1);
  empty.set_worker_secret(Secret(w1));
  auto nothing = coordinator_->CompleteTasks(empty);
  EXPECT_EQ(nothing.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(std::string(nothing.status().message()), HasSubstr("results"));
  v1::CompleteTasksRequest too_many;
  too_many.set_worker_id(w1);
  too_many.set_worker_secret(Secret(w1));
  for (int i = 0; i <= kMaxResultsPerCall; ++i) too_many.add_results()->set_task_id(i + 1);
  auto refused_batch = coordinator_->CompleteTasks(too_many);
  EXPECT_EQ(refused_batch.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(std::string(refused_batch.status().message()), HasSubstr("at most 256"));
  auto stranger = batch_of("w-unknown", {nominal->task()}, [](const v1::Task&) { return "{}"; });
  EXPECT_EQ(stranger.status().code(), absl::StatusCode::kNotFound);

  // The nominal's result in a batch: it plans the neighbor tasks, and the next
  // batch is leased with it. Two live workers: a share of 20 / 4 = 5.
  v1::CompleteTasksRequest first;
  first.set_worker_id(w1);
  first.set_worker_secret(Secret(w1));
  v1::TaskResult* r = first.add_results();
  r->set_task_id(nominal->task().task_id());
  r->set_attempt(nominal->task().attempt());
  r->set_result_json(NominalResult(4));
  first.mutable_lease_next()->set_max_tasks(8);
  auto done = coordinator_->CompleteTasks(first);
  ASSERT_TRUE(done.ok()) << done.status();
  ASSERT_EQ(done->outcomes_size(), 1);
  EXPECT_TRUE(done->outcomes(0).accepted());
  EXPECT_EQ(done->outcomes(0).error_code(), 0);
  ASSERT_EQ(done->next_tasks_size(), 5);
  EXPECT_EQ(done->next_tasks(0).context().nominal_result_json(), NominalResult(4));
  for (int i = 0; i < done->next_tasks_size(); ++i) {
    const v1::Task& t = done->next_tasks(i);
    EXPECT_EQ(t.kind(), v1::TASK_KIND_NEIGHBOR);
    EXPECT_EQ(t.job_id(), job);
    if (i > 0) {
      EXPECT_FALSE(t.has_context());
    }
    EXPECT_EQ(store_->GetTask(t.task_id())->lease_owner, w1);
  }

  // One unreadable result in the batch: refused alone, the others stored.
  std::vector<v1::Task> mine(done->next_tasks().begin(), done->next_tasks().end());
  const int64_t unreadable = mine[2].task_id();
  done = batch_of(w1, mine, [&](const v1::Task& t) {
    return t.task_id() == unreadable ? std::string("not json") : std::string("{}");
  });
  ASSERT_TRUE(done.ok()) << done.status();
  ASSERT_EQ(done->outcomes_size(), 5);
  for (int i = 0; i < 5; ++i) {
    EXPECT_EQ(done->outcomes(i).task_id(), mine[i].task_id());
    if (i == 2) {
      EXPECT_FALSE(done->outcomes(i).accepted());
      EXPECT_EQ(done->outcomes(i).error_code(),
                static_cast<int>(absl::StatusCode::kInvalidArgument));
      EXPECT_THAT(done->outcomes(i).error_message(), HasSubstr("result_json"));
    } else {
      EXPECT_TRUE(done->outcomes(i).accepted()) << done->outcomes(i).error_message();
    }
  }
  EXPECT_EQ(store_->GetTask(unreadable)->state, storage::TaskState::kLeased);
  // From the other worker: a result already stored is a duplicate, and one of
  // a task leased to w1 is refused as a lost lease; w1 keeps that task.
  ASSERT_GT(done->next_tasks_size(), 0);
  const v1::Task w1s = done->next_tasks(0);
  auto again = batch_of(w2, {mine[0], w1s}, [](const v1::Task&) { return "{}"; });
  ASSERT_TRUE(again.ok()) << again.status();
  EXPECT_FALSE(again->outcomes(0).accepted());
  EXPECT_EQ(again->outcomes(0).error_code(), 0);  // a duplicate
  EXPECT_FALSE(again->outcomes(1).accepted());
  EXPECT_EQ(again->outcomes(1).error_code(),
            static_cast<int>(absl::StatusCode::kFailedPrecondition));
  EXPECT_THAT(again->outcomes(1).error_message(), HasSubstr("lease lost"));
  EXPECT_EQ(store_->GetTask(w1s.task_id())->lease_owner, w1);
  v1::FailTaskRequest fail;
  fail.set_worker_id(w1);
  fail.set_worker_secret(Secret(w1));
  fail.set_task_id(unreadable);
  fail.set_attempt(mine[2].attempt());
  fail.set_message("result refused");
  ASSERT_TRUE(coordinator_->FailTask(fail)->requeued());

  // The rest of the job in batches, alternating the two workers.
  std::vector<std::vector<v1::Task>> held = {
      {done->next_tasks().begin(), done->next_tasks().end()},
      {again->next_tasks().begin(), again->next_tasks().end()}};
  int completed = 5;  // the nominal and four neighbor tasks
  for (int round = 0; round < 100 && (!held[0].empty() || !held[1].empty()); ++round) {
    const int k = round % 2;
    if (held[k].empty()) continue;
    auto out = batch_of(k == 0 ? w1 : w2, held[k], [](const v1::Task&) { return "{}"; });
    ASSERT_TRUE(out.ok()) << out.status();
    for (const auto& o : out->outcomes()) {
      EXPECT_TRUE(o.accepted()) << o.error_message();
      completed += o.accepted() ? 1 : 0;
    }
    held[k].assign(out->next_tasks().begin(), out->next_tasks().end());
  }
  EXPECT_EQ(completed, 21);
  auto status = coordinator_->GetJob(job);
  EXPECT_EQ(status->state(), v1::JOB_STATE_DONE) << status->reason();
  EXPECT_EQ(status->tasks_done(), 21);
}

// Results sent with their summaries are stored as received, without being
// parsed (not JSON at all here), the solution row taken from the summary; a
// summary that does not fit its task, or one sent for a nominal task, is
// refused alone naming the field; the job runs to its end this way.
TEST_F(CoordinatorTest, SummarizedResultsAreStoredAsReceivedAndCheckedAgainstTheirTask) {
  const std::string job = Submit(2);  // the nominal and 2 x 5 neighbor tasks
  const std::string w = Register("a");
  auto nominal = Lease(w);
  ASSERT_TRUE(nominal.ok() && nominal->has_task());
  const auto summarized = [&](const v1::Task& t, const std::string& document) {
    const nlohmann::json payload = nlohmann::json::parse(t.payload_json());
    v1::TaskResult r;
    r.set_task_id(t.task_id());
    r.set_attempt(t.attempt());
    r.set_result_json(document);
    r.set_wall_s(0.75);
    v1::ResultSummary* s = r.mutable_summary();
    s->set_grid_index(payload.value("grid_index", -1));
    s->set_heading_index(payload.value("heading_index", 0));
    s->set_perturbation(payload.value("perturbation", std::string()));
    s->set_converged(true);
    s->set_termination("converged");
    s->set_iterations(4);
    s->set_residual_norm(2.5e-13);
    s->set_solve_wall_s(0.5);
    return r;
  };
  const auto send = [&](const std::vector<v1::TaskResult>& results) {
    v1::CompleteTasksRequest request;
    request.set_worker_id(w);
    request.set_worker_secret(Secret(w));
    for (const v1::TaskResult& r : results) *request.add_results() = r;
    request.mutable_lease_next()->set_max_tasks(16);
    return coordinator_->CompleteTasks(request);
  };
  // The nominal plans tasks: a summary for it is refused.
  auto refused = send({summarized(nominal->task(), NominalResult(2))});
  ASSERT_TRUE(refused.ok()) << refused.status();
  EXPECT_EQ(refused->outcomes(0).error_code(), static_cast<int>(absl::StatusCode::kInvalidArgument));
  EXPECT_THAT(refused->outcomes(0).error_message(), HasSubstr("summary: given for a nominal task"));
  ASSERT_TRUE(Complete(w, nominal->task(), NominalResult(2))->accepted());

  v1::LeaseTaskRequest lease;
  lease.set_worker_id(w);
  lease.set_worker_secret(Secret(w));
  lease.set_max_tasks(16);
  auto leased = coordinator_->LeaseTask(lease, nullptr);
  ASSERT_TRUE(leased.ok() && leased->has_task()) << leased.status();
  std::vector<v1::Task> tasks = {leased->task()};
  for (const v1::Task& t : leased->more_tasks()) tasks.push_back(t);
  ASSERT_EQ(tasks.size(), 5u);  // the share of one worker: 10 / 2
  const auto before = store_->GetJob(std::stoll(job));
  // Labels that are not the task's, one field at a time.
  std::vector<v1::TaskResult> wrong(3, summarized(tasks[0], "not json: never read"));
  wrong[0].mutable_summary()->set_grid_index(tasks[0].task_id() + 100);
  wrong[1].mutable_summary()->set_heading_index(3);
  wrong[2].mutable_summary()->set_perturbation("plus_psi");
  auto out = send(wrong);
  ASSERT_TRUE(out.ok()) << out.status();
  ASSERT_EQ(out->outcomes_size(), 3);
  const char* fields[] = {"summary.grid_index=", "summary.heading_index=3",
                          "summary.perturbation='plus_psi'"};
  for (int i = 0; i < 3; ++i) {
    EXPECT_EQ(out->outcomes(i).error_code(), static_cast<int>(absl::StatusCode::kInvalidArgument));
    EXPECT_THAT(out->outcomes(i).error_message(), HasSubstr(fields[i]));
    EXPECT_THAT(out->outcomes(i).error_message(),
                HasSubstr(absl::StrCat("task ", tasks[0].task_id())));
  }
  EXPECT_EQ(store_->GetJob(std::stoll(job))->tasks_done, before->tasks_done);
  EXPECT_EQ(store_->GetTask(tasks[0].task_id())->state, storage::TaskState::kLeased);
  std::vector<v1::Task> held(out->next_tasks().begin(), out->next_tasks().end());
  // Reduction fields (ResultSummary.reduction) the reduction could not read:
  // refused alone, naming the field, nothing stored.
  std::vector<v1::TaskResult> unreadable(4, summarized(tasks[0], "not json: never read"));
  for (v1::TaskResult& r : unreadable) {
    r.mutable_summary()->mutable_reduction()->set_system("constant_weight");
    r.mutable_summary()->mutable_reduction()->set_cl0(0.5);
  }
  unreadable[0].mutable_summary()->mutable_reduction()->set_cl0(
      std::numeric_limits<double>::infinity());
  unreadable[1].mutable_summary()->mutable_reduction()->set_system("flying_carpet");
  unreadable[2].mutable_summary()->set_termination("max_iterations");
  unreadable[3].mutable_summary()->set_solve_wall_s(-1.0);
  out = send(unreadable);
  ASSERT_TRUE(out.ok()) << out.status();
  ASSERT_EQ(out->outcomes_size(), 4);
  const char* reduction_fields[] = {
      "summary.reduction.cl0=inf: not a finite number",
      "summary.reduction.system: unknown system 'flying_carpet'",
      "summary.converged=true, but summary.termination='max_iterations'",
      "summary.solve_wall_s=-1: must be a finite time >= 0 s"};
  for (int i = 0; i < 4; ++i) {
    EXPECT_EQ(out->outcomes(i).error_code(), static_cast<int>(absl::StatusCode::kInvalidArgument));
    EXPECT_THAT(out->outcomes(i).error_message(), HasSubstr(reduction_fields[i]));
    EXPECT_THAT(out->outcomes(i).error_message(),
                HasSubstr(absl::StrCat("task ", tasks[0].task_id())));
  }
  EXPECT_EQ(store_->GetJob(std::stoll(job))->tasks_done, before->tasks_done);
  EXPECT_EQ(store_->GetTask(tasks[0].task_id())->state, storage::TaskState::kLeased);
  held.insert(held.end(), out->next_tasks().begin(), out->next_tasks().end());

  // The right ones: stored byte for byte, the row from the summary; the rest
  // of the job so, batch after batch.
  int completed = 1;  // the nominal
  for (int round = 0; round < 20 && !tasks.empty(); ++round) {
    std::vector<v1::TaskResult> right;
    for (const v1::Task& t : tasks) {
      right.push_back(summarized(t, "{\"opaque\": " + std::to_string(t.task_id()) + "}"));
    }
    out = send(right);
    ASSERT_TRUE(out.ok()) << out.status();
    for (const auto& o : out->outcomes()) {
      EXPECT_TRUE(o.accepted()) << o.error_message();
      completed += o.accepted() ? 1 : 0;
    }
    tasks = held;
    tasks.insert(tasks.end(), out->next_tasks().begin(), out->next_tasks().end());
    held.clear();
  }
  EXPECT_EQ(completed, 11);
  auto status = coordinator_->GetJob(job);
  EXPECT_EQ(status->state(), v1::JOB_STATE_DONE) << status->reason();
  auto solutions = store_->GetSolutions(std::stoll(job));
  ASSERT_TRUE(solutions.ok());
  ASSERT_EQ(solutions->size(), 11u);
  for (const auto& row : *solutions) {
    if (row.task_id == nominal->task().task_id()) continue;
    EXPECT_EQ(row.solution.result_json, "{\"opaque\": " + std::to_string(row.task_id) + "}");
    EXPECT_EQ(row.solution.iterations, 4);
    EXPECT_EQ(row.solution.residual_norm, 2.5e-13);
    EXPECT_EQ(row.solution.wall_s, 0.5);
    EXPECT_EQ(row.solution.termination, "converged");
  }
}

// A converged neighbor result is stored without its solution (its nodes:
// nothing reads them), however it comes: in a batch with its summary or
// without, or through CompleteTask; a failed one as received (its nodes are
// its diagnostics). RegisterWorker tells workers they may send converged
// results so.
TEST_F(CoordinatorTest, AConvergedNeighborResultIsStoredWithoutItsSolutionAndAFailedOneWhole) {
  const std::string job = Submit(2);  // the nominal and 2 x 5 neighbor tasks
  v1::RegisterWorkerRequest registration;
  registration.set_hostname("a");
  registration.set_threads(1);
  auto registered = coordinator_->RegisterWorker(registration);
  ASSERT_TRUE(registered.ok()) << registered.status();
  EXPECT_TRUE(registered->converged_results_without_solution());
  const std::string w = registered->worker_id();
  secrets_[w] = registered->worker_secret();
  auto nominal = Lease(w);
  ASSERT_TRUE(nominal.ok() && nominal->has_task());
  ASSERT_TRUE(Complete(w, nominal->task(), NominalResult(2))->accepted());

  std::vector<v1::Task> tasks;
  for (int i = 0; i < 10 && tasks.size() < 10u; ++i) {
    v1::LeaseTaskRequest lease;
    lease.set_worker_id(w);
    lease.set_worker_secret(Secret(w));
    lease.set_max_tasks(16);
    auto leased = coordinator_->LeaseTask(lease, nullptr);
    ASSERT_TRUE(leased.ok()) << leased.status();
    if (!leased->has_task()) break;
    tasks.push_back(leased->task());
    for (const v1::Task& t : leased->more_tasks()) tasks.push_back(t);
  }
  ASSERT_EQ(tasks.size(), 10u);
  // Documents as the core's: the task, the outcome, the solution in the middle.
  const auto document = [](const v1::Task& t, bool converged) {
    return nlohmann::json{{"converged", converged},
                          {"solution", {{"node_times_s", {0.0, 1.0}}, {"nodes", {{1.5, -2.5}}}}},
                          {"task", nlohmann::json::parse(t.payload_json())}}
        .dump();
  };
  const auto result = [&](const v1::Task& t, bool converged, bool with_summary) {
    v1::TaskResult r;
    r.set_task_id(t.task_id());
    r.set_attempt(t.attempt());
    r.set_result_json(document(t, converged));
    r.set_wall_s(0.75);
    if (with_summary) {
      const nlohmann::json payload = nlohmann::json::parse(t.payload_json());
      v1::ResultSummary* s = r.mutable_summary();
      s->set_grid_index(payload.value("grid_index", -1));
      s->set_heading_index(payload.value("heading_index", 0));
      s->set_perturbation(payload.value("perturbation", std::string()));
      s->set_converged(converged);
      s->set_termination(converged ? "converged" : "max_iterations");
      s->set_iterations(4);
      s->set_solve_wall_s(0.5);
    }
    return r;
  };
  const auto send = [&](const std::vector<v1::TaskResult>& results) {
    v1::CompleteTasksRequest request;
    request.set_worker_id(w);
    request.set_worker_secret(Secret(w));
    for (const v1::TaskResult& r : results) *request.add_results() = r;
    auto out = coordinator_->CompleteTasks(request);
    ASSERT_TRUE(out.ok()) << out.status();
    for (const auto& o : out->outcomes()) EXPECT_TRUE(o.accepted()) << o.error_message();
  };
  // Which tasks fail: 2 (a summary), 4 (none), 6 (CompleteTask).
  const std::set<int> failed = {2, 4, 6};
  send({result(tasks[0], true, true), result(tasks[1], true, true), result(tasks[2], false, true)});
  send({result(tasks[3], true, false), result(tasks[4], false, false)});
  for (int i : {5, 6}) {
    auto done = Complete(w, tasks[i], document(tasks[i], !failed.count(i)));
    ASSERT_TRUE(done.ok()) << done.status();
    EXPECT_TRUE(done->accepted());
  }
  send({result(tasks[7], true, true), result(tasks[8], true, false), result(tasks[9], true, true)});

  auto solutions = store_->GetSolutions(std::stoll(job));
  ASSERT_TRUE(solutions.ok()) << solutions.status();
  ASSERT_EQ(solutions->size(), 11u);
  for (int i = 0; i < 10; ++i) {
    SCOPED_TRACE(absl::StrCat("task ", i, failed.count(i) ? " (failed)" : " (converged)"));
    const auto row = std::find_if(solutions->begin(), solutions->end(),
                                  [&](const storage::SolutionRow& r) {
                                    return r.task_id == tasks[i].task_id();
                                  });
    ASSERT_NE(row, solutions->end());
    const std::string sent = document(tasks[i], !failed.count(i));
    EXPECT_EQ(row->solution.converged, !failed.count(i));
    if (failed.count(i)) {
      EXPECT_EQ(row->solution.result_json, sent);
    } else {
      nlohmann::json expected = nlohmann::json::parse(sent);
      expected.erase("solution");
      EXPECT_EQ(row->solution.result_json, expected.dump());
    }
  }
  // The nominal's document as received.
  for (const auto& row : *solutions) {
    if (row.task_id == nominal->task().task_id()) {
      EXPECT_EQ(row.solution.result_json, NominalResult(2));
    }
  }
}

// A batch's next tasks are leased in the batch's transaction. When the call
// fails after that (here: the batch ends its job, whose table cannot be
// stored), they go back to the queue with their attempts instead of waiting
// for their leases to expire; the batch's results stay stored.
TEST_F(CoordinatorTest, TasksLeasedWithABatchWhoseCallFailsGoBackToTheQueue) {
  const std::string a = Submit(2);  // 10 neighbor tasks
  const std::string b = Submit(2);
  const std::string w = Register("a");
  v1::LeaseTaskRequest lease;
  lease.set_worker_id(w);
  lease.set_worker_secret(Secret(w));
  lease.set_max_tasks(8);
  auto nominal = coordinator_->LeaseTask(lease, nullptr);
  ASSERT_TRUE(nominal.ok() && nominal->has_task()) << nominal.status();
  ASSERT_EQ(nominal->task().job_id(), a);
  v1::CompleteTaskRequest planned;
  planned.set_worker_id(w);
  planned.set_worker_secret(Secret(w));
  planned.set_task_id(nominal->task().task_id());
  planned.set_attempt(nominal->task().attempt());
  planned.set_result_json(NominalResult(2));
  ASSERT_TRUE(coordinator_->CompleteTask(planned).ok());
  std::vector<v1::Task> neighbors;
  while (neighbors.size() < 10) {
    auto more = coordinator_->LeaseTask(lease, nullptr);
    ASSERT_TRUE(more.ok() && more->has_task()) << more.status();
    neighbors.push_back(more->task());
    for (const v1::Task& t : more->more_tasks()) neighbors.push_back(t);
  }
  ASSERT_EQ(neighbors.size(), 10u);
  for (const v1::Task& t : neighbors) ASSERT_EQ(t.job_id(), a);
  v1::CompleteTasksRequest last;
  last.set_worker_id(w);
  last.set_worker_secret(Secret(w));
  for (const v1::Task& t : neighbors) {
    v1::TaskResult* r = last.add_results();
    r->set_task_id(t.task_id());
    r->set_attempt(t.attempt());
    r->set_result_json("{}");
  }
  last.mutable_lease_next()->set_max_tasks(8);
  store_->SetFaultInjector([](std::string_view sql) {
    return sql.find("INSERT INTO spline_tables") != std::string_view::npos
               ? absl::UnavailableError("injected: table not stored")
               : absl::OkStatus();
  });
  auto failed = coordinator_->CompleteTasks(last);
  store_->SetFaultInjector(nullptr);
  EXPECT_EQ(failed.status().code(), absl::StatusCode::kUnavailable) << failed.status();
  EXPECT_EQ(store_->GetJob(std::stoll(a))->tasks_done, 11);  // the results are stored
  // Job b's nominal, leased with the batch, is queued again, its attempt not
  // spent: the next lease is its first attempt.
  auto job_b = store_->GetJob(std::stoll(b));
  ASSERT_TRUE(job_b.ok()) << job_b.status();
  EXPECT_EQ(job_b->tasks_running, 0);
  EXPECT_EQ(job_b->tasks_queued, 1);
  auto again = coordinator_->LeaseTask(lease, nullptr);
  ASSERT_TRUE(again.ok() && again->has_task()) << again.status();
  EXPECT_EQ(again->task().job_id(), b);
  EXPECT_EQ(again->task().attempt(), 1);
  EXPECT_THAT(store_->GetTask(again->task().task_id())->error, HasSubstr("not sent"));
}

// The secret check reads the worker's row once; later calls use the copy in
// memory (the store's row never changes).
TEST_F(CoordinatorTest, WorkerSecretsAreReadFromTheStoreOnce) {
  const std::string w = Register("a");
  // A coordinator of the same store that has not seen the registration.
  Coordinator other(store_.get(), &numerics_, options_);
  v1::HeartbeatRequest beat;
  beat.set_worker_id(w);
  beat.set_worker_secret(Secret(w));
  ASSERT_TRUE(other.Heartbeat(beat).ok());
  int reads = 0;
  store_->SetFaultInjector([&](std::string_view sql) {
    if (sql.find("secret_sha256 FROM workers") != std::string_view::npos) ++reads;
    return absl::OkStatus();
  });
  for (int i = 0; i < 5; ++i) ASSERT_TRUE(other.Heartbeat(beat).ok());
  beat.set_worker_secret(std::string(64, '0'));
  EXPECT_EQ(other.Heartbeat(beat).status().code(), absl::StatusCode::kPermissionDenied);
  store_->SetFaultInjector(nullptr);
  EXPECT_EQ(reads, 0);
}

// While a job runs, its changes within watch_min_interval_ms reach a watcher
// as one status; its end is sent at once, not after the interval.
TEST_F(CoordinatorTest, WatchCoalescesProgressButSendsTheEndAtOnce) {
  options_.watch_min_interval_ms = 5000;
  options_.watch_poll_ms = 10000;
  coordinator_ = std::make_unique<Coordinator>(store_.get(), &numerics_, options_);
  const std::string job = Submit(4);
  const std::string w = Register("a");
  using Clock = std::chrono::steady_clock;
  std::vector<v1::JobStatus> seen;
  Clock::time_point done_seen;
  std::thread watcher([&] {
    absl::Status s = coordinator_->WatchJob(
        job,
        [&](const v1::JobStatus& st) {
          seen.push_back(st);
          done_seen = Clock::now();
          return true;
        },
        nullptr);
    EXPECT_TRUE(s.ok()) << s;
  });
  std::this_thread::sleep_for(std::chrono::milliseconds(30));
  int tasks = 0;
  RunAll({w}, [&](const v1::Task& t) {
    ++tasks;
    return t.kind() == v1::TASK_KIND_NOMINAL ? NominalResult(4) : std::string("{}");
  });
  const Clock::time_point finished = Clock::now();
  watcher.join();
  ASSERT_GE(tasks, 20);  // each lease and completion is a change
  ASSERT_FALSE(seen.empty());
  EXPECT_EQ(seen.back().state(), v1::JOB_STATE_DONE);
  // The first status, at most one coalesced progress status, and the end.
  EXPECT_LE(seen.size(), 3u);
  // Sent at once: long before the 5 s interval (or the 10 s poll) is over.
  EXPECT_LT(std::chrono::duration<double>(done_seen - finished).count(), 2.0);
}

TEST_F(CoordinatorTest, RecoverReducesJobsLeftUnreducedByACrash) {
  const std::string job = Submit(2);
  const std::string w = Register("a");
  // A "previous process" completed every task through the store directly and
  // died before reducing.
  const int64_t id = std::stoll(job);
  auto lease = store_->LeaseTask(w, now_ms_, kLeaseMs);
  storage::SolutionRecord s;
  s.converged = true;
  s.result_json = NominalResult(2);
  storage::TaskRecord nominal = **lease;
  auto plan = numerics_.PlanNeighbors(nominal, NominalResult(2), "{}");
  storage::CompletionEffects effects{plan->tasks, plan->grid_json};
  ASSERT_TRUE(store_->CompleteTask(w, nominal.id, s, effects, now_ms_).ok());
  s.result_json = "{}";
  while (true) {
    auto t = store_->LeaseTask(w, now_ms_, kLeaseMs);
    if (!t->has_value()) break;
    ASSERT_TRUE(store_->CompleteTask(w, (*t)->id, s, {}, now_ms_).ok());
  }
  EXPECT_EQ(coordinator_->GetJob(job)->state(), v1::JOB_STATE_RUNNING);
  ASSERT_TRUE(coordinator_->Recover().ok());
  EXPECT_EQ(coordinator_->GetJob(job)->state(), v1::JOB_STATE_DONE);
  EXPECT_TRUE(store_->GetTable(id).ok());
}

}  // namespace
}  // namespace gtgen::server
