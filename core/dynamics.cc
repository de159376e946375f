#include "core/dynamics.h"

namespace gtgen::core {

namespace {

// The Hamiltonian system matrix: rhs = [dH/dlambda; -dH/dx].
Vec6 SymplecticGradient(const Vec6& grad) {
  Vec6 rhs;
  rhs.head<3>() = grad.tail<3>();
  rhs.tail<3>() = -grad.head<3>();
  return rhs;
}

}  // namespace

bool StateEulerSystem::Valid(const Vec6& y) {
  return y.allFinite() && y[kEnergy] - y[kAltitude] > 1.0;
}

double StateEulerSystem::Cl(const Vec6& y) const {
  const FlightPoint<double> p = Flight(y[kEnergy], y[kAltitude]);
  return OptimalCl(y.data(), p);
}

double StateEulerSystem::LoadFactor(const Vec6& y) const {
  const FlightPoint<double> p = Flight(y[kEnergy], y[kAltitude]);
  return p.qbar_psf * aircraft_->wing_area_ft2() * OptimalCl(y.data(), p) /
         aircraft_->weight_lbf();
}

Vec6 StateEulerSystem::ClGradient(const Vec6& y) const {
  Ad1 ya[6];
  for (int i = 0; i < 6; ++i) ya[i] = Ad1(y[i], Vec6::Unit(i));
  const FlightPoint<Ad1> p = Flight(ya[kEnergy], ya[kAltitude]);
  const Ad1 cl = OptimalCl(ya, p);
  return cl.derivatives();
}

Vec6 StateEulerSystem::Rhs(const Vec6& y) const {
  Ad1 ya[6];
  for (int i = 0; i < 6; ++i) ya[i] = Ad1(y[i], Vec6::Unit(i));
  const Ad1 h = Hamiltonian(ya);
  return SymplecticGradient(h.derivatives());
}

void StateEulerSystem::RhsAndJacobian(const Vec6& y, Vec6* rhs, Mat6* jacobian) const {
  Ad2 ya[6];
  for (int i = 0; i < 6; ++i) {
    ya[i].value() = Ad1(y[i], Vec6::Unit(i));
    ya[i].derivatives() = Ad1Vec6::Constant(Ad1(0.0, Vec6::Zero()));
    ya[i].derivatives()(i) = Ad1(1.0, Vec6::Zero());
  }
  const Ad2 h = Hamiltonian(ya);
  Vec6 grad;
  Mat6 hess;
  for (int i = 0; i < 6; ++i) {
    grad[i] = h.derivatives()(i).value();
    hess.row(i) = h.derivatives()(i).derivatives().transpose();
  }
  *rhs = SymplecticGradient(grad);
  jacobian->topRows<3>() = hess.bottomRows<3>();
  jacobian->bottomRows<3>() = -hess.topRows<3>();
}

}  // namespace gtgen::core
