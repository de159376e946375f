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

bool VariableMassSystem::Valid(const Vec8& y) {
  return y.allFinite() && y[kMassEnergy] - y[kMassAltitude] > 1.0 && y[kMassWeight] > 0.0;
}

double VariableMassSystem::WeightRate(const Vec8& y) const {
  const FlightPoint<double> p = base_.Flight(y[kMassEnergy], y[kMassAltitude]);
  return -fuel_flow_factor_ * p.thrust_lbf / aircraft().specific_impulse_s();
}

double VariableMassSystem::Cl(const Vec8& y) const {
  const FlightPoint<double> p = base_.Flight(y[kMassEnergy], y[kMassAltitude]);
  return OptimalCl(y.data(), p);
}

double VariableMassSystem::LoadFactor(const Vec8& y) const {
  const FlightPoint<double> p = base_.Flight(y[kMassEnergy], y[kMassAltitude]);
  return p.qbar_psf * aircraft().wing_area_ft2() * OptimalCl(y.data(), p) / y[kMassWeight];
}

Vec8 VariableMassSystem::ClGradient(const Vec8& y) const {
  Ad1x8 ya[8];
  for (int i = 0; i < 8; ++i) ya[i] = Ad1x8(y[i], Vec8::Unit(i));
  const FlightPoint<Ad1x8> p = base_.Flight(ya[kMassEnergy], ya[kMassAltitude]);
  return OptimalCl(ya, p).derivatives();
}

Vec8 VariableMassSystem::Rhs(const Vec8& y) const {
  Ad1x8 ya[8];
  for (int i = 0; i < 8; ++i) ya[i] = Ad1x8(y[i], Vec8::Unit(i));
  const Vec8 grad = Hamiltonian(ya).derivatives();
  Vec8 rhs;
  rhs.head<4>() = grad.tail<4>();
  rhs.tail<4>() = -grad.head<4>();
  return rhs;
}

void VariableMassSystem::RhsAndJacobian(const Vec8& y, Vec8* rhs, Mat8* jacobian) const {
  Ad2x8 ya[8];
  for (int i = 0; i < 8; ++i) {
    ya[i].value() = Ad1x8(y[i], Vec8::Unit(i));
    ya[i].derivatives() = Ad1x8Vec8::Constant(Ad1x8(0.0, Vec8::Zero()));
    ya[i].derivatives()(i) = Ad1x8(1.0, Vec8::Zero());
  }
  const Ad2x8 h = Hamiltonian(ya);
  Vec8 grad;
  Mat8 hess;
  for (int i = 0; i < 8; ++i) {
    grad[i] = h.derivatives()(i).value();
    hess.row(i) = h.derivatives()(i).derivatives().transpose();
  }
  rhs->head<4>() = grad.tail<4>();
  rhs->tail<4>() = -grad.head<4>();
  jacobian->topRows<4>() = hess.bottomRows<4>();
  jacobian->bottomRows<4>() = -hess.topRows<4>();
}

Vec6 VariableMassSystem::ConstantWeightPart(const Vec8& y) {
  Vec6 out;
  out << y[kMassEnergy], y[kMassAltitude], y[kMassPathAngle], y[kMassLambdaE], y[kMassLambdaH],
      y[kMassLambdaGamma];
  return out;
}

Vec8 VariableMassSystem::WithWeight(const Vec6& y, double weight_lbf, double lambda_w) {
  Vec8 out;
  out << y[kEnergy], y[kAltitude], y[kPathAngle], weight_lbf, y[kLambdaE], y[kLambdaH],
      y[kLambdaGamma], lambda_w;
  return out;
}

}  // namespace gtgen::core
