// Minimum-time climb between two flight states by indirect multiple shooting
// with free final time (Bryson's F-4 problem, data/f4/README.md).
//
// Model: point mass, flat earth, constant g = kGravityFtPerS2, thrust along
// the flight path at full throttle, C_L the control (bounded by +-C_Lmax(M)),
// the aircraft's tables with no Mach or dynamic-pressure fairing. Weight is a
// state (the variable-mass option of report §2.11.1):
//   dh/dt = V sin(gamma),  dV/dt = g (T - D)/W - g sin(gamma),
//   dgamma/dt = (g/V)(L/W - cos(gamma)),  dW/dt = -T/Isp  (0 with constant mass),
// with D = q S (C_D0 + K C_L^2), L = q S C_L. The Hamiltonian is H = lambda^T f
// (cost t_f), minimized by C_L = lambda_gamma / (2 K V lambda_V) (needs
// lambda_V < 0), clamped to the C_L bound. y = (h, V, gamma, W, lambda_h,
// lambda_V, lambda_gamma, lambda_W); dy/dt = (dH*/dlambda, -dH*/dx), and the
// Jacobian comes from the Hessian of the templated H* by nested forward AD.
//
// Boundary conditions: the initial state fixed; h, V, gamma fixed at t_f;
// final weight free (natural condition lambda_W(t_f) = 0); t_f free
// (transversality H(t_f) = -1; H is constant along the solution because the
// system is autonomous, which the result reports as a check).
//
// Terrain: with `terrain_arc`, the path may start with a level run on the
// terrain (h = h0, gamma = 0, L = W cos(0)), left at a free time t_1 with the
// control continuous (C_L(t_1+) equal to the level-flight C_L): the exact
// treatment of the second-order state constraint h >= h0 for a path that
// starts on it, as in the published solutions that bound h >= 0.
//
// Solver: the project's multiple-shooting solver (core/shooting.h) on
// ClimbShootingSystem below, t_f - t_1 and t_1 its free parameters. CVODES
// rtol (default 1e-10) with atol = rtol * scale; Newton stops at a scaled
// residual max-norm <= 1e-9 (and a last scaled step <= 1e-6), or at the
// integration noise floor (the report's message says so). Backtracked
// line-search trials are plain integrations first (ClimbOptions::
// plain_backtracking), as the climb's own Newton had them before.
// The first solve is on 48 arcs from the energy-state guess; other meshes are
// reached by remeshing it, constant weight by continuation in the fuel flow.
#ifndef GTGEN_CORE_CLIMB_H_
#define GTGEN_CORE_CLIMB_H_

#include <array>
#include <limits>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Core>

#include "absl/status/statusor.h"
#include "core/aircraft.h"
#include "core/integrator.h"
#include "core/shooting.h"

namespace gtgen::core {

inline constexpr int kClimbStates = 8;
using ClimbVec = Eigen::Matrix<double, kClimbStates, 1>;
using ClimbMat = Eigen::Matrix<double, kClimbStates, kClimbStates>;

// Layout of y.
enum ClimbIndex : int {
  kClimbAltitude = 0,     // h [ft]
  kClimbSpeed = 1,        // V [ft/s]
  kClimbPathAngle = 2,    // gamma [rad]
  kClimbWeight = 3,       // W [lbf]
  kClimbLambdaH = 4,      // [s/ft]
  kClimbLambdaV = 5,      // [s/(ft/s)]
  kClimbLambdaGamma = 6,  // [s/rad]
  kClimbLambdaW = 7,      // [s/lbf]
};

// Model variants of the published solutions (data/f4/README.md), for the
// first-order estimate of their effect on t_f (ClimbResult::model_effects).
struct ClimbModelVariant {
  // Thrust along the body axis at alpha = C_L / C_Lalpha (T cos(alpha) along
  // the path, T sin(alpha) normal to it) instead of along the path; C_Lalpha
  // = C_Lmax / alpha_max, as the f4 data defines C_Lmax (alpha_max = 20 deg).
  bool body_axis_thrust = false;
  double alpha_max_deg = 20.0;
  // Spherical non-rotating earth: g = mu / r^2 and the V cos(gamma)/r term in
  // gamma' (PSOPT's constants).
  bool spherical_earth = false;
  double mu_ft3_s2 = 0.14076539e17;
  double earth_radius_ft = 20902900.0;
  // h geometric: the atmosphere at the geopotential altitude h R/(R + h)
  // (PSOPT: R = 6369 km).
  bool geometric_altitude = false;
  double atmosphere_radius_ft = 6369000.0 / 0.3048;
};

// The point-mass system of the minimum-time climb. Thread-safe (const).
class ClimbSystem {
 public:
  // `aircraft` must outlive the system; its fairings are not used.
  ClimbSystem(const Aircraft& aircraft, bool variable_mass);

  double Hamiltonian(const ClimbVec& y) const;  // H* = lambda^T f at the optimal C_L
  ClimbVec Rhs(const ClimbVec& y) const;
  void RhsAndJacobian(const ClimbVec& y, ClimbVec* rhs, ClimbMat* jacobian) const;
  double Cl(const ClimbVec& y) const;          // the optimal (clamped) C_L
  ClimbVec ClGradient(const ClimbVec& y) const;           // d C_L / d y
  ClimbVec HamiltonianGradient(const ClimbVec& y) const;  // d H* / d y
  double LevelCl(double altitude_ft, double speed_ft_s, double weight_lbf) const;  // L = W
  // C_L(y) - LevelCl(h, V, W): zero where the optimal control leaves level
  // flight continuously; `gradient` (may be null) receives d/dy.
  double LevelClGap(const ClimbVec& y, ClimbVec* gradient) const;
  double Mach(const ClimbVec& y) const;
  double LoadFactor(const ClimbVec& y) const;  // L / W
  double Thrust(double altitude_ft, double speed_ft_s) const;
  // (h, V, gamma, W)' at y for a given C_L, in the model or a variant of it.
  Eigen::Vector4d Rates(const ClimbVec& y, double cl, const ClimbModelVariant& variant) const;
  // Level run on the terrain: d(V, W)/dt with h, gamma fixed and L = W.
  Eigen::Vector2d LevelRunRhs(double altitude_ft, double speed_ft_s, double weight_lbf) const;
  bool variable_mass() const { return fuel_flow_factor_ != 0.0; }
  // Scales dW/dt (1: the variable-mass model, 0: constant weight); values in
  // between serve the continuation from one to the other.
  void set_fuel_flow_factor(double f) { fuel_flow_factor_ = f; }
  double fuel_flow_factor() const { return fuel_flow_factor_; }
  const Aircraft& aircraft() const { return aircraft_; }

  template <typename T>
  T HamiltonianT(const T* y) const;

 private:
  // Atmosphere, aerodynamic coefficients and thrust at one altitude and speed.
  template <typename T>
  struct Flight {
    T rho, a, mach, q, cd0, k, cl_max, thrust;
  };
  template <typename T>
  Flight<T> FlightAt(const T& altitude_ft, const T& speed_ft_s) const;
  // (h, V, gamma, W)' for a given C_L: the one statement of the dynamics
  // (H, the RHS, the level run and the model variants all use it).
  template <typename T>
  void RatesT(const T* y, const Flight<T>& p, const T& cl, const ClimbModelVariant& variant,
              T* f) const;
  template <typename T>
  T ClT(const T* y, const Flight<T>& p) const;
  template <typename T>
  T LevelClGapT(const T* y) const;
  template <typename T>
  static T ClampCl(const T& cl, const T& cl_max);
  Aircraft aircraft_;  // copy without fairings
  double fuel_flow_factor_;
};

// The minimum-time climb for the shooting solver (core/shooting.h, free
// parameters): the free arc in normalized time tau in [0, 1] (node times are
// tau), t = t_1 + tau T_2, dy/dtau = T_2 f(y) with f = ClimbSystem::Rhs;
// parameters p = (T_2 = t_f - t_1 [s], t_1 [s]), T_2 the arc parameter. The
// free arc starts from x(t_1) = (h_0, V(t_1), gamma_0, W(t_1)) at the end of
// the level run (LevelRun) from x0 = (h_0, V_0, gamma_0, W_0). Terminal rows
// (h, V, gamma)(t_f) = xf[0..2], lambda_W(t_f) = xf[3] = 0, then
//   g_0 = H(t_f) + 1 (transversality, t_f free),
//   g_1 = C_L(t_1+) - level C_L (the switch) with the terrain arc; without
//         it g_1 = t_1, holding t_1 at 0 (and the level run empty).
// Scales: T_2 100 s, t_1 10 s, g_0 1, g_1 0.1 (C_L) or 10 s. Newton keeps
// t_1 >= 0 (its lower bound); T_2 <= 0 fails InitialState.
// `system` must outlive this object, which is not thread-safe (its level-run
// integrator): the shooting solver calls InitialState on its own thread.
class ClimbShootingSystem {
 public:
  static constexpr int kDim = kClimbStates;
  static constexpr int kStates = 4;
  static constexpr int kLambdaEIndex = kClimbLambdaV;  // C_L minimizes H for lambda_V < 0
  static constexpr std::array<int, kStates> kTerminalIndex = {kClimbAltitude, kClimbSpeed,
                                                             kClimbPathAngle, kClimbLambdaW};
  static constexpr int kParams = 2;
  static constexpr int kArcParams = 1;
  enum ParamIndex : int { kFreeArcDuration = 0, kLevelRunDuration = 1 };
  using Params = Eigen::Vector2d;
  using ArcParams = Eigen::Matrix<double, 1, 1>;
  using State = Eigen::Vector4d;  // (h [ft], V [ft/s], gamma [rad], W [lbf])

  // `rtol` and `scale` of the level run's integration (atol = rtol * scale).
  static absl::StatusOr<std::unique_ptr<ClimbShootingSystem>> Create(const ClimbSystem& system,
                                                                     bool terrain_arc, double rtol,
                                                                     const ClimbVec& scale);

  static bool Valid(const ClimbVec& y);  // V > 1 ft/s, W > 0, finite
  double Hamiltonian(const ClimbVec& y) const { return system_.Hamiltonian(y); }
  ClimbVec Rhs(const ClimbVec& y, const ArcParams& p) const;  // T_2 f(y)
  void RhsAndJacobian(const ClimbVec& y, const ArcParams& p, ClimbVec* rhs, ClimbMat* f_y,
                      ClimbVec* f_p) const;
  // x(t_1) and d x(t_1) / d p; INVALID_ARGUMENT if T_2 <= 0.
  absl::Status InitialState(const State& x0, const Params& p, State* x,
                            Eigen::Matrix<double, 4, 2>* dx_dp) const;
  void BoundaryResidual(const ClimbVec& y0, const ClimbVec& yf, const Params& p, Params* g,
                        Eigen::Matrix<double, 2, kDim>* g_y0, Eigen::Matrix<double, 2, kDim>* g_yf,
                        Eigen::Matrix2d* g_p) const;
  Params ParamScale() const { return {kFreeArcScale_s, kLevelRunScale_s}; }
  Params BoundaryScale() const;
  Params ParamLowerBound() const;
  // The level run from x0 for max(t1, 0) s: (V, W)(t_1), and every step if
  // `samples` is given.
  absl::Status LevelRun(const State& x0, double t1_s, Eigen::Vector2d* vw,
                        std::vector<std::pair<double, Eigen::VectorXd>>* samples = nullptr) const;
  bool terrain_arc() const { return terrain_arc_; }
  const ClimbSystem& system() const { return system_; }

 private:
  // Typical magnitudes: the free arc's ~300 s, the level run's ~20 s, and
  // the switch residual's (a C_L difference) 0.1.
  static constexpr double kFreeArcScale_s = 100.0;
  static constexpr double kLevelRunScale_s = 10.0;
  static constexpr double kSwitchScale = 0.1;
  ClimbShootingSystem(const ClimbSystem& system, bool terrain_arc)
      : system_(system), terrain_arc_(terrain_arc) {}
  const ClimbSystem& system_;
  bool terrain_arc_;
  std::unique_ptr<OdeIntegrator> level_;
  mutable double level_altitude_ft_ = 0.0;  // h of the current level run [ft]
};

struct ClimbProblem {
  double initial_altitude_ft = 0.0;
  double initial_speed_ft_s = 424.26;
  double initial_path_angle_rad = 0.0;
  double initial_weight_lbf = 42000.0;
  double final_altitude_ft = 65600.0;
  double final_speed_ft_s = 968.148;
  double final_path_angle_rad = 0.0;
  bool variable_mass = true;
  bool terrain_arc = true;  // allow a level run on the initial altitude (see above)
};

// Bryson's F-4 problem (data/f4/README.md): h 0 -> 65 600 ft, V 424.26 ->
// 968.148 ft/s, gamma 0 -> 0, W0 42 000 lb, final mass free.
ClimbProblem BrysonMinTimeClimb();

struct ClimbOptions {
  int nodes = 48;                // multiple-shooting arcs (the first solve uses 48, then remeshes)
  double rtol = 1e-10;           // CVODES relative tolerance
  double tolerance = 1e-9;       // scaled residual max-norm
  int max_iterations = 60;
  // ShootingOptionsT::plain_backtracking: shorter line-search trials first as
  // plain integrations (the same Newton path; off only for comparison).
  bool plain_backtracking = true;
};

struct ClimbSample {
  double time_s, altitude_ft, speed_ft_s, path_angle_rad, weight_lbf, mach, cl, load_factor,
      hamiltonian;
};

struct ClimbStage {
  std::string name;
  int iterations = 0;
  double residual_norm = 0.0;
  bool converged = false;
  std::string note;  // why it stopped, if not plainly converged
  SolveReport report;  // of the stage's shooting solve
};

struct ClimbResult {
  bool converged = false;
  std::string message;             // termination and, when unconverged, where
  double final_time_s = 0.0;
  double terrain_run_s = 0.0;      // t_1: length of the level run on the terrain (0: none)
  double final_weight_lbf = 0.0;
  // Energy-state minimum time to the final energy (dE/dt = P_s along the
  // P_s-maximizing schedule at W0, the zoom instantaneous): the classical
  // approximation, expected below the point-mass optimum.
  double energy_state_time_s = 0.0;
  double guess_time_s = 0.0;         // t_f of the initial guess (smoothed schedule + zoom)
  int iterations = 0;
  double residual_norm = 0.0;
  std::vector<double> residual_history;
  int worst_residual = -1;         // index into the residual vector of the largest entry
  double hamiltonian_max_deviation = 0.0;  // max |H + 1| over the samples
  double min_altitude_ft = 0.0, max_altitude_ft = 0.0, max_speed_ft_s = 0.0, max_mach = 0.0;
  double min_cl = 0.0, max_cl = 0.0;
  long rhs_evaluations = 0, jacobian_evaluations = 0, integration_steps = 0;
  double wall_s = 0.0;
  std::vector<ClimbStage> stages;  // guess solve, continuation, remesh
  // d t_f / d V(0) [s/(ft/s)] and d t_f / d W(0) [s/lbf]: the costates at t = 0.
  double initial_lambda_speed = 0.0, initial_lambda_weight = 0.0;
  // First-order change of t_f [s] if the model were the named variant.
  std::vector<std::pair<std::string, double>> model_effects;
  std::vector<ClimbSample> path;   // every integration step (and the level run)
  ClimbVec initial_y = ClimbVec::Zero();  // y(t_1+) of the converged free arc
  SolveReport report;              // of the last stage's shooting solve
};

// Solves the problem from the energy-state guess. INVALID_ARGUMENT naming the
// field for a bad problem (non-finite values, V <= 0, W <= 0, no Isp with
// variable mass); a solve that does not converge is returned with
// converged = false and its diagnostics.
absl::StatusOr<ClimbResult> SolveMinTimeClimb(const Aircraft& aircraft, const ClimbProblem& problem,
                                             const ClimbOptions& options = {});

// Largest difference, per scaled Jacobian column (relative to the column's
// max-norm, or absolute below 1), between the analytic shooting Jacobian at
// the initial guess and central differences of the residual. For tests.
absl::StatusOr<double> ClimbShootingJacobianCheck(const Aircraft& aircraft,
                                                  const ClimbProblem& problem,
                                                  const ClimbOptions& options = {});

}  // namespace gtgen::core

#endif  // GTGEN_CORE_CLIMB_H_
