#include "core/run_local.h"

#include <algorithm>
#include <chrono>
#include <condition_variable>
#include <deque>
#include <mutex>
#include <thread>
#include <vector>

#include "core/heading_lattice.h"
#include "core/neighbor_solve.h"
#include "core/nominal_solve.h"
#include "core/table_reduction.h"
#include "core/task_documents.h"

namespace gtgen::core {

namespace {

// The neighbor phase's queue: the planned tasks, and for a 3-D job the
// member tasks of each heading chain as soon as the chain is solved (the
// chains first: they are the longest tasks and unlock the rest).
class TaskQueue {
 public:
  explicit TaskQueue(std::vector<NeighborTask> tasks) {
    std::stable_partition(tasks.begin(), tasks.end(), [](const NeighborTask& t) {
      return t.perturbation == Perturbation::kHeadingChain;
    });
    queue_.assign(tasks.begin(), tasks.end());
  }
  // The next task, or false once every task is done.
  bool Next(NeighborTask* task) {
    std::unique_lock<std::mutex> lock(mutex_);
    ready_.wait(lock, [&] { return !queue_.empty() || running_ == 0; });
    if (queue_.empty()) return false;
    *task = queue_.front();
    queue_.pop_front();
    ++running_;
    return true;
  }
  void Done(const std::vector<NeighborTask>& follow_ups) {
    std::lock_guard<std::mutex> lock(mutex_);
    queue_.insert(queue_.end(), follow_ups.begin(), follow_ups.end());
    --running_;
    ++done_;
    ready_.notify_all();
  }
  size_t done() const { return done_; }
  size_t known() const { return done_ + running_ + queue_.size(); }

 private:
  std::mutex mutex_;
  std::condition_variable ready_;
  std::deque<NeighborTask> queue_;
  int running_ = 0;
  size_t done_ = 0;
};

}  // namespace

absl::StatusOr<GainTable> RunLocal(const Aircraft& aircraft, const ProblemOptions& options,
                                   int threads, const ProgressFn& progress) {
  const auto start = std::chrono::steady_clock::now();
  auto nominal = SolveNominal(aircraft, options, progress, std::max(1, threads));
  if (!nominal.ok()) return nominal.status();
  const bool lattice = IsLatticeJob(options);
  TaskQueue queue(PlanTasksAfterNominal(options, *nominal));
  std::mutex results_mutex;
  std::vector<NeighborResult> results;
  std::vector<HeadingChainResult> chains(nominal->grid.size());
  absl::Status chain_error;
  auto worker = [&]() {
    NeighborTask task;
    while (queue.Next(&task)) {
      std::vector<NeighborTask> follow_ups;
      if (task.perturbation == Perturbation::kHeadingChain) {
        auto chain = SolveHeadingChain(aircraft, options, *nominal, task.grid_index);
        std::lock_guard<std::mutex> lock(results_mutex);
        if (chain.ok()) {
          follow_ups = PlanMemberTasks(*chain);
          chains[task.grid_index] = *std::move(chain);
        } else if (chain_error.ok()) {
          chain_error = chain.status();
        }
      } else {
        const HeadingMember* centre = nullptr;
        if (lattice && IsLatticeNeighbor(options, task)) {
          std::lock_guard<std::mutex> lock(results_mutex);
          centre = &chains[task.grid_index].members[task.heading_index];
        }
        NeighborResult r = IsLatticeNeighbor(options, task)
                               ? SolveLatticeNeighbor(aircraft, options, *nominal, centre, task)
                               : SolveNeighbor(aircraft, options, *nominal, task);
        std::lock_guard<std::mutex> lock(results_mutex);
        results.push_back(std::move(r));
      }
      queue.Done(follow_ups);
      if (progress) {
        std::lock_guard<std::mutex> lock(results_mutex);
        progress("neighbors", static_cast<double>(queue.done()) / queue.known());
      }
    }
  };
  std::vector<std::thread> pool;
  for (int t = 1; t < std::max(1, threads); ++t) pool.emplace_back(worker);
  worker();
  for (auto& th : pool) th.join();
  if (!chain_error.ok()) return chain_error;
  // One order whatever the threads did (the reduction is order-independent;
  // the statistics' medians and sums are too, up to the sum's rounding).
  std::sort(results.begin(), results.end(), [](const NeighborResult& a, const NeighborResult& b) {
    return std::make_tuple(a.task.heading_index, a.task.grid_index,
                           static_cast<int>(a.task.perturbation)) <
           std::make_tuple(b.task.heading_index, b.task.grid_index,
                           static_cast<int>(b.task.perturbation));
  });
  auto table = lattice ? ReduceToLatticeTable(aircraft, options, *nominal, results, chains)
                       : ReduceToGainTable(aircraft, options, *nominal, results);
  if (!table.ok()) return table.status();
  nlohmann::json meta = table->metadata();
  meta["solves"]["wall_s"] =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return table->WithMetadata(std::move(meta));
}

}  // namespace gtgen::core
