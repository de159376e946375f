// Cancellation of a running solve (issue 19, item 4): a flag that the owner of
// a task sets (the worker, when its heartbeat learns that the task's lease is
// gone or its job cancelled) and that the numerics check between units of
// work: before every integration (OdeIntegrator::Integrate, and every
// right-hand-side call inside one), before every Newton iteration
// (ShootingSolverT::Solve, Termination::kCancelled) and so between the arcs,
// the continuation steps and the neighbor attempts built on them. A check is
// one relaxed atomic load: results are bit-identical with or without a flag,
// and a flag that is never set changes nothing.
//
// The flag reaches the solvers through their options (IntegratorOptions::cancel,
// ShootingOptionsT::cancel). An option left null takes the flag in scope on
// the thread that creates the solver (ScopedCancellation), so that a caller
// of SolveNominal / SolveTaskPayload cancels every solver made beneath it
// without each layer passing it on; the solver's lane threads share the flag
// of the thread that made them.
// Thread-safe: Cancel() and cancelled() from any thread.
#ifndef GTGEN_CORE_CANCELLATION_H_
#define GTGEN_CORE_CANCELLATION_H_

#include <atomic>

#include "absl/status/status.h"

namespace gtgen::core {

class Cancellation {
 public:
  Cancellation() = default;
  Cancellation(const Cancellation&) = delete;
  Cancellation& operator=(const Cancellation&) = delete;

  // Asks every solve checking this flag to stop. Irreversible.
  void Cancel() { cancelled_.store(true, std::memory_order_relaxed); }
  bool cancelled() const { return cancelled_.load(std::memory_order_relaxed); }

 private:
  std::atomic<bool> cancelled_{false};
};

// True if `c` is set (false for null).
inline bool IsCancelled(const Cancellation* c) { return c != nullptr && c->cancelled(); }

// The flag in scope on this thread (null if none): what solvers created on
// it check when their options give none.
const Cancellation* CurrentCancellation();

// Puts `flag` in scope on this thread for the object's lifetime (nested
// scopes restore the outer flag). `flag` must outlive the scope and every
// solver created within it.
class ScopedCancellation {
 public:
  explicit ScopedCancellation(const Cancellation* flag);
  ~ScopedCancellation();
  ScopedCancellation(const ScopedCancellation&) = delete;
  ScopedCancellation& operator=(const ScopedCancellation&) = delete;

 private:
  const Cancellation* outer_;
};

// CANCELLED "<where>: cancelled (the task's lease is gone or its job was
// cancelled)".
absl::Status CancelledError(const char* where);

}  // namespace gtgen::core

#endif  // GTGEN_CORE_CANCELLATION_H_
