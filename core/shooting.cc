#include "core/shooting.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <atomic>
#include <thread>

#include <Eigen/LU>

#include "absl/strings/str_format.h"
#include "core/climb.h"  // ClimbShootingSystem, instantiated below
#include "core/turning_dynamics.h"

namespace gtgen::core {

namespace {
// A normal shooting arc takes 50-5000 steps at rtol 1e-11; more means the
// trial left the domain where the model is smooth.
constexpr long kMaxStepsPerArc = 50000;
// Newton stagnating below this multiple of the tolerance has reached the
// accuracy of the integrated residual (see Solve).
constexpr double kNoiseFloorFactor = 50.0;

// The good Broyden step at residual f from the chord Jacobian's LU (B_0) and
// the accepted full steps s_0..s_{m-1} taken since it was factorized, each
// s_j = -B_j^{-1} f_j (Kelley 1995, section 7.3, algorithm brsola):
// w = B_{m-1}^{-1} f by w = B_0^{-1} f, then w += s_{j+1} (s_j . w) / |s_j|^2
// for j < m - 1; the step is -w |s_{m-1}|^2 / (|s_{m-1}|^2 + s_{m-1} . w).
// Where the update degenerates (the denominator below half |s_{m-1}|^2) the
// history is dropped and the plain chord step taken.
Eigen::VectorXd BroydenStep(const Eigen::PartialPivLU<Eigen::MatrixXd>& lu,
                            const Eigen::VectorXd& f, std::vector<Eigen::VectorXd>* steps) {
  Eigen::VectorXd w = lu.solve(f);
  if (steps->empty()) return -w;
  const Eigen::VectorXd plain = -w;
  const std::vector<Eigen::VectorXd>& s = *steps;
  for (size_t j = 0; j + 1 < s.size(); ++j) w += s[j + 1] * (s[j].dot(w) / s[j].squaredNorm());
  const double ss = s.back().squaredNorm();
  const double denominator = ss + s.back().dot(w);
  if (!(denominator >= 0.5 * ss)) {
    steps->clear();
    return plain;
  }
  return -w * (ss / denominator);
}
// A Newton step that would take a free parameter below its bound is
// shortened to this fraction of the way there, so that the iterate stays
// strictly inside (the fraction-to-the-boundary rule of interior methods).
constexpr double kFractionToBound = 0.9;
}  // namespace

const char* TerminationName(Termination t) {
  switch (t) {
    case Termination::kConverged: return "converged";
    case Termination::kMaxIterations: return "max_iterations";
    case Termination::kIntegratorFailure: return "integrator_failure";
    case Termination::kNanDetected: return "nan_detected";
    case Termination::kInfeasible: return "infeasible";
    case Termination::kLineSearchFailed: return "line_search_failed";
    case Termination::kCancelled: return "cancelled";
  }
  return "unknown";
}

std::optional<Termination> TerminationFromName(std::string_view name) {
  for (int t = 0; t <= static_cast<int>(Termination::kCancelled); ++t) {
    const auto termination = static_cast<Termination>(t);
    if (name == TerminationName(termination)) return termination;
  }
  return std::nullopt;
}

std::string DescribeSolve(const SolveReport& r) {
  return absl::StrFormat("%s after %d iterations, residual %.3e (worst node %d): %s",
                         TerminationName(r.termination), r.iterations, r.residual_norm,
                         r.worst_node, r.message);
}

template <class System>
absl::StatusOr<std::unique_ptr<ShootingSolverT<System>>> ShootingSolverT<System>::Create(
    const System& system, Options options) {
  if (options.threads < 1 || options.threads > kMaxShootingThreads) {
    return absl::InvalidArgumentError(
        absl::StrFormat("shooting options: threads = %d, must be between 1 and %d",
                        options.threads, kMaxShootingThreads));
  }
  std::unique_ptr<ShootingSolverT> solver(new ShootingSolverT());
  solver->system_ = &system;
  if (options.cancel == nullptr) options.cancel = CurrentCancellation();
  solver->options_ = options;
  // With arc parameters the integrated vector is (y, p_arc), dp_arc/dt = 0.
  constexpr int kSize = N + A;
  IntegratorOptions io;
  io.cancel = options.cancel;
  io.rtol = options.rtol;
  io.atol.resize(kSize);
  for (int i = 0; i < N; ++i) io.atol[i] = options.rtol * options.scale[i];
  if constexpr (A > 0) {
    const Params ps = system.ParamScale();
    for (int k = 0; k < A; ++k) io.atol[N + k] = options.rtol * ps[k];
  }
  io.sensitivities = kSize;
  io.max_steps = kMaxStepsPerArc;
  // Sensitivities in the error test: without it Newton's Jacobian is less
  // accurate, convergence turns linear and the final control loses the digits
  // the difference quotients need (measured: 12 instead of 16 of 16 grid
  // points with 6 digits between central and exact gains).
  io.sensitivity_error_control = true;
  const System* sys = &system;
  auto rhs = [sys](double, const double* y, double* ydot) -> int {
    Eigen::Map<const Vec> yv(y);
    if (!System::Valid(yv)) return 1;
    // lambda_E >= 0: the C_L formula maximizes H and the clamped C_L jumps
    // between the bounds; no extremal of this problem goes there, so stop
    // the arc at once (the Newton trial is rejected) instead of grinding.
    if (!(y[System::kLambdaEIndex] < 0.0)) return -1;
    Eigen::Map<Vec> out(ydot);
    if constexpr (A == 0) {
      out = sys->Rhs(yv);
    } else {
      out = sys->Rhs(yv, Eigen::Map<const ArcParams>(y + N));
      Eigen::Map<ArcParams>(ydot + N).setZero();
    }
    return out.allFinite() ? 0 : 1;
  };
  auto jac = [sys](double, const double* y, double* j) -> int {
    Eigen::Map<const Vec> yv(y);
    if (!System::Valid(yv)) return 1;
    Vec f;
    Mat m;
    if constexpr (A == 0) {
      sys->RhsAndJacobian(yv, &f, &m);
      Eigen::Map<Mat> out(j);
      out = m;  // column-major
      return m.allFinite() ? 0 : 1;
    } else {
      ArcParamMat mp;
      sys->RhsAndJacobian(yv, Eigen::Map<const ArcParams>(y + N), &f, &m, &mp);
      Eigen::Map<Eigen::Matrix<double, kSize, kSize>> out(j);
      out.setZero();
      out.template topLeftCorner<N, N>() = m;
      out.template topRightCorner<N, A>() = mp;
      return m.allFinite() && mp.allFinite() ? 0 : 1;
    }
  };
  auto integrator = OdeIntegrator::Create(kSize, rhs, jac, io);
  if (!integrator.ok()) return integrator.status();
  solver->integrator_ = std::move(*integrator);
  for (int t = 1; t < options.threads; ++t) {
    auto lane = OdeIntegrator::Create(kSize, rhs, jac, io);
    if (!lane.ok()) return lane.status();
    solver->lane_integrators_.push_back(std::move(*lane));
  }
  if (options.reuse_jacobian) {
    // Plain integrations (no sensitivities) at `rtol` (atol = rtol * scale),
    // one per thread: the chord steps' residuals at chord_rtol and, with
    // coarse_rtol, their trials far from the root.
    auto make_plain = [&](double rtol, std::unique_ptr<OdeIntegrator>* first,
                          std::vector<std::unique_ptr<OdeIntegrator>>* lanes) -> absl::Status {
      IntegratorOptions po = io;
      po.sensitivities = 0;
      po.rtol = rtol;
      for (int i = 0; i < N; ++i) po.atol[i] = rtol * options.scale[i];
      if constexpr (A > 0) {
        const Params ps = system.ParamScale();
        for (int k = 0; k < A; ++k) po.atol[N + k] = rtol * ps[k];
      }
      auto plain = OdeIntegrator::Create(kSize, rhs, jac, po);
      if (!plain.ok()) return plain.status();
      *first = std::move(*plain);
      for (int t = 1; t < options.threads; ++t) {
        auto lane = OdeIntegrator::Create(kSize, rhs, jac, po);
        if (!lane.ok()) return lane.status();
        lanes->push_back(std::move(*lane));
      }
      return absl::OkStatus();
    };
    if (absl::Status st = make_plain(options.chord_rtol, &solver->chord_integrator_,
                                     &solver->lane_chord_integrators_);
        !st.ok()) {
      return st;
    }
    if (options.coarse_rtol > 0.0) {
      if (absl::Status st = make_plain(options.coarse_rtol, &solver->coarse_integrator_,
                                       &solver->lane_coarse_integrators_);
          !st.ok()) {
        return st;
      }
    }
  }
  return solver;
}

template <class System>
IntegratorStats ShootingSolverT<System>::integrator_stats() const {
  IntegratorStats s = integrator_->stats();
  auto add = [&s](const OdeIntegrator& i) {
    const IntegratorStats& c = i.stats();
    s.steps += c.steps;
    s.rhs_evaluations += c.rhs_evaluations;
    s.jacobian_evaluations += c.jacobian_evaluations;
  };
  if (chord_integrator_) add(*chord_integrator_);
  if (coarse_integrator_) add(*coarse_integrator_);
  for (const auto& i : lane_integrators_) add(*i);
  for (const auto& i : lane_chord_integrators_) add(*i);
  for (const auto& i : lane_coarse_integrators_) add(*i);
  return s;
}

template <class System>
absl::Status ShootingSolverT<System>::IntegrateArcOn(OdeIntegrator& integrator, double t0,
                                                     const Vec& y0, double t1, Vec* y1,
                                                     Mat* phi, const ArcParams& arc_params,
                                                     ArcParamMat* phi_p) {
  Eigen::VectorXd out;
  if constexpr (A > 0) {
    Eigen::VectorXd u0(N + A);
    u0 << y0, arc_params;
    absl::Status st;
    if (phi) {
      Eigen::MatrixXd s0 = Eigen::MatrixXd::Identity(N + A, N + A), s1;
      st = integrator.Integrate(t0, u0, t1, &out, &s0, &s1);
      if (st.ok()) {
        *phi = s1.topLeftCorner(N, N);
        if (phi_p) *phi_p = s1.topRightCorner(N, A);
      }
    } else {
      st = integrator.Integrate(t0, u0, t1, &out);
    }
    if (!st.ok()) return st;
    *y1 = out.head<N>();
    return absl::OkStatus();
  }
  if (phi) {
    Eigen::MatrixXd s0 = Eigen::MatrixXd::Identity(N, N), s1;
    absl::Status st = integrator.Integrate(t0, y0, t1, &out, &s0, &s1);
    if (!st.ok()) return st;
    *phi = s1;
  } else {
    absl::Status st = integrator.Integrate(t0, y0, t1, &out);
    if (!st.ok()) return st;
  }
  *y1 = out;
  return absl::OkStatus();
}

template <class System>
absl::Status ShootingSolverT<System>::IntegrateArc(double t0, const Vec& y0, double t1, Vec* y1,
                                                   Mat* phi, const ArcParams& arc_params) {
  return IntegrateArcOn(*integrator_, t0, y0, t1, y1, phi, arc_params);
}

template <class System>
typename ShootingSolverT<System>::ArcParams ShootingSolverT<System>::ArcParamsOf(
    const Solution& solution) {
  if constexpr (A > 0) {
    return solution.params.template head<A>();
  } else {
    return ArcParams();
  }
}

template <class System>
absl::Status ShootingSolverT<System>::SetInitialState(const Problem& problem,
                                                      Solution* solution) const {
  if constexpr (P > 0) {
    StateVec x;
    StateParamMat dx_dp;
    absl::Status st = system_->InitialState(problem.x0, solution->params, &x, &dx_dp);
    if (!st.ok()) return st;
    solution->nodes[0].template head<n>() = x;
  } else {
    solution->nodes[0].template head<n>() = problem.x0;
  }
  return absl::OkStatus();
}

template <class System>
void ShootingSolverT<System>::ParamColumns(int j, bool last, int rows, const Mat& phi,
                                           const ArcParamMat& phi_p,
                                           const StateParamMat& dx0_dp,
                                           Eigen::MatrixXd* jac) const {
  if constexpr (P > 0) {
    // Rows of arc j (component yr(r) of its end vector): d/dp through p_arc
    // and, on arc 0, through the initial state X0(x0, p).
    const Vec& sc = options_.scale;
    const Params ps = system_->ParamScale();
    const int row = N * j, col = static_cast<int>(jac->cols()) - P;
    for (int r = 0; r < rows; ++r) {
      const int yr = last ? System::kTerminalIndex[r] : r;
      for (int k = 0; k < P; ++k) {
        double d = k < A ? phi_p(yr, k) : 0.0;
        if (j == 0) d += phi.row(yr).template head<n>().dot(dx0_dp.col(k));
        (*jac)(row + r, col + k) = d * ps[k] / sc[yr];
      }
    }
  }
}

template <class System>
void ShootingSolverT<System>::BoundaryRows(const Solution& solution, const Vec& y0, const Vec& yf,
                                           const Mat& phi_last, const ArcParamMat& phi_p_last,
                                           const StateParamMat& dx0_dp,
                                           Eigen::VectorXd* residual,
                                           Eigen::MatrixXd* jac) const {
  if constexpr (P > 0) {
    using RowMat = Eigen::Matrix<double, P, N>;
    Params g;
    RowMat g_y0, g_yf;
    Eigen::Matrix<double, P, P> g_p;
    system_->BoundaryResidual(y0, yf, solution.params, &g, jac ? &g_y0 : nullptr,
                              jac ? &g_yf : nullptr, jac ? &g_p : nullptr);
    const Params bs = system_->BoundaryScale();
    const int row = static_cast<int>(residual->size()) - P;
    residual->template tail<P>() = g.cwiseQuotient(bs);
    if (jac) {
      const Vec& sc = options_.scale;
      const Params ps = system_->ParamScale();
      const int n_arcs = solution.arcs();
      // y(t_N) depends on the last arc's initial vector (node N-1, or node 0 on
      // one arc) and p_arc; y(t_0) on lambda(t_0) and, by X0, on p.
      const RowMat gf_phi = g_yf * phi_last;
      RowMat g_start = g_y0;  // d g / d y(t_0) in total
      if (n_arcs == 1) g_start += gf_phi;
      Eigen::Matrix<double, P, P> g_params = g_p + g_start.template leftCols<n>() * dx0_dp;
      if constexpr (A > 0) g_params.template leftCols<A>() += g_yf * phi_p_last;
      for (int i = 0; i < P; ++i) {
        for (int c = 0; c < n; ++c) (*jac)(row + i, c) = g_start(i, n + c) * sc[n + c] / bs[i];
        if (n_arcs > 1) {
          const int col = n + N * (n_arcs - 2);
          for (int c = 0; c < N; ++c) (*jac)(row + i, col + c) = gf_phi(i, c) * sc[c] / bs[i];
        }
        for (int k = 0; k < P; ++k) (*jac)(row + i, row + k) = g_params(i, k) * ps[k] / bs[i];
      }
    }
  }
}

template <class System>
absl::Status ShootingSolverT<System>::Evaluate(const Problem& problem, const Solution& solution,
                                               Eigen::VectorXd* residual, Eigen::MatrixXd* jac,
                                               std::vector<Mat>* phis,
                                               const std::vector<Mat>* known_phis,
                                               bool known_converged) {
  const int n_arcs = solution.arcs();
  const int size = N * (n_arcs - 1) + n + P;
  const Vec& sc = options_.scale;
  constexpr auto& term = System::kTerminalIndex;
  residual->resize(size);
  if (jac) jac->setZero(size, size);
  if (phis) phis->assign(n_arcs, Mat::Zero());
  // 0. With free parameters: the initial state X0(x0, p) and p_arc.
  StateVec x0_p;
  StateParamMat dx0_dp;
  const ArcParams arc_params = ArcParamsOf(solution);
  if constexpr (P > 0) {
    if (absl::Status st = system_->InitialState(problem.x0, solution.params, &x0_p, &dx0_dp);
        !st.ok()) {
      last_failed_arc_ = 0;
      return absl::Status(st.code(), absl::StrFormat("initial state: %s", st.message()));
    }
  }
  const StateVec& x0 = P > 0 ? x0_p : problem.x0;
  // 1. Where each arc's end vector (and transition matrix) comes from.
  struct Arc {
    Vec y0, y1;
    Mat phi;
    ArcParamMat phi_p;
    bool known = false, cached = false;
    bool converged = false;  // known, and its residual rows taken as zero
    absl::Status status;
  };
  std::vector<Arc> arcs(n_arcs);
  std::vector<int> todo;  // arcs to integrate
  for (int j = 0; j < n_arcs; ++j) {
    Arc& a = arcs[j];
    a.y0 = solution.nodes[j];
    if (j == 0) a.y0.template head<n>() = x0;
    // A known transition matrix of this arc (at this solution) spares its
    // sensitivity integration (not with free parameters: their rows need
    // every arc's end).
    a.known = P == 0 && jac && known_phis && j < static_cast<int>(known_phis->size()) &&
              !(*known_phis)[j].isZero();
    // The same arc (times and initial vector bit for bit) as in the last
    // Jacobian evaluation: CVODES is deterministic, so its end vector and
    // transition matrix are the cached ones (e.g. every arc but the first at
    // the start of a continuation step, or at CostateSensitivity after Solve).
    a.cached = jac && !a.known && j < static_cast<int>(arc_cache_.size()) &&
               arc_cache_[j].t0 == solution.node_times_s[j] &&
               arc_cache_[j].t1 == solution.node_times_s[j + 1] && arc_cache_[j].y0 == a.y0;
    if constexpr (A > 0) a.cached = a.cached && arc_cache_[j].arc_params == arc_params;
    a.converged = a.known && known_converged;
    if (a.cached) {
      a.y1 = arc_cache_[j].y1;
      a.phi = arc_cache_[j].phi;
      if constexpr (A > 0) a.phi_p = arc_cache_[j].phi_p;
    } else if (!a.converged) {
      todo.push_back(j);
    }
    if (a.known) a.phi = (*known_phis)[j];
  }
  // 2. The integrations, arc k of `todo` on lane k % lanes (lane 0 on this
  // thread). Each arc is integrated from its own initial vector by a fresh
  // CVODES start, so the lane does not change its result. Arcs after a failed
  // one are not needed (step 3 stops there): a lane skips them once the
  // failure is known, and on one lane that is every arc after it.
  const bool chord = !jac && chord_integrator_ != nullptr;
  const bool coarse = chord && coarse_trial_ && coarse_integrator_ != nullptr;
  std::atomic<int> first_failed{n_arcs};
  auto run_lane = [&](int lane, int lanes) {
    OdeIntegrator& integ =
        coarse  ? (lane == 0 ? *coarse_integrator_ : *lane_coarse_integrators_[lane - 1])
        : chord ? (lane == 0 ? *chord_integrator_ : *lane_chord_integrators_[lane - 1])
                : (lane == 0 ? *integrator_ : *lane_integrators_[lane - 1]);
    for (size_t k = lane; k < todo.size(); k += lanes) {
      const int j = todo[k];
      if (j > first_failed.load()) break;
      Arc& a = arcs[j];
      const double t0 = solution.node_times_s[j], t1 = solution.node_times_s[j + 1];
      a.status = IntegrateArcOn(integ, t0, a.y0, t1, &a.y1, jac && !a.known ? &a.phi : nullptr,
                                arc_params, &a.phi_p);
      if (!a.status.ok()) {
        int seen = first_failed.load();
        while (j < seen && !first_failed.compare_exchange_weak(seen, j)) {
        }
      }
    }
  };
  const int lanes = std::min<int>(options_.threads, static_cast<int>(todo.size()));
  if (lanes <= 1) {
    run_lane(0, 1);
  } else {
    std::vector<std::thread> pool;
    for (int lane = 1; lane < lanes; ++lane) pool.emplace_back(run_lane, lane, lanes);
    run_lane(0, lanes);
    for (std::thread& t : pool) t.join();
  }
  // 3. Residual and Jacobian, arc by arc; the first failed arc ends it.
  for (int j = 0; j < n_arcs; ++j) {
    Arc& a = arcs[j];
    const Vec& y1 = a.y1;
    const Mat& phi = a.phi;
    const absl::Status& st = a.status;
    if (a.cached) ++arc_cache_hits_;
    if (jac && !a.known && !a.cached && st.ok()) {
      if (static_cast<int>(arc_cache_.size()) < n_arcs) arc_cache_.resize(n_arcs);
      arc_cache_[j] = {solution.node_times_s[j], solution.node_times_s[j + 1], a.y0, y1, phi,
                       arc_params, a.phi_p};
    }
    if (!st.ok()) {
      last_failed_arc_ = j;
      return absl::Status(st.code(), absl::StrFormat("arc %d: %s", j, st.message()));
    }
    if (phis && jac) (*phis)[j] = phi;
    const int row = N * j;
    const bool last = j == n_arcs - 1;
    // Row r of this arc's block is component yr(r) of y1: all N at a
    // continuity condition, the terminal components at the last arc.
    auto yr = [&](int r) { return last ? term[r] : r; };
    if (a.converged) {
      residual->segment(row, last ? n : N).setZero();
    } else if (!last) {
      residual->template segment<N>(row) = (y1 - solution.nodes[j + 1]).cwiseQuotient(sc);
    } else {
      for (int r = 0; r < n; ++r) {
        (*residual)[row + r] = (y1[term[r]] - problem.xf[r]) / sc[term[r]];
      }
    }
    if (!jac) continue;
    // Columns: unknown block of node j (j = 0: lambda only, n columns at 0).
    const int rows = last ? n : N;
    if (j == 0) {
      for (int r = 0; r < rows; ++r) {
        for (int c = 0; c < n; ++c) (*jac)(row + r, c) = phi(yr(r), n + c) * sc[n + c] / sc[yr(r)];
      }
    } else {
      const int col = n + N * (j - 1);
      for (int r = 0; r < rows; ++r) {
        for (int c = 0; c < N; ++c) (*jac)(row + r, col + c) = phi(yr(r), c) * sc[c] / sc[yr(r)];
      }
    }
    if (!last) {
      const int col = n + N * j;
      for (int r = 0; r < N; ++r) (*jac)(row + r, col + r) = -1.0;
    }
    if constexpr (P > 0) ParamColumns(j, last, rows, phi, a.phi_p, dx0_dp, jac);
  }
  if constexpr (P > 0) {
    const Arc& end = arcs[n_arcs - 1];
    BoundaryRows(solution, arcs[0].y0, end.y1, end.phi, end.phi_p, dx0_dp, residual, jac);
  }
  return absl::OkStatus();
}

namespace {

// Unknown vector z (scaled) <-> solution nodes.
// `extra`: entries after the nodes' (the free parameters, filled by the caller).
template <int N>
Eigen::VectorXd Pack(const ShootingSolutionT<N>& s, const Eigen::Matrix<double, N, 1>& sc,
                     int extra) {
  constexpr int n = N / 2;
  const int n_arcs = s.arcs();
  Eigen::VectorXd z(N * (n_arcs - 1) + n + extra);
  z.template head<n>() = s.nodes[0].template tail<n>().cwiseQuotient(sc.template tail<n>());
  for (int j = 1; j < n_arcs; ++j) {
    z.template segment<N>(n + N * (j - 1)) = s.nodes[j].cwiseQuotient(sc);
  }
  return z;
}

template <int N>
void Unpack(const Eigen::VectorXd& z, const Eigen::Matrix<double, N, 1>& sc,
            ShootingSolutionT<N>* s) {
  constexpr int n = N / 2;
  const int n_arcs = s->arcs();
  s->nodes[0].template tail<n>() = z.template head<n>().cwiseProduct(sc.template tail<n>());
  for (int j = 1; j < n_arcs; ++j) {
    s->nodes[j] = z.template segment<N>(n + N * (j - 1)).cwiseProduct(sc);
  }
}

// Node of the largest residual entry; `index` receives the entry's index.
int WorstNode(const Eigen::VectorXd& residual, int dim, int* index) {
  Eigen::Index idx = 0;
  residual.cwiseAbs().maxCoeff(&idx);
  *index = static_cast<int>(idx);
  return static_cast<int>(idx / dim) + 1;
}

}  // namespace

template <class System>
Eigen::VectorXd ShootingSolverT<System>::Unknowns(const Solution& solution) const {
  Eigen::VectorXd z = Pack(solution, options_.scale, P);
  if constexpr (P > 0) {
    z.template tail<P>() = solution.params.cwiseQuotient(system_->ParamScale());
  }
  return z;
}

template <class System>
void ShootingSolverT<System>::SetUnknowns(const Eigen::VectorXd& z, Solution* solution) const {
  Unpack(z, options_.scale, solution);
  if constexpr (P > 0) {
    solution->params = z.template tail<P>().cwiseProduct(system_->ParamScale());
  }
}

template <class System>
double ShootingSolverT<System>::StepToBounds(const Eigen::VectorXd& z,
                                             const Eigen::VectorXd& dz) const {
  double alpha = 1.0;
  if constexpr (P > 0) {
    const Params lower = system_->ParamLowerBound().cwiseQuotient(system_->ParamScale());
    for (int k = 0; k < P; ++k) {
      const int i = static_cast<int>(z.size()) - P + k;
      if (z[i] + dz[i] < lower[k]) {
        alpha = std::min(alpha, kFractionToBound * (z[i] - lower[k]) / -dz[i]);
      }
    }
  }
  return alpha;
}

template <class System>
absl::Status ShootingSolverT<System>::ResidualAndJacobian(const Problem& problem,
                                                          const Solution& solution,
                                                          Eigen::VectorXd* residual,
                                                          Eigen::MatrixXd* jacobian) {
  return Evaluate(problem, solution, residual, jacobian);
}

template <class System>
SolveReport ShootingSolverT<System>::Solve(const Problem& problem, Solution* solution,
                                           const std::vector<Mat>* initial_phis,
                                           bool known_arcs_converged) {
  const auto start = std::chrono::steady_clock::now();
  const IntegratorStats stats0 = integrator_stats();
  SolveReport report;
  auto finish = [&](Termination t, std::string message) {
    report.termination = t;
    report.message = std::move(message);
    report.wall_s =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    const IntegratorStats s = integrator_stats();
    report.rhs_evaluations = s.rhs_evaluations - stats0.rhs_evaluations;
    report.jacobian_evaluations = s.jacobian_evaluations - stats0.jacobian_evaluations;
    report.integration_steps = s.steps - stats0.steps;
    // Node 0's state at the final parameters (the first arc's start).
    if constexpr (P > 0) SetInitialState(problem, solution).IgnoreError();
    // Hamiltonian drift over the nodes.
    double h0 = 0.0, drift = 0.0;
    for (int j = 0; j < solution->arcs(); ++j) {
      Vec y = solution->nodes[j];
      if (j == 0 && P == 0) y.template head<n>() = problem.x0;
      if (!System::Valid(y)) continue;
      const double h = system_->Hamiltonian(y);
      if (j == 0) h0 = h;
      drift = std::max(drift, std::abs(h - h0));
    }
    report.hamiltonian_drift = drift / std::max(1.0, std::abs(h0));
    return report;
  };
  const int n_arcs = solution->arcs();
  if (n_arcs < 1 || static_cast<int>(solution->nodes.size()) != n_arcs) {
    return finish(Termination::kNanDetected, "solution has no arcs or a node count mismatch");
  }
  // (With free parameters a failure here is the first evaluation's to report.)
  SetInitialState(problem, solution).IgnoreError();
  for (int j = 0; j < n_arcs; ++j) {
    if (!(solution->nodes[j][System::kLambdaEIndex] < 0.0)) {
      report.residual_norm = std::numeric_limits<double>::infinity();
      report.residual_history.push_back(report.residual_norm);
      report.worst_node = j + 1;
      return finish(Termination::kInfeasible,
                    absl::StrFormat("guess has lambda_E = %.6g >= 0 at node %d: C_L would not "
                                    "minimize H (the arcs stop where lambda_E >= 0)",
                                    solution->nodes[j][System::kLambdaEIndex], j));
    }
  }
  Eigen::VectorXd f, f_trial;
  Eigen::MatrixXd jac, jac_trial;
  absl::Status st =
      Evaluate(problem, *solution, &f, &jac, nullptr, initial_phis, known_arcs_converged);
  if (!st.ok()) {
    // No residual exists: report it as infinite, the failing arc's end node worst.
    report.residual_norm = std::numeric_limits<double>::infinity();
    report.residual_history.push_back(report.residual_norm);
    report.worst_node = last_failed_arc_ + 1;
    return finish(Termination::kIntegratorFailure,
                  absl::StrFormat("initial guess: %s", st.message()));
  }
  double norm = f.lpNorm<Eigen::Infinity>();
  report.residual_history.push_back(norm);
  report.residual_norm = norm;
  report.worst_node = WorstNode(f, N, &report.worst_residual);
  double last_step = std::numeric_limits<double>::infinity();
  bool noise_floor = false;
  bool corrected = false;  // Options::apply_last_correction ended the iteration
  // With reuse_jacobian, the LU of the last Jacobian serves later steps
  // (chord steps: trials are plain integrations) while each step reduces the
  // residual by at least kChordContraction; otherwise the Jacobian is
  // recomputed at the current iterate (one sensitivity integration).
  const bool reuse = options_.reuse_jacobian;
  Eigen::PartialPivLU<Eigen::MatrixXd> lu;
  bool lu_current = false;  // lu factorizes the Jacobian at the current iterate
  bool have_lu = false;
  // A fresh chord Jacobian at the current iterate (one sensitivity
  // integration). The residual stays the chord integrations' one, at
  // kChordRtol: the sensitivity evaluation's own residual is only as accurate
  // as rtol.
  auto renew_jacobian = [&](int iteration) -> absl::Status {
    Eigen::VectorXd f_sensitivity;
    absl::Status js = Evaluate(problem, *solution, &f_sensitivity, &jac);
    if (!js.ok()) {
      return absl::Status(js.code(),
                          absl::StrFormat("Jacobian at iteration %d: %s", iteration, js.message()));
    }
    have_lu = false;
    return absl::OkStatus();
  };
  // Options::broyden: the accepted full steps since the last factorization.
  std::vector<Eigen::VectorXd> broyden_steps;
  const bool broyden = reuse && options_.broyden;
  // Options::coarse_rtol: a trial's residual expected from the last
  // contraction (the solver's required one at the first step).
  const bool coarse_rtol_on = reuse && coarse_integrator_ != nullptr;
  auto expected_trial_norm = [&](double alpha) {
    const size_t h = report.residual_history.size();
    const double theta = h >= 2 ? norm / report.residual_history[h - 2]
                         : broyden ? kBroydenContraction
                                   : kChordContraction;
    return norm * (1.0 - alpha * (1.0 - std::min(theta, 1.0)));
  };
  for (int it = 0; it < options_.max_iterations; ++it) {
    if (IsCancelled(options_.cancel)) {
      return finish(Termination::kCancelled, absl::StrFormat("cancelled before iteration %d", it));
    }
    if (!std::isfinite(norm)) {
      return finish(Termination::kNanDetected, "residual is not finite");
    }
    // Newton converges quadratically, so a last step <= 1e-6 puts the next
    // change near 1e-12; chord steps converge linearly with the observed
    // contraction theta, and their estimated error must be that small
    // (Options::chord_error_tolerance).
    if (norm <= options_.tolerance) {
      if (!reuse && last_step <= 1e-6) break;
      const size_t h = report.residual_history.size();
      if (reuse && h >= 2) {
        const double theta = norm / report.residual_history[h - 2];
        if (theta < 0.5 && theta / (1.0 - theta) * last_step <= options_.chord_error_tolerance) {
          break;
        }
      }
    }
    // Stagnation at the integration noise floor: the residual cannot be
    // computed more accurately than the arcs are integrated (rtol times the
    // growth along an arc). Accept when it is within kNoiseFloorFactor of the
    // tolerance and two iterations gained less than a factor 2.
    const size_t nh = report.residual_history.size();
    if (nh >= 3 && norm <= kNoiseFloorFactor * options_.tolerance &&
        norm > 0.5 * report.residual_history[nh - 3]) {
      noise_floor = true;
      break;
    }
    if (!have_lu) {
      lu.compute(jac);
      have_lu = lu_current = true;
      broyden_steps.clear();
    }
    Eigen::VectorXd dz = broyden ? BroydenStep(lu, f, &broyden_steps) : lu.solve(-f);
    if (!dz.allFinite()) {
      return finish(Termination::kInfeasible,
                    absl::StrFormat("singular shooting Jacobian at iteration %d", it));
    }
    const Eigen::VectorXd z = Unknowns(*solution);
    if (reuse && options_.apply_last_correction && norm <= options_.tolerance &&
        report.residual_history.size() >= 2) {
      const double theta =
          norm / report.residual_history[report.residual_history.size() - 2];
      const double step = dz.lpNorm<Eigen::Infinity>();
      if (theta < 0.5 && theta / (1.0 - theta) * step <= options_.chord_error_tolerance &&
          StepToBounds(z, dz) == 1.0) {
        SetUnknowns(z + dz, solution);
        corrected = true;
        break;
      }
    }
    double alpha = StepToBounds(z, dz);
    bool accepted = false;
    std::string last_trial;
    const double f2 = f.squaredNorm();
    // Sufficient decrease of a trial's residual `r` at damping alpha.
    auto acceptable = [&](const absl::Status& ts, const Eigen::VectorXd& r) {
      return ts.ok() && r.allFinite() &&
             (r.squaredNorm() <= (1.0 - 0.5 * alpha) * f2 || r.squaredNorm() < 1e-24 ||
              (norm <= options_.tolerance * 10.0 &&
               r.lpNorm<Eigen::Infinity>() <= options_.tolerance * 10.0));
    };
    bool backtracking = false;  // a trial of this iteration was rejected
    while (alpha >= options_.min_damping) {
      Solution trial = *solution;
      SetUnknowns(z + alpha * dz, &trial);
      absl::Status ts;
      if (!reuse && backtracking && options_.plain_backtracking) {
        // A plain integration first; the full evaluation only if it passes.
        ts = Evaluate(problem, trial, &f_trial, nullptr);
        if (acceptable(ts, f_trial)) ts = Evaluate(problem, trial, &f_trial, &jac_trial);
      } else if (reuse && coarse_rtol_on) {
        ts = ChordTrial(problem, trial, expected_trial_norm(alpha), &f_trial);
      } else {
        ts = Evaluate(problem, trial, &f_trial, reuse ? nullptr : &jac_trial);
      }
      if (acceptable(ts, f_trial)) {
        *solution = std::move(trial);
        f = f_trial;
        if (!reuse) {
          jac = jac_trial;
          have_lu = false;  // Newton: factorize the new Jacobian next iteration
        }
        accepted = true;
        break;
      }
      ++report.rejected_trials;
      last_trial = ts.ok() ? absl::StrFormat("residual %.3e at damping %.3g", 
                                             f_trial.lpNorm<Eigen::Infinity>(), alpha)
                           : std::string(ts.message());
      // A stale Jacobian may be why: refresh it before damping further.
      if (reuse && !lu_current) break;
      backtracking = true;
      alpha *= 0.5;
    }
    report.iterations = it + 1;
    if (!accepted && reuse && !lu_current) {
      // Retry this iteration with the Jacobian at the current iterate.
      if (absl::Status js = renew_jacobian(it + 1); !js.ok()) {
        return finish(Termination::kIntegratorFailure, std::string(js.message()));
      }
      continue;
    }
    if (!accepted) {
      report.residual_norm = norm;
      report.worst_node = WorstNode(f, N, &report.worst_residual);
      return finish(Termination::kLineSearchFailed,
                    absl::StrFormat("no decrease along the Newton step at iteration %d "
                                    "(residual %.3e, worst node %d; last trial: %s)",
                                    it + 1, norm, WorstNode(f, N, &report.worst_residual), last_trial));
    }
    if (broyden) {
      // The update's secant condition holds for full steps only.
      if (alpha == 1.0) {
        broyden_steps.push_back(dz);
      } else {
        broyden_steps.clear();
      }
    }
    last_step = alpha * dz.lpNorm<Eigen::Infinity>();
    report.damping_history.push_back(alpha);
    report.step_history.push_back(last_step);
    const double previous = norm;
    norm = f.lpNorm<Eigen::Infinity>();
    report.residual_history.push_back(norm);
    report.residual_norm = norm;
    report.worst_node = WorstNode(f, N, &report.worst_residual);
    if (reuse) {
      lu_current = false;
      // Below the tolerance a poor contraction is the integration noise
      // floor (the stagnation test above ends the iteration), not a stale
      // Jacobian.
      const bool converging = norm <= options_.tolerance;
      const double contraction = broyden ? kBroydenContraction : kChordContraction;
      if (!converging && (alpha < 1.0 || norm > contraction * previous)) {
        // Poor contraction: a fresh Jacobian at the new iterate.
        if (absl::Status js = renew_jacobian(it + 1); !js.ok()) {
          return finish(Termination::kIntegratorFailure, std::string(js.message()));
        }
      }
    }
  }
  if (!(norm <= options_.tolerance) && !noise_floor) {
    return finish(Termination::kMaxIterations,
                  absl::StrFormat("residual %.3e > tolerance %.1e after %d iterations (worst node %d)",
                                  norm, options_.tolerance, report.iterations, report.worst_node));
  }
  for (int j = 0; j < n_arcs; ++j) {
    if (!(solution->nodes[j][System::kLambdaEIndex] < 0.0)) {
      return finish(Termination::kInfeasible,
                    absl::StrFormat("lambda_E = %.6g >= 0 at node %d: C_L does not minimize H",
                                    solution->nodes[j][System::kLambdaEIndex], j));
    }
  }
  return finish(Termination::kConverged,
                noise_floor ? absl::StrFormat("converged at the integration noise floor "
                                              "(residual %.3e, tolerance %.1e)",
                                              norm, options_.tolerance)
                : corrected ? absl::StrFormat("converged: last correction (estimated error "
                                              "below %.1e) applied to the iterate of residual "
                                              "%.3e", options_.chord_error_tolerance, norm)
                            : std::string("converged"));
}

template <class System>
absl::Status ShootingSolverT<System>::ChordTrial(const Problem& problem, const Solution& trial,
                                                 double expected_norm, Eigen::VectorXd* f) {
  coarse_trial_ = expected_norm > kCoarseChordResidual;
  absl::Status st = Evaluate(problem, trial, f, nullptr);
  if (coarse_trial_ && st.ok() && f->allFinite() &&
      f->template lpNorm<Eigen::Infinity>() <= kCoarseChordResidual) {
    coarse_trial_ = false;  // too small to trust: at chord_rtol
    st = Evaluate(problem, trial, f, nullptr);
  }
  coarse_trial_ = false;
  return st;
}

template <class System>
absl::StatusOr<double> ShootingSolverT<System>::ResidualNorm(const Problem& problem,
                                                             const Solution& solution) {
  Eigen::VectorXd f;
  if (absl::Status st = Evaluate(problem, solution, &f, nullptr); !st.ok()) return st;
  return f.lpNorm<Eigen::Infinity>();
}

template <class System>
absl::Status ShootingSolverT<System>::ArcTransitions(const Problem& problem,
                                                     const Solution& solution,
                                                     std::vector<Mat>* phis) {
  Eigen::VectorXd f;
  Eigen::MatrixXd jac;
  return Evaluate(problem, solution, &f, &jac, phis);
}

template <class System>
absl::StatusOr<Eigen::MatrixXd> ShootingSolverT<System>::UnknownsSensitivity(
    const Problem& problem, const Solution& solution, const std::vector<Mat>* known_phis) {
  if constexpr (P > 0) {
    return absl::UnimplementedError(
        "unknowns' sensitivity: not implemented for a system with free parameters");
  }
  Eigen::VectorXd f;
  Eigen::MatrixXd jac;
  std::vector<Mat> phis;
  // Only the Jacobian is needed: the arcs of known matrices are taken as
  // converged, so they are not integrated for a residual nobody reads.
  absl::Status st = Evaluate(problem, solution, &f, &jac, &phis, known_phis,
                             /*known_converged=*/true);
  if (!st.ok()) return st;
  const Vec& sc = options_.scale;
  const int size = static_cast<int>(f.size());
  // Scaled F_x0: rows of arc 0 (N continuity rows, or the n terminal rows of
  // a one-arc solution), columns x0 scaled by sc[0..n-1].
  Eigen::MatrixXd fx = Eigen::MatrixXd::Zero(size, n);
  const bool one_arc = solution.arcs() == 1;
  const int rows = one_arc ? n : N;
  for (int r = 0; r < rows; ++r) {
    const int yr = one_arc ? System::kTerminalIndex[r] : r;
    for (int c = 0; c < n; ++c) fx(r, c) = phis[0](yr, c) * sc[c] / sc[yr];
  }
  Eigen::PartialPivLU<Eigen::MatrixXd> lu(jac);
  Eigen::MatrixXd dz = -lu.solve(fx);
  if (!dz.allFinite()) return absl::InternalError("singular shooting Jacobian");
  return dz;
}

template <class System>
absl::StatusOr<typename ShootingSolverT<System>::StateMatrix>
ShootingSolverT<System>::CostateSensitivity(const Problem& problem, const Solution& solution,
                                            const std::vector<Mat>* known_phis) {
  if constexpr (P > 0) {
    return absl::UnimplementedError(
        "costate sensitivity: not implemented for a system with free parameters");
  }
  auto dz = UnknownsSensitivity(problem, solution, known_phis);
  if (!dz.ok()) return dz.status();
  return CostateSensitivityOf(*dz);
}

template <class System>
typename ShootingSolverT<System>::StateMatrix ShootingSolverT<System>::CostateSensitivityOf(
    const Eigen::MatrixXd& dz) const {
  // The first n unknowns are lambda(t_0), scaled by sc[n..N-1].
  const Vec& sc = options_.scale;
  StateMatrix out;
  for (int r = 0; r < n; ++r) {
    for (int c = 0; c < n; ++c) out(r, c) = dz(r, c) * sc[n + r] / sc[c];
  }
  return out;
}

template <class System>
absl::StatusOr<typename ShootingSolverT<System>::Vec> ShootingSolverT<System>::StateAt(
    const Solution& solution, double t_s) {
  const auto& t = solution.node_times_s;
  int j = static_cast<int>(std::upper_bound(t.begin(), t.end(), t_s) - t.begin()) - 1;
  j = std::clamp(j, 0, solution.arcs() - 1);
  if (t_s == t[j]) return solution.nodes[j];
  Vec y;
  absl::Status st = IntegrateArc(t[j], solution.nodes[j], t_s, &y, nullptr, ArcParamsOf(solution));
  if (!st.ok()) return st;
  return y;
}

template <class System>
absl::StatusOr<typename ShootingSolverT<System>::Vec> ShootingSolverT<System>::FinalState(
    const Solution& solution) {
  const int last = solution.arcs() - 1;
  Vec y;
  absl::Status st = IntegrateArc(solution.node_times_s[last], solution.nodes[last],
                                 solution.node_times_s[last + 1], &y, nullptr,
                                 ArcParamsOf(solution));
  if (!st.ok()) return st;
  return y;
}

template <class System>
absl::Status ShootingSolverT<System>::Trajectory(const Solution& solution,
                                                 std::vector<std::pair<double, Vec>>* samples) {
  samples->clear();
  for (int j = 0; j < solution.arcs(); ++j) {
    std::vector<std::pair<double, Eigen::VectorXd>> arc;
    Eigen::VectorXd y0(N + A), y1;
    y0.template head<N>() = solution.nodes[j];
    if constexpr (A > 0) y0.template tail<A>() = ArcParamsOf(solution);
    absl::Status st = integrator_->Integrate(solution.node_times_s[j], y0,
                                             solution.node_times_s[j + 1], &y1, nullptr, nullptr,
                                             &arc);
    if (!st.ok()) return st;
    for (size_t k = (j == 0 ? 0 : 1); k < arc.size(); ++k) {
      samples->emplace_back(arc[k].first, Vec(arc[k].second.template head<N>()));
    }
  }
  return absl::OkStatus();
}

template <class System>
absl::Status Remesh(ShootingSolverT<System>& solver, const std::vector<double>& node_times,
                    typename ShootingSolverT<System>::Solution* solution) {
  typename ShootingSolverT<System>::Solution out;
  if constexpr (ShootingSolverT<System>::P > 0) out.params = solution->params;
  out.node_times_s = node_times;
  out.nodes.resize(node_times.size() - 1);
  for (size_t k = 0; k + 1 < node_times.size(); ++k) {
    auto y = solver.StateAt(*solution, node_times[k]);
    if (!y.ok()) return y.status();
    out.nodes[k] = *y;
  }
  *solution = std::move(out);
  return absl::OkStatus();
}

template class ShootingSolverT<StateEulerSystem>;
template class ShootingSolverT<VariableMassSystem>;
template class ShootingSolverT<ClimbShootingSystem>;
template absl::Status Remesh(ShootingSolverT<StateEulerSystem>&, const std::vector<double>&,
                             ShootingSolutionT<6>*);
template absl::Status Remesh(ShootingSolverT<VariableMassSystem>&, const std::vector<double>&,
                             ShootingSolutionT<8>*);
template absl::Status Remesh(ShootingSolverT<ClimbShootingSystem>&, const std::vector<double>&,
                             ShootingSolverT<ClimbShootingSystem>::Solution*);
// The 3-D system (turning_dynamics.h): instantiated here because the
// template's definitions live in this file.
template class ShootingSolverT<TurningSystem>;
template absl::Status Remesh(ShootingSolverT<TurningSystem>&, const std::vector<double>&,
                             ShootingSolverT<TurningSystem>::Solution*);

}  // namespace gtgen::core
