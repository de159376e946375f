// CoreSolver's per-job model cache (kMaxCachedJobs = 8 jobs): a full cache
// evicts the job used least recently, whatever its id.
//
// How a test sees the cache: a job's cached model holds its nominal result,
// so a neighbor task whose context carries no nominal result gets past the
// model only if its job is cached (FAILED_PRECONDITION "neighbor task without
// the nominal result" otherwise). Its payload is not JSON, so a cached job's
// task stops at INVALID_ARGUMENT before any integration: no numerics run.
#include "worker/core_solver.h"

#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "core/aircraft.h"
#include "core/problem_options.h"
#include "core/result_json.h"
#include "core/task_results.h"
#include "proto/conversion.h"

namespace gtgen::worker {
namespace {

constexpr int kCacheSize = 8;  // kMaxCachedJobs in core_solver.cc

// The smallest nominal result the core reads back: one arc, no grid.
std::string NominalJson() {
  core::NominalResult n;
  n.solution.node_times_s = {0.0, 1.0};
  n.solution.nodes = {Eigen::VectorXd(core::Vec6::Zero())};
  n.arc_transitions = {core::Mat6::Identity()};
  return core::ToJson(n).dump();
}

v1::JobContext Context(const std::string& job_id, bool with_nominal) {
  v1::JobContext context;
  context.set_job_id(job_id);
  auto document = core::Aircraft::BuiltinDocument("f4");
  EXPECT_TRUE(document.ok()) << document.status();
  if (document.ok()) *context.mutable_aircraft() = proto::ToProto(*document);
  context.set_options_json(core::ToJson(core::ProblemOptions{}).dump());
  if (with_nominal) context.set_nominal_result_json(NominalJson());
  return context;
}

v1::Task UnreadableNeighborTask(const std::string& job_id) {
  v1::Task task;
  task.set_task_id(1);
  task.set_job_id(job_id);
  task.set_kind(v1::TASK_KIND_NEIGHBOR);
  task.set_payload_json("not json");
  return task;
}

// Solves a task of `job_id` with its nominal in the context: the job is cached.
void Use(CoreSolver& solver, int job_id) {
  const std::string id = std::to_string(job_id);
  const absl::StatusOr<std::string> r = solver.Solve(UnreadableNeighborTask(id), Context(id, true));
  ASSERT_EQ(r.status().code(), absl::StatusCode::kInvalidArgument) << "job " << id << ": "
                                                                   << r.status();
}

// Whether `job_id`'s model (with its nominal) is cached; using it counts as a use.
bool Cached(CoreSolver& solver, int job_id) {
  const std::string id = std::to_string(job_id);
  const absl::StatusOr<std::string> r =
      solver.Solve(UnreadableNeighborTask(id), Context(id, false));
  EXPECT_TRUE(r.status().code() == absl::StatusCode::kInvalidArgument ||
              r.status().code() == absl::StatusCode::kFailedPrecondition)
      << "job " << id << ": " << r.status();
  return r.status().code() == absl::StatusCode::kInvalidArgument;
}

TEST(CoreSolverCache, TheFixtureNominalDocumentParses) {
  // The nominal of Context() must be readable, or every test below would
  // measure a parse error instead of the cache.
  const auto parsed = core::NominalResultFromJson(nlohmann::json::parse(NominalJson()));
  EXPECT_TRUE(parsed.ok()) << parsed.status();
}

TEST(CoreSolverCache, AJobNotCachedNeedsItsNominalInTheContext) {
  CoreSolver solver;
  EXPECT_FALSE(Cached(solver, 1));
  Use(solver, 1);
  EXPECT_TRUE(Cached(solver, 1));
}

// Jobs 9..16 fill the cache in that order; job 17 evicts job 9, the least
// recently used, not job 10 (the smallest id as text).
TEST(CoreSolverCache, EvictsTheLeastRecentlyUsedJobNotTheSmallestIdAsText) {
  CoreSolver solver;
  for (int job = 9; job < 9 + kCacheSize; ++job) Use(solver, job);
  Use(solver, 9 + kCacheSize);
  EXPECT_FALSE(Cached(solver, 9));
  for (int job = 10; job <= 9 + kCacheSize; ++job) EXPECT_TRUE(Cached(solver, job)) << job;
}

// A job used again moves to the back of the queue: after 1..8, a use of 1
// and then job 9, job 2 is the one evicted.
TEST(CoreSolverCache, AJobUsedAgainIsKeptOverOnesUsedLessRecently) {
  CoreSolver solver;
  for (int job = 1; job <= kCacheSize; ++job) Use(solver, job);
  EXPECT_TRUE(Cached(solver, 1));
  Use(solver, kCacheSize + 1);
  EXPECT_FALSE(Cached(solver, 2));
  EXPECT_TRUE(Cached(solver, 1));
  for (int job = 3; job <= kCacheSize + 1; ++job) EXPECT_TRUE(Cached(solver, job)) << job;
}

}  // namespace
}  // namespace gtgen::worker
