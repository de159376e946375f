// RAII wrapper of SUNDIALS CVODES (6.4) for the project's initial-value
// problems: Adams-Moulton (orders 1-12), Newton corrector with a dense linear
// solver and a user Jacobian, and optional forward sensitivities with respect
// to the initial vector (staggered corrector, analytic sensitivity RHS
// s' = J(y) s, error control on the sensitivities).
// Tolerances: relative `rtol` and absolute `atol[i]` per component (caller's
// units). Integration may run forward or backward in time.
// Not thread-safe: one instance per thread (each owns its SUNContext).
#ifndef GTGEN_CORE_INTEGRATOR_H_
#define GTGEN_CORE_INTEGRATOR_H_

#include <functional>
#include <memory>
#include <vector>

#include <Eigen/Core>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "core/cancellation.h"

namespace gtgen::core {

struct IntegratorOptions {
  double rtol = 1e-11;
  std::vector<double> atol;   // one per component
  long max_steps = 500000;    // per Integrate call
  int sensitivities = 0;      // number of columns of the sensitivity matrix (0: none)
  int max_order = 12;
  // Include the sensitivities in the local error test. Off, the step sizes
  // follow the state alone (2-3x cheaper; Newton needs only a good Jacobian);
  // on for derivatives that are results (the implicit-function gains).
  bool sensitivity_error_control = true;
  // Checked before each Integrate call and at each right-hand-side call in
  // it (core/cancellation.h); once set, Integrate returns CANCELLED. Null:
  // the flag in scope on the thread calling Create (CurrentCancellation()),
  // possibly none. Must outlive the integrator.
  const Cancellation* cancel = nullptr;
};

struct IntegratorStats {
  long steps = 0;
  long rhs_evaluations = 0;
  long jacobian_evaluations = 0;  // including those for the sensitivity RHS
};

// y' = f(t, y). Returns 0 on success, > 0 for a recoverable failure (CVODES
// retries with a smaller step), < 0 to stop.
using RhsFn = std::function<int(double t, const double* y, double* ydot)>;
// J = df/dy, column-major n x n.
using JacobianFn = std::function<int(double t, const double* y, double* jac)>;

class OdeIntegrator {
 public:
  // n >= 1; jacobian must be given (used by the corrector and, with
  // sensitivities, for s' = J s). INVALID_ARGUMENT if sizes disagree.
  static absl::StatusOr<std::unique_ptr<OdeIntegrator>> Create(int n, RhsFn rhs,
                                                               JacobianFn jacobian,
                                                               IntegratorOptions options);
  ~OdeIntegrator();
  OdeIntegrator(const OdeIntegrator&) = delete;
  OdeIntegrator& operator=(const OdeIntegrator&) = delete;

  // Integrates from (t0, y0) to t1 exactly (stop time). With sensitivities,
  // s0 (n x ns) is the initial sensitivity matrix and *s1 receives the final
  // one. If `samples` is given, every internal step (t, y) is appended (t0
  // included). Errors: INTERNAL naming the CVODES call, its flag name and t;
  // CANCELLED once IntegratorOptions::cancel is set.
  absl::Status Integrate(double t0, const Eigen::VectorXd& y0, double t1, Eigen::VectorXd* y1,
                         const Eigen::MatrixXd* s0 = nullptr, Eigen::MatrixXd* s1 = nullptr,
                         std::vector<std::pair<double, Eigen::VectorXd>>* samples = nullptr);

  // Changes IntegratorOptions::sensitivity_error_control for later calls.
  void set_sensitivity_error_control(bool on);

  const IntegratorStats& stats() const { return stats_; }
  int size() const { return n_; }

  struct Impl;

 private:
  OdeIntegrator() = default;
  int n_ = 0;
  IntegratorStats stats_;
  std::unique_ptr<Impl> impl_;
};

}  // namespace gtgen::core

#endif  // GTGEN_CORE_INTEGRATOR_H_
