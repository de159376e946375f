#include "core/integrator.h"

#include <cmath>
#include <cstring>
#include <string>

#include <cvodes/cvodes.h>
#include <nvector/nvector_serial.h>
#include <sundials/sundials_context.h>
#include <sunlinsol/sunlinsol_dense.h>
#include <sunmatrix/sunmatrix_dense.h>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"

namespace gtgen::core {

struct OdeIntegrator::Impl {
  int n = 0;
  int ns = 0;
  RhsFn rhs;
  JacobianFn jacobian;
  IntegratorOptions options;
  SUNContext ctx = nullptr;
  void* mem = nullptr;
  N_Vector y = nullptr;
  N_Vector atol = nullptr;
  N_Vector* ys = nullptr;
  N_Vector* atol_s = nullptr;
  SUNMatrix a = nullptr;
  SUNLinearSolver ls = nullptr;
  bool initialized = false;
  bool sens_initialized = false;
  std::string last_error;
  long jacobian_evaluations = 0;
  // Cache of the Jacobian at the last y seen by the sensitivity RHS.
  std::vector<double> cache_y, cache_jac;
  bool cache_valid = false;

  ~Impl() {
    if (ys) N_VDestroyVectorArray(ys, ns);
    if (atol_s) N_VDestroyVectorArray(atol_s, ns);
    if (mem) CVodeFree(&mem);
    if (ls) SUNLinSolFree(ls);
    if (a) SUNMatDestroy(a);
    if (y) N_VDestroy(y);
    if (atol) N_VDestroy(atol);
    if (ctx) SUNContext_Free(&ctx);
  }

  const double* JacobianAt(const double* yv) {
    if (cache_valid && std::memcmp(cache_y.data(), yv, sizeof(double) * n) == 0) {
      return cache_jac.data();
    }
    std::memcpy(cache_y.data(), yv, sizeof(double) * n);
    cache_valid = jacobian(0.0, yv, cache_jac.data()) == 0;
    ++jacobian_evaluations;
    return cache_valid ? cache_jac.data() : nullptr;
  }
};

namespace {

int RhsCallback(realtype t, N_Vector y, N_Vector ydot, void* user_data) {
  auto* impl = static_cast<OdeIntegrator::Impl*>(user_data);
  // Cancelled: stop the integration (CVODES returns CV_RHSFUNC_FAIL).
  if (IsCancelled(impl->options.cancel)) return -1;
  return impl->rhs(t, N_VGetArrayPointer(y), N_VGetArrayPointer(ydot));
}

int JacCallback(realtype, N_Vector y, N_Vector, SUNMatrix jac, void* user_data, N_Vector,
                N_Vector, N_Vector) {
  auto* impl = static_cast<OdeIntegrator::Impl*>(user_data);
  const double* j = impl->JacobianAt(N_VGetArrayPointer(y));
  if (j == nullptr) return 1;
  const int n = impl->n;
  for (int c = 0; c < n; ++c) {
    double* col = SUNDenseMatrix_Column(jac, c);
    for (int r = 0; r < n; ++r) col[r] = j[c * n + r];
  }
  return 0;
}

int SensCallback(int ns, realtype, N_Vector y, N_Vector, N_Vector* ys, N_Vector* ysdot,
                 void* user_data, N_Vector, N_Vector) {
  auto* impl = static_cast<OdeIntegrator::Impl*>(user_data);
  const double* j = impl->JacobianAt(N_VGetArrayPointer(y));
  if (j == nullptr) return 1;
  const int n = impl->n;
  for (int k = 0; k < ns; ++k) {
    const double* s = N_VGetArrayPointer(ys[k]);
    double* sd = N_VGetArrayPointer(ysdot[k]);
    for (int r = 0; r < n; ++r) sd[r] = 0.0;
    for (int c = 0; c < n; ++c) {
      const double sc = s[c];
      if (sc == 0.0) continue;
      const double* col = j + c * n;
      for (int r = 0; r < n; ++r) sd[r] += col[r] * sc;
    }
  }
  return 0;
}

void ErrorHandler(int error_code, const char* module, const char* function, char* msg,
                  void* user_data) {
  auto* impl = static_cast<OdeIntegrator::Impl*>(user_data);
  if (error_code < 0) {
    impl->last_error = absl::StrCat(module ? module : "", " ", function ? function : "", ": ",
                                    msg ? msg : "");
  }
}

absl::Status Check(int flag, const char* call, OdeIntegrator::Impl* impl, double t) {
  if (flag >= 0) return absl::OkStatus();
  return absl::InternalError(absl::StrFormat("cvodes %s failed at t = %.9g s: %s%s%s", call, t,
                                             CVodeGetReturnFlagName(flag),
                                             impl->last_error.empty() ? "" : " — ",
                                             impl->last_error));
}

}  // namespace

absl::StatusOr<std::unique_ptr<OdeIntegrator>> OdeIntegrator::Create(int n, RhsFn rhs,
                                                                      JacobianFn jacobian,
                                                                      IntegratorOptions options) {
  if (n < 1) return absl::InvalidArgumentError("integrator: n must be >= 1");
  if (static_cast<int>(options.atol.size()) != n) {
    return absl::InvalidArgumentError(
        absl::StrCat("integrator: atol has ", options.atol.size(), " entries, expected ", n));
  }
  if (!(options.rtol > 0.0) || !jacobian || !rhs) {
    return absl::InvalidArgumentError("integrator: rtol must be > 0 and rhs/jacobian given");
  }
  std::unique_ptr<OdeIntegrator> self(new OdeIntegrator());
  self->n_ = n;
  self->impl_ = std::make_unique<Impl>();
  Impl* impl = self->impl_.get();
  impl->n = n;
  impl->ns = options.sensitivities;
  impl->rhs = std::move(rhs);
  impl->jacobian = std::move(jacobian);
  impl->options = options;
  if (impl->options.cancel == nullptr) impl->options.cancel = CurrentCancellation();
  impl->cache_y.assign(n, 0.0);
  impl->cache_jac.assign(static_cast<size_t>(n) * n, 0.0);
  if (SUNContext_Create(nullptr, &impl->ctx) != 0) {
    return absl::InternalError("integrator: SUNContext_Create failed");
  }
  impl->y = N_VNew_Serial(n, impl->ctx);
  impl->atol = N_VNew_Serial(n, impl->ctx);
  for (int i = 0; i < n; ++i) NV_Ith_S(impl->atol, i) = options.atol[i];
  impl->mem = CVodeCreate(CV_ADAMS, impl->ctx);
  if (!impl->y || !impl->atol || !impl->mem) {
    return absl::ResourceExhaustedError("integrator: out of memory creating CVODES");
  }
  CVodeSetErrHandlerFn(impl->mem, ErrorHandler, impl);
  impl->a = SUNDenseMatrix(n, n, impl->ctx);
  impl->ls = SUNLinSol_Dense(impl->y, impl->a, impl->ctx);
  if (impl->ns > 0) {
    impl->ys = N_VCloneVectorArray(impl->ns, impl->y);
    impl->atol_s = N_VCloneVectorArray(impl->ns, impl->y);
    // Column k is d y / d y0_k: absolute tolerance atol_i / scale_k with
    // scale_k = atol_k / rtol the typical magnitude of component k.
    for (int k = 0; k < impl->ns; ++k) {
      const double scale_k = options.atol[k % n] / options.rtol;
      for (int i = 0; i < n; ++i) NV_Ith_S(impl->atol_s[k], i) = options.atol[i] / scale_k;
    }
  }
  return self;
}

OdeIntegrator::~OdeIntegrator() = default;

void OdeIntegrator::set_sensitivity_error_control(bool on) {
  impl_->options.sensitivity_error_control = on;
}

absl::Status OdeIntegrator::Integrate(double t0, const Eigen::VectorXd& y0, double t1,
                                      Eigen::VectorXd* y1, const Eigen::MatrixXd* s0,
                                      Eigen::MatrixXd* s1,
                                      std::vector<std::pair<double, Eigen::VectorXd>>* samples) {
  Impl* impl = impl_.get();
  const int n = n_;
  if (IsCancelled(impl->options.cancel)) return CancelledError("integrator");
  if (y0.size() != n) return absl::InvalidArgumentError("integrator: y0 has the wrong size");
  if (!y0.allFinite()) {
    return absl::InvalidArgumentError(absl::StrFormat("integrator: y0 not finite at t = %.9g", t0));
  }
  const bool with_sens = impl->ns > 0 && s0 != nullptr;
  impl->last_error.clear();
  impl->cache_valid = false;
  for (int i = 0; i < n; ++i) NV_Ith_S(impl->y, i) = y0[i];
  if (!impl->initialized) {
    absl::Status st = Check(CVodeInit(impl->mem, RhsCallback, t0, impl->y), "CVodeInit", impl, t0);
    if (!st.ok()) return st;
    CVodeSetUserData(impl->mem, impl);
    st = Check(CVodeSVtolerances(impl->mem, impl->options.rtol, impl->atol), "CVodeSVtolerances",
               impl, t0);
    if (!st.ok()) return st;
    st = Check(CVodeSetLinearSolver(impl->mem, impl->ls, impl->a), "CVodeSetLinearSolver", impl,
               t0);
    if (!st.ok()) return st;
    CVodeSetJacFn(impl->mem, JacCallback);
    CVodeSetMaxNumSteps(impl->mem, impl->options.max_steps);
    CVodeSetMaxOrd(impl->mem, impl->options.max_order);
    CVodeSetMaxHnilWarns(impl->mem, -1);
    impl->initialized = true;
  } else {
    absl::Status st = Check(CVodeReInit(impl->mem, t0, impl->y), "CVodeReInit", impl, t0);
    if (!st.ok()) return st;
  }
  if (with_sens) {
    if (s0->rows() != n || s0->cols() != impl->ns) {
      return absl::InvalidArgumentError("integrator: s0 has the wrong shape");
    }
    for (int k = 0; k < impl->ns; ++k) {
      for (int i = 0; i < n; ++i) NV_Ith_S(impl->ys[k], i) = (*s0)(i, k);
    }
    if (!impl->sens_initialized) {
      absl::Status st = Check(CVodeSensInit(impl->mem, impl->ns, CV_STAGGERED, SensCallback,
                                            impl->ys),
                              "CVodeSensInit", impl, t0);
      if (!st.ok()) return st;
      st = Check(CVodeSensSVtolerances(impl->mem, impl->options.rtol, impl->atol_s),
                 "CVodeSensSVtolerances", impl, t0);
      if (!st.ok()) return st;
      impl->sens_initialized = true;
    } else {
      absl::Status st = Check(CVodeSensReInit(impl->mem, CV_STAGGERED, impl->ys),
                              "CVodeSensReInit", impl, t0);
      if (!st.ok()) return st;
    }
    CVodeSetSensErrCon(impl->mem, impl->options.sensitivity_error_control ? SUNTRUE : SUNFALSE);
  } else if (impl->sens_initialized) {
    CVodeSensToggleOff(impl->mem);
  }
  CVodeSetStopTime(impl->mem, t1);
  double t = t0;
  if (samples) samples->emplace_back(t0, y0);
  if (t1 != t0) {
    while (true) {
      const int flag = CVode(impl->mem, t1, impl->y, &t, samples ? CV_ONE_STEP : CV_NORMAL);
      if (flag < 0) {
        long steps = 0, nfe = 0;  // count the work of a failed integration too
        CVodeGetNumSteps(impl->mem, &steps);
        CVodeGetNumRhsEvals(impl->mem, &nfe);
        stats_.steps += steps;
        stats_.rhs_evaluations += nfe;
        stats_.jacobian_evaluations = impl->jacobian_evaluations;
        if (IsCancelled(impl->options.cancel)) return CancelledError("integrator");
        return Check(flag, "CVode", impl, t);
      }
      if (samples) {
        Eigen::VectorXd yv(n);
        for (int i = 0; i < n; ++i) yv[i] = NV_Ith_S(impl->y, i);
        samples->emplace_back(t, std::move(yv));
      }
      if (flag == CV_TSTOP_RETURN || t == t1) break;
      if (!samples) break;
    }
  }
  y1->resize(n);
  for (int i = 0; i < n; ++i) (*y1)[i] = NV_Ith_S(impl->y, i);
  if (with_sens && s1 != nullptr) {
    double ts = t;
    absl::Status st = Check(CVodeGetSens(impl->mem, &ts, impl->ys), "CVodeGetSens", impl, t);
    if (!st.ok()) return st;
    s1->resize(n, impl->ns);
    for (int k = 0; k < impl->ns; ++k) {
      for (int i = 0; i < n; ++i) (*s1)(i, k) = NV_Ith_S(impl->ys[k], i);
    }
  }
  long steps = 0, nfe = 0, nfes = 0;
  CVodeGetNumSteps(impl->mem, &steps);
  CVodeGetNumRhsEvals(impl->mem, &nfe);
  if (with_sens) CVodeGetSensNumRhsEvals(impl->mem, &nfes);
  stats_.steps += steps;
  stats_.rhs_evaluations += nfe;
  stats_.jacobian_evaluations = impl->jacobian_evaluations;
  if (!y1->allFinite()) {
    return absl::InternalError(absl::StrFormat("integrator: non-finite state at t = %.9g s", t));
  }
  return absl::OkStatus();
}

}  // namespace gtgen::core
