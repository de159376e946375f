// The 3-D gain lattice's tasks (issue 16, DESIGN-3D.md "The family of
// reference paths"): one member of the family per lattice point (energy-to-go
// e_i of the nominal's grid point i, heading-to-go psi_j of
// options.heading_to_go_deg), solved in the 3-D system (turning_dynamics.h):
//   x(0)  = (E_i, h*(e_i), gamma*(e_i), chi = -psi_j)   (the start rule below),
//   x(tau) = (E_d, h_d, 0, 0) with tau = t_f - t_i, the nominal's time to go,
// range along the final heading maximized.
//
// Start rule (options.start_rule, problem_options.h StartRule): gamma(0) is
// the symmetric nominal's gamma*(e_i) at every heading; h(0) is
//   symmetric_nominal: h*(e_i), the symmetric table's, at every heading;
//   energy_turn: h*(e_i) + h_ET(e_i, psi_j) - h_ET(e_i, 0), the energy-turn
//     model's altitude (energy_turn.h) at the member's own lambda_E(0),
//     lambda_chi(0), shifted so that heading 0 is the symmetric table: a
//     fixed point of the member's solve, iterated (each re-solve from the
//     last) until h(0) moves by less than kStartRuleToleranceFt.
// The comparison of the two rules in the closed loop is in
// docs/numerical-results.md.
//
// Tasks, per grid point i:
//   - the five symmetric tasks (neighbor_solve.h): the psi = 0 column is the
//     symmetric table, bit for bit;
//   - one kHeadingChain task: the member at psi = 0 (the nominal's tail
//     embedded, chi = lambda_chi = 0), then continued in psi from one lattice
//     heading to the next, each solve started from a prediction along the
//     path (kHeadingFirstStepDeg below); each member
//     with its lift and its exact gains (implicit-function theorem:
//     d(u_v, u_h)/d(h, gamma, psi)). The chain stops at psi_max(e_i): where
//     energy stops rising along the member (energy-to-go is then no longer a
//     running variable; found by bisection to kPsiMaxResolutionDeg) or where
//     the continuation fails (its diagnostics kept); the lattice headings above
//     it are clipped.
//   - after the chain, per member j >= 1: +-delta_h, +-delta_gamma,
//     +-delta_psi solves from the member (the retry ladder of
//     neighbor_solve.h); at j = 0 only +-delta_psi, from the member at
//     psi = 0 and its arc matrices (the symmetric tasks give the rest: at
//     psi = 0 the cross gains are zero by symmetry).
// Thread-safe: reentrant; each solve owns its CVODES memory.
#ifndef GTGEN_CORE_HEADING_LATTICE_H_
#define GTGEN_CORE_HEADING_LATTICE_H_

#include <cstdint>
#include <mutex>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "absl/status/statusor.h"
#include "core/aircraft.h"
#include "core/neighbor_solve.h"
#include "core/problem_options.h"
#include "core/task_results.h"
#include "core/turning_dynamics.h"

namespace gtgen::core {

// Continuation in heading-to-go along a chain [deg]: the first step from a
// member, its growth after a solve within kHeadingEasyIterations Newton
// iterations (or by chord steps), its cap, and the smallest step before the
// chain gives up. The first step is the cap: from the heading-0 member the
// chord steps converge over 15 deg as they do between later members (on the
// default F-4 job 10 % less chain time than a 5 deg first step, whose two
// intermediate members cost a sensitivity integration each; a failed step is
// halved). Each step tries Broyden-updated chord steps from the last
// member's arc matrices first (as a neighbor task does), then damped Newton;
// the chord steps start from the cubic Hermite predictor through the last two
// members and their tangents d z / d psi (the implicit-function theorem on
// each member's arc matrices, ShootingSolverT::UnknownsSensitivity), and stop
// with their last correction applied (ShootingOptions::apply_last_correction).
inline constexpr double kHeadingFirstStepDeg = 15.0;
inline constexpr double kHeadingStepGrowth = 1.5;
inline constexpr double kHeadingMaxStepDeg = 15.0;
inline constexpr double kHeadingMinStepDeg = 1.0 / 16.0;
inline constexpr int kHeadingEasyIterations = 4;
// psi_max(e) is bracketed between the last member whose energy rises and the
// first whose energy falls, and narrowed to this width [deg] (interpolating
// the members' energy falls, safeguarded by bisection: heading_lattice.cc).
inline constexpr double kPsiMaxResolutionDeg = 0.1;
// Energy "stops rising" along a member when E(t), inside the table's
// energy-to-go range, falls below its running maximum by more than this [ft]:
// far above the integration noise of E (rtol 1e-11 times E ~ 1e5 ft: 1e-6
// ft), far below any fall that matters to the table.
inline constexpr double kEnergyFallToleranceFt = 1e-2;
// The energy-turn start rule's fixed point: h(0) converged when a re-solve
// moves it by at most this [ft] (far below the table's 5 ft tolerance in h*,
// above the golden-section tolerance of h_ET, 1e-4 ft), within this many
// solves per heading.
inline constexpr double kStartRuleToleranceFt = 1e-3;
inline constexpr int kStartRuleIterations = 12;

// One member of the family: the centre of lattice point (grid_index,
// heading_index).
struct HeadingMember {
  int heading_index = 0;
  double heading_to_go_deg = 0.0;
  // converged: solved, energy rising along it (a lattice point);
  // clipped: above psi_max at this energy (not a lattice point; `note` says
  // why). Neither: the continuation failed here (`report`, `note`).
  bool converged = false;
  bool clipped = false;
  std::string note;
  SolveReport report;    // of the solve that reached this heading (or failed)
  // h(0) [ft], the start rule's (gamma(0) = gamma*(e)); NaN in a member read
  // from a document written before the start rules: h*(e).
  double start_altitude_ft = 0.0;
  AnySolution solution;  // 8-vector nodes (TurningStateIndex), t = 0 at the start
  double u_v = 0.0;      // the lift vector at t = 0
  double u_h = 0.0;
  // Exact gains d(u_v, u_h)/d(h [ft], gamma [rad], psi [rad]) (rows u_v, u_h).
  Eigen::Matrix<double, 2, 3> exact_lift_gains = Eigen::Matrix<double, 2, 3>::Zero();
  // d y(t_{j+1}) / d y(t_j) of every arc of `solution` (in memory only, not
  // in the documents): the lattice neighbors' first Jacobian when present.
  std::vector<Mat8> arc_transitions;
  double max_energy_fall_ft = 0.0;   // largest fall of E(t) below its running maximum
  double hamiltonian_drift = 0.0;    // max |H - H(0)| / max(1, |H(0)|) along the member
};

// The result of one kHeadingChain task.
struct HeadingChainResult {
  int grid_index = 0;
  std::vector<HeadingMember> members;  // one per lattice heading, in order
  // The largest heading-to-go [deg] at which energy rises along the member
  // (to kPsiMaxResolutionDeg), or the last lattice heading when none is clipped.
  double psi_max_deg = 0.0;
  std::string psi_max_reason;  // empty when nothing is clipped
  int solves = 0;              // shooting solves of the chain (bisection included)
  double wall_s = 0.0;
};

// True for a 3-D job: a heading list other than {0}.
bool IsLatticeJob(const ProblemOptions& options);
// The tasks of a 3-D job that need only the nominal: the symmetric ones and
// the chains.
std::vector<NeighborTask> PlanLatticeTasks(const NominalResult& nominal);
// The tasks a finished chain makes possible: 6 per converged member j >= 1,
// and +-delta_psi from the member at j = 0 when `heading_zero_psi` (a job
// planned before these were solved from the chain's member planned them
// with the nominal, from its tail: TaskPayload's kPlansHeadingZeroPsi).
std::vector<NeighborTask> PlanMemberTasks(const HeadingChainResult& chain,
                                          bool heading_zero_psi = true);

// Solves the chain of grid point `grid_index`. Never fails with a Status for
// non-convergence (that is in the members); INVALID_ARGUMENT for a grid index
// outside the nominal or a nominal of another system than constant weight.
absl::StatusOr<HeadingChainResult> SolveHeadingChain(const Aircraft& aircraft,
                                                     const ProblemOptions& options,
                                                     const NominalResult& nominal,
                                                     int grid_index);

// Members kept by a MemberTransitionCache: every member of the heading chains
// a worker solves before their neighbor tasks are leased (the coordinator
// hands out a job's tasks oldest first, so a worker solves its share of the
// chains first: about 115 members of the default 3-D F-4 job's 227 on each
// of two workers), and the lattice points whose neighbor tasks it has in
// hand (a lease of up to 16 tasks, six per point). About 30 KB each (50 arcs
// of 8x8 doubles and the member's nodes): at most 8 MB.
inline constexpr size_t kMemberTransitionCacheMembers = 256;

// The arc transition matrices of lattice members that arrive without them (a
// member read from a task document: the documents do not carry them), kept
// for the other neighbor tasks of the same lattice point, so that its six
// tasks integrate them once instead of six times; and those of the members of
// the chains this worker solved (SolveTaskPayload), whose tasks then
// integrate none. The matrices are a
// deterministic function of the member (its grid point, heading, start
// altitude, node times and nodes), so a hit returns the very matrices a
// fresh integration gives, bit for bit. One cache serves one job (one
// aircraft, options and nominal): the key is the member alone, compared
// exactly. Thread-safe; holds at most `capacity` members, evicting the least
// recently used.
class MemberTransitionCache {
 public:
  explicit MemberTransitionCache(size_t capacity = kMemberTransitionCacheMembers)
      : capacity_(capacity) {}
  // True and `phis` set if the matrices of `member` at `grid_index` are kept.
  bool Find(const HeadingMember& member, int grid_index, std::vector<Mat8>* phis);
  void Insert(const HeadingMember& member, int grid_index, const std::vector<Mat8>& phis);
  long hits() const;
  long misses() const;

 private:
  struct Entry {
    int grid_index = 0;
    int heading_index = 0;
    double start_altitude_ft = 0.0;
    AnySolution solution;
    std::vector<Mat8> phis;
    uint64_t last_used = 0;
  };
  static bool Matches(const Entry& e, const HeadingMember& member, int grid_index);
  const size_t capacity_;
  mutable std::mutex mu_;
  std::vector<Entry> entries_;  // guarded by mu_
  uint64_t clock_ = 0;          // guarded by mu_: lookups so far
  long hits_ = 0, misses_ = 0;  // guarded by mu_
};

// Solves a +-h, +-gamma or +-psi task of the lattice point (task.grid_index,
// task.heading_index) from its member `centre` (for heading_index 0 without
// one, a task planned with the nominal by an older coordinator: from the
// nominal's tail embedded, by damped Newton). The result's
// system is kTurning, with u_v0, u_h0 and cl0 = |u| at its start. `cache`
// (optional, of this job): where a centre without its arc matrices finds
// them, or leaves them once integrated; the result is the same with or
// without it. The chord steps (solve_options.chord) stop with their last
// correction applied (ShootingOptions::apply_last_correction): one full
// integration of the member's arcs instead of two in most tasks.
NeighborResult SolveLatticeNeighbor(const Aircraft& aircraft, const ProblemOptions& options,
                                    const NominalResult& nominal, const HeadingMember* centre,
                                    const NeighborTask& task,
                                    const NeighborSolveOptions& solve_options = {},
                                    MemberTransitionCache* cache = nullptr);

// Shooting scales of the 3-D solves: the nominal's, chi 1 rad and lambda_chi
// V_d^2 / g [ft/rad] (TurningSystem::Scale).
Vec8 LatticeScale(const DashPoint& dash);

}  // namespace gtgen::core

#endif  // GTGEN_CORE_HEADING_LATTICE_H_
