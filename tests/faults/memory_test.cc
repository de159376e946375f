// Issue 19, item 3: bounded memory. The coordinator's cache of job contexts
// (aircraft document + nominal result, sent with a job's tasks) and of parsed
// tables is an LRU bounded by CoordinatorOptions::cache_budget_bytes: job
// after job with a 4 MiB aircraft document, the cached bytes stay within the
// budget and the process's resident memory does not grow with the number of
// jobs (12 jobs of 13.6 MB documents took it from 18 to 548 MiB before).
// Aircraft documents with files their aircraft_json does not name are refused
// (bad_input_test.cc, UnreferencedFile).
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <malloc.h>

#include <fstream>
#include <nlohmann/json.hpp>
#include <string>

#include "absl/strings/str_cat.h"
#include "server/service.h"
#include "tests/faults/faults_testing.h"
#include "tests/testing/fake_job_numerics.h"

namespace gtgen::faults {
namespace {

using ::testing::HasSubstr;

constexpr size_t kMiB = size_t{1} << 20;
constexpr size_t kBudget = 8 * kMiB;      // the coordinator's cache budget here
constexpr size_t kTableBytes = 4 * kMiB;  // the aircraft's one table file
constexpr int kJobs = 36;                 // 144 MiB of contexts in all
constexpr int kWarmUpJobs = 8;            // the resident set is measured from here on
// Growth of the resident set over the jobs after the warm-up: the budget plus
// room for the allocator's arenas (the resident set wanders by 10 to 30 MiB
// from job to job here, under load), well below the 112 MiB that caching
// every one of those 28 jobs' contexts adds (131 MiB measured).
constexpr size_t kMaxGrowth = kBudget + 48 * kMiB;

size_t ResidentBytes() {
  malloc_trim(0);
  std::ifstream status("/proc/self/status");
  std::string line;
  while (std::getline(status, line)) {
    if (line.rfind("VmRSS:", 0) == 0) return std::stoull(line.substr(6)) * 1024;
  }
  return 0;
}

TEST(BoundedMemory, JobContextCacheStaysWithinItsBudget) {
  // Large blocks straight from and back to the kernel, so that the resident
  // set shows what is held (no dynamic mmap threshold).
  mallopt(M_MMAP_THRESHOLD, 256 * 1024);
  TempDir dir;
  server::ServerConfig config;
  config.db_path = dir.Path("gtgen.db");
  config.listen = "127.0.0.1:0";
  config.coordinator.cache_budget_bytes = kBudget;
  auto server =
      server::CoordinatorServer::Start(config, std::make_unique<testing::FakeJobNumerics>());
  ASSERT_TRUE(server.ok()) << server.status();
  auto channel = grpc::CreateCustomChannel((*server)->address(), grpc::InsecureChannelCredentials(),
                                           BigMessages());
  auto client = v1::GainTableService::NewStub(channel);
  auto workers = v1::WorkerService::NewStub(channel);
  v1::RegisterWorkerResponse w;
  {
    grpc::ClientContext c;
    SetDeadline(&c);
    ASSERT_TRUE(workers->RegisterWorker(&c, v1::RegisterWorkerRequest(), &w).ok());
  }
  auto lease = [&](v1::LeaseTaskResponse* out) {
    v1::LeaseTaskRequest r;
    r.set_worker_id(w.worker_id());
    r.set_worker_secret(w.worker_secret());
    grpc::ClientContext c;
    SetDeadline(&c, 30000);
    return workers->LeaseTask(&c, r, out);
  };
  size_t resident_after_warm_up = 0;
  for (int i = 0; i < kJobs; ++i) {
    SCOPED_TRACE(absl::StrCat("job ", i + 1));
    // A document of its own per job (stored once each), 4 MiB of table.
    v1::SubmitJobRequest submit;
    submit.mutable_options()->set_grid_points(2);
    v1::AircraftDocument* d = submit.mutable_aircraft()->mutable_document();
    d->set_aircraft_json(
        nlohmann::json{{"name", absl::StrCat("big-", i)}, {"tables", {{"cd0", "cd0.csv"}}}}.dump());
    (*d->mutable_files())["cd0.csv"] = std::string(kTableBytes, static_cast<char>('a' + i % 26));
    v1::SubmitJobResponse job;
    {
      grpc::ClientContext c;
      SetDeadline(&c, 30000);
      const grpc::Status s = client->SubmitJob(&c, submit, &job);
      ASSERT_TRUE(s.ok()) << s.error_message();
    }
    // The nominal, then one neighbor task: its context (with the nominal
    // result) is cached.
    v1::LeaseTaskResponse nominal;
    ASSERT_TRUE(lease(&nominal).ok());
    ASSERT_TRUE(nominal.has_task());
    ASSERT_EQ(nominal.task().job_id(), job.job_id());
    {
      v1::CompleteTaskRequest r;
      r.set_worker_id(w.worker_id());
      r.set_worker_secret(w.worker_secret());
      r.set_task_id(nominal.task().task_id());
      r.set_attempt(nominal.task().attempt());
      r.set_result_json("{\"grid_points\": 2}");
      v1::CompleteTaskResponse out;
      grpc::ClientContext c;
      SetDeadline(&c, 30000);
      ASSERT_TRUE(workers->CompleteTask(&c, r, &out).ok());
    }
    v1::LeaseTaskResponse neighbor;
    ASSERT_TRUE(lease(&neighbor).ok());
    ASSERT_TRUE(neighbor.has_task());
    ASSERT_EQ(neighbor.task().context().aircraft().files().at("cd0.csv").size(), kTableBytes);
    // Cancelled, so that the next lease is the next job's.
    {
      v1::CancelJobRequest r;
      r.set_job_id(job.job_id());
      v1::JobStatus out;
      grpc::ClientContext c;
      SetDeadline(&c);
      ASSERT_TRUE(client->CancelJob(&c, r, &out).ok());
    }
    const auto stats = (*server)->coordinator()->cache_stats();
    EXPECT_LE(stats.bytes, kBudget);
    if (i + 1 == kWarmUpJobs) resident_after_warm_up = ResidentBytes();
  }
  const size_t resident = ResidentBytes();
  const auto stats = (*server)->coordinator()->cache_stats();
  std::cerr << "  resident " << resident_after_warm_up / kMiB << " MiB after " << kWarmUpJobs
            << " jobs, " << resident / kMiB << " MiB after " << kJobs << " jobs; cache "
            << stats.bytes / kMiB
            << " MiB in " << stats.entries << " entries, " << stats.evictions << " evictions\n";
  EXPECT_LE(stats.bytes, kBudget);
  EXPECT_GT(stats.evictions, 0u);
  EXPECT_LT(resident, resident_after_warm_up + kMaxGrowth)
      << "resident set grew by " << (resident - resident_after_warm_up) / kMiB << " MiB over "
      << kJobs - kWarmUpJobs << " jobs of " << kTableBytes / kMiB << " MiB";
  (*server)->Shutdown();
}

}  // namespace
}  // namespace gtgen::faults
