#include "core/exact_gains.h"

#include <algorithm>
#include <cmath>

#include <Eigen/LU>
#include <Eigen/QR>

#include "absl/strings/str_format.h"

namespace gtgen::core {

namespace {

// The n rows of `m` replaced by an orthonormal basis of their span.
template <int n, int N>
Eigen::Matrix<double, n, N> OrthonormalRows(const Eigen::Matrix<double, n, N>& m) {
  Eigen::HouseholderQR<Eigen::Matrix<double, N, n>> qr(m.transpose());
  const Eigen::Matrix<double, N, N> q = qr.householderQ();
  return q.template leftCols<n>().transpose();
}

}  // namespace

template <class System>
absl::StatusOr<std::unique_ptr<NominalGainsT<System>>> NominalGainsT<System>::Create(
    const System& system, Solution solution, const Eigen::Matrix<double, n, 1>& x0,
    std::vector<Mat> transitions, const typename Solver::Options& options) {
  auto solver = Solver::Create(system, options);
  if (!solver.ok()) return solver.status();
  std::unique_ptr<NominalGainsT> out(new NominalGainsT);
  out->solver_ = std::move(*solver);
  solution.nodes[0].template head<n>() = x0;
  out->solution_ = std::move(solution);
  const int arcs = out->solution_.arcs();
  if (transitions.empty()) {
    for (int j = 0; j < arcs; ++j) {
      Vec y1;
      Mat phi;
      if (absl::Status st = out->solver_->IntegrateArc(
              out->solution_.node_times_s[j], out->solution_.nodes[j],
              out->solution_.node_times_s[j + 1], &y1, &phi);
          !st.ok()) {
        return st;
      }
      transitions.push_back(phi);
    }
  }
  if (static_cast<int>(transitions.size()) != arcs) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "nominal gains: %d transition matrices for %d arcs", transitions.size(), arcs));
  }
  // The backward sweep.
  out->node_constraints_.assign(arcs + 1, Constraint::Zero());
  Constraint m = Constraint::Zero();
  for (int r = 0; r < n; ++r) m(r, System::kTerminalIndex[r]) = 1.0;
  out->node_constraints_[arcs] = m;
  for (int j = arcs - 1; j >= 0; --j) {
    m = OrthonormalRows<n, N>(Constraint(m * transitions[j]));
    if (!m.allFinite()) {
      return absl::InternalError(absl::StrFormat("nominal gains: sweep not finite at node %d", j));
    }
    out->node_constraints_[j] = m;
  }
  return out;
}

template <class System>
absl::StatusOr<typename NominalGainsT<System>::Point> NominalGainsT<System>::FromConstraint(
    double t_s, const Vec& y, const Constraint& m) const {
  const StateMatrix m_x = m.template leftCols<n>();
  const StateMatrix m_lambda = m.template rightCols<n>();
  Eigen::FullPivLU<StateMatrix> lu(m_lambda);
  if (!lu.isInvertible()) {
    return absl::InternalError(absl::StrFormat(
        "nominal gains: at t = %.6f s the terminal conditions do not fix lambda (singular "
        "d y(t_f)/d lambda(t) block)",
        t_s));
  }
  Point p;
  p.time_s = t_s;
  p.y = y;
  p.dlambda_dx = -lu.solve(m_x);
  const System& sys = solver_->system();
  p.cl = sys.Cl(y);
  const Vec grad = sys.ClGradient(y);
  const Eigen::Matrix<double, n, 1> dcl_dl = grad.template tail<n>();
  p.dcl_dh_per_ft = grad[kAltitude] + dcl_dl.dot(p.dlambda_dx.col(kAltitude));
  p.dcl_dgamma_per_rad = grad[kPathAngle] + dcl_dl.dot(p.dlambda_dx.col(kPathAngle));
  return p;
}

template <class System>
absl::StatusOr<typename NominalGainsT<System>::Vec> NominalGainsT<System>::StateAt(double t_s) {
  const auto& t = solution_.node_times_s;
  if (!(t_s >= t.front() && t_s < t.back())) {
    return absl::OutOfRangeError(absl::StrFormat(
        "nominal gains: t = %.9g s outside the nominal's [%.9g, %.9g) s", t_s, t.front(),
        t.back()));
  }
  return solver_->StateAt(solution_, t_s);
}

template <class System>
absl::StatusOr<typename NominalGainsT<System>::Point> NominalGainsT<System>::At(double t_s) {
  auto y = StateAt(t_s);
  if (!y.ok()) return y.status();
  const auto& t = solution_.node_times_s;
  const int j = std::clamp(
      static_cast<int>(std::upper_bound(t.begin(), t.end(), t_s) - t.begin()) - 1, 0,
      solution_.arcs() - 1);
  if (t_s == t[j]) return FromConstraint(t_s, *y, node_constraints_[j]);
  Vec y1;
  Mat phi;
  if (absl::Status st = solver_->IntegrateArc(t_s, *y, t[j + 1], &y1, &phi); !st.ok()) return st;
  ++partial_arc_integrations_;
  return FromConstraint(t_s, *y, OrthonormalRows<n, N>(Constraint(node_constraints_[j + 1] * phi)));
}

template class NominalGainsT<StateEulerSystem>;
template class NominalGainsT<VariableMassSystem>;

}  // namespace gtgen::core
