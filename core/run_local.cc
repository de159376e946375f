#include "core/run_local.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <mutex>
#include <thread>
#include <vector>

#include "core/neighbor_solve.h"
#include "core/nominal_solve.h"
#include "core/table_reduction.h"

namespace gtgen::core {

absl::StatusOr<GainTable> RunLocal(const Aircraft& aircraft, const ProblemOptions& options,
                                   int threads, const ProgressFn& progress) {
  const auto start = std::chrono::steady_clock::now();
  auto nominal = SolveNominal(aircraft, options, progress, std::max(1, threads));
  if (!nominal.ok()) return nominal.status();
  const std::vector<NeighborTask> tasks = PlanNeighborTasks(*nominal);
  std::vector<NeighborResult> results(tasks.size());
  std::atomic<size_t> next{0};
  std::atomic<size_t> done{0};
  std::mutex progress_mutex;
  auto worker = [&]() {
    for (size_t i = next++; i < tasks.size(); i = next++) {
      results[i] = SolveNeighbor(aircraft, options, *nominal, tasks[i]);
      const size_t d = ++done;
      if (progress) {
        std::lock_guard<std::mutex> lock(progress_mutex);
        progress("neighbors", static_cast<double>(d) / tasks.size());
      }
    }
  };
  std::vector<std::thread> pool;
  for (int t = 1; t < std::max(1, threads); ++t) pool.emplace_back(worker);
  worker();
  for (auto& th : pool) th.join();
  auto table = ReduceToGainTable(aircraft, options, *nominal, results);
  if (!table.ok()) return table.status();
  nlohmann::json meta = table->metadata();
  meta["solves"]["wall_s"] =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return GainTable::Create(table->dash(), table->points(), meta);
}

}  // namespace gtgen::core
