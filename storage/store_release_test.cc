// Store::FailTask with `released` (a stopping worker gives a lease back,
// issue 18) and Store::CountLeasedTasks (a draining coordinator).
#include <string>

#include <gtest/gtest.h>

#include "storage/store.h"

namespace gtgen::storage {
namespace {

constexpr int kMaxAttempts = 2;
constexpr int64_t kLeaseMs = 1000;

std::unique_ptr<Store> OpenMemory() {
  auto store = Store::Open(":memory:");
  EXPECT_TRUE(store.ok()) << store.status();
  return std::move(*store);
}

int64_t CreateJob(Store* store) {
  NewTask nominal;
  nominal.payload_json = R"({"heading_to_go_deg": 0})";
  AircraftRecord aircraft{"test-jet", R"({"name": "test-jet"})", {}};
  auto id = store->CreateJob(aircraft, R"({"grid_points": 2})", 11, {nominal}, 1000);
  EXPECT_TRUE(id.ok()) << id.status();
  return *id;
}

TEST(StoreRelease, AGivenBackLeaseIsRequeuedAtOnceAndNotCountedAsAnAttempt) {
  auto store = OpenMemory();
  const int64_t job = CreateJob(store.get());
  auto w = store->RegisterWorker("h", 1, 1, 1000);
  ASSERT_TRUE(w.ok());
  // Given back more often than max_attempts: never fails the job.
  for (int round = 0; round < 3 * kMaxAttempts; ++round) {
    auto leased = store->LeaseTask(*w, 2000, kLeaseMs);
    ASSERT_TRUE(leased.ok() && leased->has_value()) << round;
    EXPECT_EQ((*leased)->attempts, 1) << "round " << round;
    auto n = store->CountLeasedTasks();
    ASSERT_TRUE(n.ok());
    EXPECT_EQ(*n, 1);
    auto requeued = store->FailTask(*w, (*leased)->id, "lease given back unsolved: stopping",
                                    /*permanent=*/true, kMaxAttempts, 2100, (*leased)->attempts,
                                    /*released=*/true);
    ASSERT_TRUE(requeued.ok()) << requeued.status();
    EXPECT_TRUE(*requeued);
    auto task = store->GetTask((*leased)->id);
    ASSERT_TRUE(task.ok());
    EXPECT_EQ(task->state, TaskState::kQueued);
    EXPECT_EQ(task->attempts, 0);
    EXPECT_EQ(task->lease_owner, "");
    n = store->CountLeasedTasks();
    ASSERT_TRUE(n.ok());
    EXPECT_EQ(*n, 0);
  }
  auto j = store->GetJob(job);
  ASSERT_TRUE(j.ok());
  EXPECT_EQ(j->state, JobState::kRunning);
}

TEST(StoreRelease, AFailureStillCountsAndOnlyTheHolderMayGiveBack) {
  auto store = OpenMemory();
  const int64_t job = CreateJob(store.get());
  auto w = store->RegisterWorker("h", 1, 1, 1000);
  auto other = store->RegisterWorker("h", 2, 1, 1000);
  ASSERT_TRUE(w.ok() && other.ok());
  auto leased = store->LeaseTask(*w, 2000, kLeaseMs);
  ASSERT_TRUE(leased.ok() && leased->has_value());
  const int64_t id = (*leased)->id;
  auto refused = store->FailTask(*other, id, "not mine", false, kMaxAttempts, 2100, 1, true);
  EXPECT_EQ(refused.status().code(), absl::StatusCode::kFailedPrecondition);
  // An ordinary retryable failure keeps its attempt: the second one fails the job.
  ASSERT_TRUE(store->FailTask(*w, id, "solver", false, kMaxAttempts, 2100, 1).ok());
  leased = store->LeaseTask(*w, 2200, kLeaseMs);
  ASSERT_TRUE(leased.ok() && leased->has_value());
  EXPECT_EQ((*leased)->attempts, 2);
  auto requeued = store->FailTask(*w, id, "solver", false, kMaxAttempts, 2300, 2);
  ASSERT_TRUE(requeued.ok());
  EXPECT_FALSE(*requeued);
  auto j = store->GetJob(job);
  ASSERT_TRUE(j.ok());
  EXPECT_EQ(j->state, JobState::kFailed);
}

}  // namespace
}  // namespace gtgen::storage
