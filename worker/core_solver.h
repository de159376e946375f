// TaskSolver on the numerical core: core::SolveNominal for nominal tasks,
// core::SolveNeighbor for neighbor tasks. Parsed aircraft models, options and
// nominal results are cached per job (the 8 jobs used most recently).
// Thread-safe. A nominal task integrates the arcs of its shooting evaluations
// on `nominal_threads` threads (its result is bit-identical for any count):
// the other tasks of its job cannot start before it is done, so it may take
// the machine's cores.
#ifndef GTGEN_WORKER_CORE_SOLVER_H_
#define GTGEN_WORKER_CORE_SOLVER_H_

#include <cstdint>
#include <map>
#include <memory>
#include <mutex>
#include <string>

#include "absl/base/thread_annotations.h"
#include "core/aircraft.h"
#include "core/heading_lattice.h"
#include "core/problem_options.h"
#include "core/task_results.h"
#include "worker/solver.h"

namespace gtgen::worker {

class CoreSolver : public TaskSolver {
 public:
  explicit CoreSolver(int nominal_threads = 1) : nominal_threads_(nominal_threads) {}
  // CANCELLED if the flag in scope (core::ScopedCancellation, set by the
  // worker for a lost task) stopped the solve.
  absl::StatusOr<std::string> Solve(const v1::Task& task, const v1::JobContext& context) override;

 private:
  absl::StatusOr<std::string> SolveTask(const v1::Task& task, const v1::JobContext& context);
  struct JobModel {
    core::Aircraft aircraft;
    core::ProblemOptions options;
    std::shared_ptr<const core::NominalResult> nominal;  // null until known
    // The arc matrices of this job's lattice members, for the six neighbor
    // tasks of each lattice point (integrated once, not six times).
    // (Shared by the copies of the model, which are of the same job.)
    std::shared_ptr<core::MemberTransitionCache> transitions =
        std::make_shared<core::MemberTransitionCache>();
  };
  // core::ReuseNominal on the context's reusable nominal.
  absl::StatusOr<core::NominalResult> ReuseStoredNominal(const JobModel& model,
                                                         const v1::JobContext& context) const;
  // The parsed model of `context`'s job (parsing once per job).
  absl::StatusOr<std::shared_ptr<JobModel>> Model(const v1::JobContext& context, bool need_nominal);

  struct CachedModel {
    std::shared_ptr<JobModel> model;
    uint64_t last_used = 0;  // the value of uses_ at its last use
  };

  const int nominal_threads_;
  std::mutex mu_;
  // By job id, at most kMaxCachedJobs (core_solver.cc); when full, the job
  // used least recently is evicted for a new one.
  std::map<std::string, CachedModel> models_ ABSL_GUARDED_BY(mu_);
  uint64_t uses_ ABSL_GUARDED_BY(mu_) = 0;  // models looked up so far: the clock of last_used
};

}  // namespace gtgen::worker

#endif  // GTGEN_WORKER_CORE_SOLVER_H_
