#include "core/dynamics.h"

namespace gtgen::core {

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

// Both systems' flows come from their templated Hamiltonians (hamiltonian_flow.h).
Vec6 StateEulerSystem::ClGradient(const Vec6& y) const { return OptimalClGradient(*this, y); }
Vec6 StateEulerSystem::Rhs(const Vec6& y) const { return HamiltonianRhs(*this, y); }
void StateEulerSystem::RhsAndJacobian(const Vec6& y, Vec6* rhs, Mat6* jacobian) const {
  HamiltonianRhsAndJacobian(*this, y, rhs, jacobian);
}
Vec8 VariableMassSystem::ClGradient(const Vec8& y) const { return OptimalClGradient(*this, y); }
Vec8 VariableMassSystem::Rhs(const Vec8& y) const { return HamiltonianRhs(*this, y); }
void VariableMassSystem::RhsAndJacobian(const Vec8& y, Vec8* rhs, Mat8* jacobian) const {
  HamiltonianRhsAndJacobian(*this, y, rhs, jacobian);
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
