// The 3-D gain lattice (heading_lattice.h, gain_lattice.h, table_reduction.h
// ReduceToLatticeTable) on a small F-4 lattice: a fixed grid of 8 energies,
// headings-to-go 0, 5 and 10 deg (psi_max falls below 10 deg in the second
// half of the table there: the lattice is clipped). Checks:
//  - heading 0 is the symmetric table bit for bit, at and between knots;
//  - the 3-D system's own +-h, +-gamma solves at heading 0 reproduce the
//    symmetric ones (the embedding), and the cross gains vanish there;
//  - every member's H is constant; quotients agree with the exact gains;
//  - mirror symmetry of the queries, OUT_OF_RANGE beyond the covered
//    headings, the JSON round trip;
//  - between headings: a member solved at 7.5 deg against the lattice there.
// The suite shares one nominal and one lattice run (ONE_PROCESS).
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <set>

#include <gtest/gtest.h>

#include "core/heading_lattice.h"
#include "core/neighbor_solve.h"
#include "core/nominal_solve.h"
#include "core/result_json.h"
#include "core/run_local.h"
#include "core/task_documents.h"
#include "core/table_reduction.h"

namespace gtgen::core {
namespace {

constexpr int kGridPoints = 8;
const std::vector<double> kHeadings = {0.0, 5.0, 10.0};
// H along a converged member (relative, as turning_family_test.cc).
constexpr double kHamiltonianRelTol = 1e-8;
// The embedding at heading 0: the 3-D solves' lift at the start equals the
// symmetric solves' C_L to this (relative): both converge to the shooting
// tolerance 1e-10 (scaled), and their integrations differ at rtol 1e-11.
constexpr double kEmbeddingClRelTol = 1e-9;
// A gain zero by symmetry at heading 0, against the size of the gains of the
// same perturbation: below this.
constexpr double kSymmetryZeroRelTol = 1e-6;
// +-psi at heading 0 from the chain's member there and from the nominal's
// tail: the same problem, both solved to the shooting tolerance 1e-10
// (scaled), so their lift at the start agrees as the embedding's does.
constexpr double kHeadingZeroStartRelTol = kEmbeddingClRelTol;

struct Fixture {
  Aircraft aircraft;
  ProblemOptions options;
  NominalResult nominal;
  GainTable table;      // 3-D
  GainTable symmetric;  // the same job at heading 0 only
};

const Fixture& F4() {
  static const Fixture* fixture = [] {
    auto* f = new Fixture;
    auto ac = Aircraft::Load("f4");
    EXPECT_TRUE(ac.ok()) << ac.status();
    f->aircraft = *ac;
    f->options.grid_points = kGridPoints;
    f->options.heading_to_go_deg = kHeadings;
    auto nominal = SolveNominal(f->aircraft, f->options, nullptr, 2);
    EXPECT_TRUE(nominal.ok()) << nominal.status();
    f->nominal = *nominal;
    auto table = RunLocal(f->aircraft, f->options, 2);
    EXPECT_TRUE(table.ok()) << table.status();
    f->table = *table;
    ProblemOptions sym = f->options;
    sym.heading_to_go_deg = {0.0};
    auto symmetric = RunLocal(f->aircraft, sym, 2);
    EXPECT_TRUE(symmetric.ok()) << symmetric.status();
    f->symmetric = *symmetric;
    return f;
  }();
  return *fixture;
}

TEST(HeadingLattice, OptionsRefuseBadHeadingLists) {
  ProblemOptions o;
  for (const std::vector<double>& bad :
       std::vector<std::vector<double>>{{5.0, 10.0}, {0.0, 10.0, 10.0}, {0.0, 200.0}, {}}) {
    o.heading_to_go_deg = bad;
    const absl::Status st = ValidateOptions(o);
    EXPECT_EQ(st.code(), absl::StatusCode::kInvalidArgument);
    EXPECT_NE(st.message().find("heading_to_go_deg"), std::string::npos) << st;
  }
  o.heading_to_go_deg = {0.0, 15.0};
  o.variable_mass = true;
  EXPECT_EQ(ValidateOptions(o).code(), absl::StatusCode::kInvalidArgument);
}

TEST(HeadingLattice, StartRuleNamesRoundTripAndBadNamesAreRefused) {
  ProblemOptions o;
  o.heading_to_go_deg = {0.0, 15.0};
  o.start_rule = StartRule::kEnergyTurn;
  auto back = ProblemOptionsFromJson(ToJson(o));
  ASSERT_TRUE(back.ok()) << back.status();
  EXPECT_EQ(back->start_rule, StartRule::kEnergyTurn);
  nlohmann::json j = ToJson(o);
  j["start_rule"] = "energy-turn";
  const absl::Status st = ProblemOptionsFromJson(j).status();
  EXPECT_EQ(st.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(st.message().find("start_rule \"energy-turn\""), std::string::npos) << st;
  // A symmetric job's options document has no start rule (unchanged bytes).
  EXPECT_FALSE(ToJson(ProblemOptions()).contains("start_rule"));
}

TEST(HeadingLattice, HeadingZeroIsTheSymmetricTableBitForBit) {
  const Fixture& f = F4();
  ASSERT_NE(f.table.lattice(), nullptr);
  ASSERT_EQ(f.table.points().size(), f.symmetric.points().size());
  for (size_t i = 0; i < f.table.points().size(); ++i) {
    EXPECT_EQ(f.table.points()[i].cl, f.symmetric.points()[i].cl);
    EXPECT_EQ(f.table.points()[i].dcl_dh_per_ft, f.symmetric.points()[i].dcl_dh_per_ft);
    EXPECT_EQ(f.table.points()[i].dcl_dgamma_per_rad, f.symmetric.points()[i].dcl_dgamma_per_rad);
  }
  // Between knots (the midpoints of the coordinate) and at them.
  const auto& pts = f.symmetric.points();
  for (size_t i = 0; i + 1 < pts.size(); ++i) {
    for (double e : {pts[i].energy_to_go_ft,
                     std::sqrt(pts[i].energy_to_go_ft * pts[i + 1].energy_to_go_ft)}) {
      auto a = f.table.Query(e, 0.0);
      auto b = f.symmetric.Query(e, 0.0);
      ASSERT_TRUE(a.ok() && b.ok()) << a.status() << b.status();
      EXPECT_EQ(a->cl, b->cl);
      EXPECT_EQ(a->h_ft, b->h_ft);
      EXPECT_EQ(a->gamma_rad, b->gamma_rad);
      EXPECT_EQ(a->dcl_dh_per_ft, b->dcl_dh_per_ft);
      EXPECT_EQ(a->dcl_dgamma_per_rad, b->dcl_dgamma_per_rad);
      EXPECT_EQ(a->u_h, 0.0);
      EXPECT_EQ(a->mu_rad, 0.0);
    }
  }
}

TEST(HeadingLattice, TheEmbeddedSystemReproducesTheSymmetricNeighborsAtHeadingZero) {
  const Fixture& f = F4();
  double worst_cl = 0.0, worst_gain = 0.0, worst_bound = 0.0;
  for (int k : {0, kGridPoints / 2}) {
    double cl3[5] = {}, cl2[5] = {};
    for (int p = 0; p < 5; ++p) {
      const NeighborTask task{k, static_cast<Perturbation>(p), 0};
      const NeighborResult sym = SolveNeighbor(f.aircraft, f.options, f.nominal, task);
      ASSERT_TRUE(sym.report.converged()) << DescribeSolve(sym.report);
      cl2[p] = sym.cl0;
      if (p == 0) {
        cl3[p] = f.table.lattice()->points()[k].values[kLatUv];
        continue;
      }
      const NeighborResult turn =
          SolveLatticeNeighbor(f.aircraft, f.options, f.nominal, nullptr, task);
      ASSERT_TRUE(turn.report.converged()) << DescribeSolve(turn.report);
      EXPECT_EQ(turn.u_h0, 0.0);  // the lateral pair stays at rest
      cl3[p] = turn.u_v0;
      worst_cl = std::max(worst_cl, std::abs(cl3[p] - cl2[p]) / std::abs(cl2[p]));
    }
    const double g2 = (cl2[1] - cl2[2]) / (2 * f.options.delta_h_ft);
    const double g3 = (cl3[1] - cl3[2]) / (2 * f.options.delta_h_ft);
    worst_gain = std::max(worst_gain, std::abs(g3 - g2) / std::abs(g2));
    worst_bound = std::max(worst_bound, kEmbeddingClRelTol * std::abs(cl2[0]) /
                                            (f.options.delta_h_ft * std::abs(g2)));
  }
  std::printf("[ embedding ] 3-D +-h, +-gamma solves at heading 0 vs symmetric: C_L within "
              "%.2e (relative), dC_L/dh within %.2e\n", worst_cl, worst_gain);
  EXPECT_LE(worst_cl, kEmbeddingClRelTol);
  // The quotient divides those differences by 2 delta_h: its bound.
  EXPECT_LE(worst_gain, worst_bound);
}

TEST(HeadingLattice, CrossGainsVanishAtHeadingZero) {
  const Fixture& f = F4();
  for (const LatticePoint& p : f.table.lattice()->points()) {
    if (p.heading_index != 0) continue;
    const auto& v = p.values;
    const double lateral = std::abs(v[kLatExactDuhDpsi]);
    ASSERT_GT(lateral, 0.0);
    EXPECT_LE(std::abs(v[kLatExactDuhDh]) * 1000.0, kSymmetryZeroRelTol * lateral)
        << "grid point " << p.grid_index;  // per ft vs per rad: 1000 ft ~ 1 rad of gamma
    EXPECT_LE(std::abs(v[kLatExactDuhDgamma]), kSymmetryZeroRelTol * lateral);
    EXPECT_LE(std::abs(v[kLatExactDuvDpsi]), kSymmetryZeroRelTol * std::abs(v[kLatExactDuvDgamma]));
    EXPECT_LE(std::abs(v[kLatDuvDpsi]), kSymmetryZeroRelTol * std::abs(v[kLatDuvDgamma]));
    EXPECT_EQ(v[kLatDuhDh], 0.0);
    EXPECT_EQ(v[kLatDuhDgamma], 0.0);
  }
}

TEST(HeadingLattice, TheLatticeIsClippedWhereEnergyStopsRisingAndSaysSo) {
  const Fixture& f = F4();
  const nlohmann::json& lat = f.table.metadata().at("lattice");
  const auto psi_max = lat.at("psi_max_deg").get<std::vector<double>>();
  ASSERT_EQ(psi_max.size(), static_cast<size_t>(kGridPoints));
  EXPECT_EQ(psi_max.front(), kHeadings.back());
  EXPECT_LT(psi_max.back(), kHeadings[1]);  // near the dash point even 5 deg is too much
  EXPECT_GT(lat.at("points").at("clipped").get<int>(), 0);
  EXPECT_EQ(lat.at("points").at("failed").get<int>(), 0) << lat.at("failed").dump(1);
  for (const auto& c : lat.at("clipped")) {
    EXPECT_NE(c.at("reason").get<std::string>().find("energy stops rising"), std::string::npos);
  }
  // Beyond the covered heading: OUT_OF_RANGE naming the range.
  const double e = f.table.points().back().energy_to_go_ft;
  auto q = f.table.Query(e, 10.0);
  EXPECT_EQ(q.status().code(), absl::StatusCode::kOutOfRange);
  EXPECT_NE(q.status().message().find("heading_to_go_deg"), std::string::npos);
}

// The recorded psi_max is the lower end of a bracket of at most
// kPsiMaxResolutionDeg: energy rises along the member at psi_max and does not
// at psi_max + kPsiMaxResolutionDeg (chains solved anew to those headings).
TEST(HeadingLattice, PsiMaxIsBracketedToItsResolution) {
  const Fixture& f = F4();
  const auto psi_max =
      f.table.metadata().at("lattice").at("psi_max_deg").get<std::vector<double>>();
  const int k = kGridPoints - 1;
  ASSERT_LT(psi_max[k], kHeadings.back());  // clipped there
  ASSERT_GT(psi_max[k], 0.0);
  for (const auto& [heading, rises] :
       {std::pair{psi_max[k], true}, std::pair{psi_max[k] + kPsiMaxResolutionDeg, false}}) {
    ProblemOptions o = f.options;
    o.heading_to_go_deg = {0.0, heading};
    auto chain = SolveHeadingChain(f.aircraft, o, f.nominal, k);
    ASSERT_TRUE(chain.ok()) << chain.status();
    ASSERT_EQ(chain->members.size(), 2u);
    EXPECT_EQ(chain->members[1].converged, rises) << heading << " deg: " << chain->members[1].note;
    EXPECT_EQ(chain->members[1].clipped, !rises) << heading << " deg: " << chain->members[1].note;
  }
}

TEST(HeadingLattice, QuotientsAgreeWithTheExactGains) {
  const Fixture& f = F4();
  const nlohmann::json& agreement = f.table.metadata().at("lattice").at("agreement");
  std::printf("[ agreement ] %s\n", agreement.dump().c_str());
  // The issue's criteria at 90 % of the points: 4 digits between the
  // one-sided quotients of each perturbation; 6 digits between central
  // quotients and exact gains for each direct gain (du_v/dh, du_v/dgamma,
  // du_h/dpsi) and du_h/dh, and for each perturbation's gain vector. The
  // cross gains du_h/dgamma and du_v/dpsi, zero at heading 0 and small at
  // 5 deg, are judged by the gain vector (DESIGN-3D.md): their own relative
  // digits are printed above and reported, not asserted.
  for (const char* name :
       {"quotients_4_digits_h", "quotients_4_digits_gamma", "quotients_4_digits_psi",
        "exact_6_digits_du_v_dh_per_ft", "exact_6_digits_du_v_dgamma_per_rad",
        "exact_6_digits_du_h_dpsi_per_rad", "exact_6_digits_du_h_dh_per_ft",
        "exact_6_digits_of_gain_vector_h", "exact_6_digits_of_gain_vector_gamma",
        "exact_6_digits_of_gain_vector_psi"}) {
    ASSERT_TRUE(agreement.contains(name)) << name;
    EXPECT_GT(agreement.at(name).at("points").get<int>(), 0) << name;
    EXPECT_GE(agreement.at(name).at("fraction").get<double>(), 0.9) << name;
  }
}

TEST(HeadingLattice, QueriesAreMirrorSymmetric) {
  const Fixture& f = F4();
  const double e = f.table.points()[1].energy_to_go_ft * 0.9;
  auto plus = f.table.Query(e, 7.0);
  auto minus = f.table.Query(e, -7.0);
  ASSERT_TRUE(plus.ok() && minus.ok()) << plus.status() << minus.status();
  EXPECT_EQ(minus->cl, plus->cl);
  EXPECT_EQ(minus->mu_rad, -plus->mu_rad);
  EXPECT_EQ(minus->u_h, -plus->u_h);
  EXPECT_EQ(minus->dcl_dh_per_ft, plus->dcl_dh_per_ft);
  EXPECT_EQ(minus->dmu_dh_rad_per_ft, -plus->dmu_dh_rad_per_ft);
  EXPECT_EQ(minus->dmu_dpsi_rad_per_rad, plus->dmu_dpsi_rad_per_rad);
  EXPECT_EQ(minus->dcl_dpsi_per_rad, -plus->dcl_dpsi_per_rad);
  EXPECT_GT(plus->mu_rad, 0.0);  // psi > 0: the final heading to the right, bank right
}

TEST(HeadingLattice, MembersKeepTheirHamiltonian) {
  const Fixture& f = F4();
  // Every converged member of the lattice (recorded by the reduction) ...
  EXPECT_LE(f.table.metadata().at("lattice").at("max_hamiltonian_drift").get<double>(),
            kHamiltonianRelTol);
  // ... and members solved here again.
  for (int k : {0, 2}) {
    auto chain = SolveHeadingChain(f.aircraft, f.options, f.nominal, k);
    ASSERT_TRUE(chain.ok()) << chain.status();
    for (const HeadingMember& m : chain->members) {
      if (!m.converged) continue;
      EXPECT_LE(m.hamiltonian_drift, kHamiltonianRelTol) << k << " " << m.heading_to_go_deg;
    }
  }
}

// The heading-0 member is the symmetric tail solved again by chord steps
// and embedded (SolveHeadingChain's SolveHeadingZero): its lateral states
// are exactly zero, its 3-D residual meets the shooting tolerance, and its
// lift is the symmetric nominal's C_L at the grid point.
TEST(HeadingLattice, TheHeadingZeroMemberIsTheSymmetricTailEmbedded) {
  const Fixture& f = F4();
  for (int k : {0, kGridPoints / 2, kGridPoints - 1}) {
    auto chain = SolveHeadingChain(f.aircraft, f.options, f.nominal, k);
    ASSERT_TRUE(chain.ok()) << chain.status();
    const HeadingMember& m = chain->members.at(0);
    ASSERT_TRUE(m.converged) << k << ": " << m.note;
    EXPECT_NE(m.report.message.find("symmetric tail"), std::string::npos) << m.report.message;
    EXPECT_LE(m.report.residual_norm, ShootingSolverT<TurningSystem>::Options().tolerance) << k;
    const auto solution = ToFixedSolution<TurningSystem::kDim>(m.solution);
    for (const Vec8& y : solution.nodes) {
      EXPECT_EQ(y[kTurnHeading], 0.0) << k;
      EXPECT_EQ(y[kTurnLambdaChi], 0.0) << k;
    }
    EXPECT_EQ(m.u_h, 0.0) << k;
    const double cl = f.symmetric.points().at(k).cl;
    EXPECT_NEAR(m.u_v, cl, kEmbeddingClRelTol * std::abs(cl)) << k;
  }
}

TEST(HeadingLattice, BetweenHeadingsTheLatticeMatchesASolvedMember) {
  const Fixture& f = F4();
  ProblemOptions o = f.options;
  o.heading_to_go_deg = {0.0, 7.5};
  const int k = 1;
  auto chain = SolveHeadingChain(f.aircraft, o, f.nominal, k);
  ASSERT_TRUE(chain.ok()) << chain.status();
  const HeadingMember& m = chain->members[1];
  ASSERT_TRUE(m.converged) << m.note;
  auto q = f.table.Query(f.nominal.grid[k].energy_to_go_ft, 7.5);
  ASSERT_TRUE(q.ok()) << q.status();
  const double du_v = std::abs(q->u_v - m.u_v), du_h = std::abs(q->u_h - m.u_h);
  const double dgain = std::abs(q->values.values[kLatExactDuhDpsi] - m.exact_lift_gains(1, 2)) /
                       std::abs(m.exact_lift_gains(1, 2));
  std::printf("[ between headings ] 7.5 deg at energy-to-go %.6g ft: u_v %.6f (lattice) vs %.6f "
              "(solved), u_h %.6f vs %.6f; exact du_h/dpsi off by %.2e (relative)\n",
              f.nominal.grid[k].energy_to_go_ft, q->u_v, m.u_v, q->u_h, m.u_h, dgain);
  // The table tolerance of C_L (problem_options.h) applied to each lift component.
  EXPECT_LE(du_v, f.options.table_tolerance.cl);
  EXPECT_LE(du_h, f.options.table_tolerance.cl);
}

TEST(HeadingLattice, TheCsvHasOneRowPerLatticePointWithItsFields) {
  const Fixture& f = F4();
  const std::string csv = f.table.ToCsv();
  std::vector<std::string> lines;
  size_t start = 0;
  for (size_t end; (end = csv.find('\n', start)) != std::string::npos; start = end + 1) {
    lines.push_back(csv.substr(start, end - start));
  }
  size_t header = 0;
  while (header < lines.size() && lines[header].rfind("#", 0) == 0) ++header;
  ASSERT_LT(header, lines.size());
  EXPECT_EQ(lines.size() - header - 1, f.table.lattice()->points().size());
  for (const char* column : {"heading_to_go_deg", "u_h", "mu_rad", "dmu_dpsi_rad_per_rad",
                             "agreement_digits_psi"}) {
    EXPECT_NE(lines[header].find(column), std::string::npos) << column;
  }
}

TEST(HeadingLattice, TheTableDocumentRoundTrips) {
  const Fixture& f = F4();
  auto back = GainTable::FromJson(f.table.ToJson());
  ASSERT_TRUE(back.ok()) << back.status();
  ASSERT_NE(back->lattice(), nullptr);
  EXPECT_EQ(back->ToJson().dump(), f.table.ToJson().dump());
  const double e = f.table.points()[2].energy_to_go_ft * 1.1;
  auto a = f.table.Query(e, 3.0);
  auto b = back->Query(e, 3.0);
  ASSERT_TRUE(a.ok() && b.ok());
  EXPECT_EQ(a->u_v, b->u_v);
  EXPECT_EQ(a->dmu_dpsi_rad_per_rad, b->dmu_dpsi_rad_per_rad);
  const nlohmann::json g = f.table.ToJson().at("gains").back();
  for (const char* k : {"heading_to_go_deg", "u_v", "u_h", "mu_rad", "dcl_dpsi_per_rad",
                        "dmu_dh_rad_per_ft", "dmu_dgamma_rad_per_rad", "dmu_dpsi_rad_per_rad",
                        "exact_dcl_dpsi_per_rad", "exact_dmu_dh_rad_per_ft",
                        "agreement_digits_psi", "agreement_digits_h", "agreement_digits_gamma"}) {
    EXPECT_TRUE(g.contains(k)) << k;
  }
}

// A result document without its timings (which differ run to run).
nlohmann::json WithoutTimes(nlohmann::json j) {
  if (j.is_object()) {
    j.erase("wall_s");
    for (auto& [key, value] : j.items()) value = WithoutTimes(value);
  } else if (j.is_array()) {
    for (auto& value : j) value = WithoutTimes(value);
  }
  return j;
}

// The chain of grid point 1 (members at 5 and 10 deg).
const HeadingChainResult& Chain1() {
  static const HeadingChainResult* chain = [] {
    const Fixture& f = F4();
    auto c = SolveHeadingChain(f.aircraft, f.options, f.nominal, 1);
    EXPECT_TRUE(c.ok()) << c.status();
    return new HeadingChainResult(c.ok() ? *c : HeadingChainResult{});
  }();
  return *chain;
}

// The worker's path: each neighbor task's payload carries its member without
// the arc matrices. With the cache, a lattice point's six tasks integrate them
// once (one miss, five hits) and every result is the same as without it.
TEST(HeadingLattice, TheMemberCacheIntegratesEachMemberOnceAndChangesNoResult) {
  const Fixture& f = F4();
  const HeadingChainResult* chain = &Chain1();
  const auto payloads =
      PayloadsAfterChain(*chain, TaskPayload({1, Perturbation::kHeadingChain, 0}));
  ASSERT_GE(payloads.size(), 8u) << "grid point 1 should have a member above heading 0";
  MemberTransitionCache cache;
  std::set<int> members;
  for (const auto& [task, payload] : payloads) {
    auto plain = SolveTaskPayload(f.aircraft, f.options, f.nominal, payload);
    auto cached = SolveTaskPayload(f.aircraft, f.options, f.nominal, payload, &cache);
    ASSERT_TRUE(plain.ok() && cached.ok());
    EXPECT_EQ(WithoutTimes(*plain).dump(), WithoutTimes(*cached).dump())
        << PerturbationName(task.perturbation) << " at heading index " << task.heading_index;
    members.insert(task.heading_index);
  }
  EXPECT_EQ(cache.misses(), static_cast<long>(members.size()));
  EXPECT_EQ(cache.hits(), static_cast<long>(payloads.size() - members.size()));
  // A member one ulp away at one node is another member: not found.
  HeadingMember moved = chain->members[1];
  std::vector<Mat8> phis;
  ASSERT_TRUE(cache.Find(moved, 1, &phis));
  EXPECT_EQ(static_cast<int>(phis.size()), moved.solution.arcs());
  moved.solution.nodes[2][kTurnAltitude] =
      std::nextafter(moved.solution.nodes[2][kTurnAltitude], 1e30);
  EXPECT_FALSE(cache.Find(moved, 1, &phis));
  EXPECT_FALSE(cache.Find(chain->members[1], 2, &phis)) << "another grid point";
}

// A worker that solved a chain keeps its members' matrices: the neighbor tasks
// of those members, whose documents went through the coordinator (the chain's
// result document read back, each member written into its tasks' payloads),
// find them all, and their results are those of tasks that integrate them.
TEST(HeadingLattice, AChainTaskLeavesItsMembersInTheCache) {
  const Fixture& f = F4();
  MemberTransitionCache cache;
  const nlohmann::json chain_payload = TaskPayload({1, Perturbation::kHeadingChain, 0});
  auto chain_json = SolveTaskPayload(f.aircraft, f.options, f.nominal, chain_payload, &cache);
  ASSERT_TRUE(chain_json.ok()) << chain_json.status();
  auto chain = HeadingChainResultFromJson(nlohmann::json::parse(chain_json->dump()));
  ASSERT_TRUE(chain.ok()) << chain.status();
  const auto payloads = PayloadsAfterChain(*chain, chain_payload);
  ASSERT_GE(payloads.size(), 8u) << "grid point 1 should have a member above heading 0";
  for (const auto& [task, payload] : payloads) {
    const nlohmann::json sent = nlohmann::json::parse(payload.dump());
    auto plain = SolveTaskPayload(f.aircraft, f.options, f.nominal, sent);
    auto cached = SolveTaskPayload(f.aircraft, f.options, f.nominal, sent, &cache);
    ASSERT_TRUE(plain.ok() && cached.ok());
    EXPECT_EQ(WithoutTimes(*plain).dump(), WithoutTimes(*cached).dump())
        << PerturbationName(task.perturbation) << " at heading index " << task.heading_index;
  }
  EXPECT_EQ(cache.misses(), 0);
  EXPECT_EQ(cache.hits(), static_cast<long>(payloads.size()));
}

// +-psi at heading 0 follow the chain, from its member there (and its arc
// matrices: chord steps); a job planned before that has them with the
// nominal, from its tail (its chain payloads lack kPlansHeadingZeroPsi), and
// its chains plan them not again. Both starts reach the same solution: the
// member at heading 0 is the embedded tail re-converged in the 8-D system.
TEST(HeadingLattice, HeadingZeroPsiTasksFollowTheChainUnlessPlannedWithTheNominal) {
  const Fixture& f = F4();
  for (const NeighborTask& t : PlanLatticeTasks(f.nominal)) {
    EXPECT_TRUE(t.perturbation != Perturbation::kPlusPsi &&
                t.perturbation != Perturbation::kMinusPsi)
        << "planned with the nominal: " << PerturbationName(t.perturbation) << " at grid index "
        << t.grid_index;
  }
  const HeadingChainResult& chain = Chain1();
  const NeighborTask chain_task{1, Perturbation::kHeadingChain, 0};
  const auto payloads = PayloadsAfterChain(chain, TaskPayload(chain_task));
  const auto older = PayloadsAfterChain(chain, ToJson(chain_task));
  ASSERT_EQ(payloads.size(), older.size() + 2);
  for (const auto& [task, payload] : older) EXPECT_GT(task.heading_index, 0);
  for (const Perturbation p : {Perturbation::kPlusPsi, Perturbation::kMinusPsi}) {
    const auto it = std::find_if(payloads.begin(), payloads.end(), [&](const auto& tp) {
      return tp.first.heading_index == 0 && tp.first.perturbation == p;
    });
    ASSERT_NE(it, payloads.end()) << PerturbationName(p);
    ASSERT_TRUE(it->second.contains("centre"));
    auto from_member = SolveTaskPayload(f.aircraft, f.options, f.nominal, it->second);
    auto from_tail = SolveTaskPayload(f.aircraft, f.options, f.nominal, ToJson(it->first));
    ASSERT_TRUE(from_member.ok() && from_tail.ok());
    auto a = NeighborResultFromJson(*from_member, SystemKind::kConstantWeight),
         b = NeighborResultFromJson(*from_tail, SystemKind::kConstantWeight);
    ASSERT_TRUE(a.ok() && b.ok());
    ASSERT_TRUE(a->report.converged()) << DescribeSolve(a->report);
    ASSERT_TRUE(b->report.converged()) << DescribeSolve(b->report);
    EXPECT_EQ(a->attempts.front().strategy, "chord");
    std::printf("[ heading 0 ] %s from the member vs the nominal's tail: u_v %.17g vs %.17g, "
                "u_h %.17g vs %.17g\n", PerturbationName(p), a->u_v0, b->u_v0, a->u_h0, b->u_h0);
    EXPECT_NEAR(a->u_v0, b->u_v0, kHeadingZeroStartRelTol * std::abs(b->u_v0));
    EXPECT_NEAR(a->u_h0, b->u_h0, kHeadingZeroStartRelTol * std::abs(b->u_h0));
  }
}

// The least recently used member goes first when the cache is full.
TEST(HeadingLattice, TheMemberCacheEvictsTheLeastRecentlyUsed) {
  const HeadingChainResult* chain = &Chain1();
  ASSERT_GE(chain->members.size(), 2u);
  MemberTransitionCache cache(2);
  const HeadingMember& m = chain->members[1];
  const std::vector<Mat8> phis(m.solution.arcs(), Mat8::Identity());
  std::vector<Mat8> found;
  cache.Insert(m, 0, phis);
  cache.Insert(m, 1, phis);
  ASSERT_TRUE(cache.Find(m, 0, &found));  // grid 0 used last: grid 1 is evicted next
  cache.Insert(m, 2, phis);
  EXPECT_TRUE(cache.Find(m, 0, &found));
  EXPECT_FALSE(cache.Find(m, 1, &found));
  EXPECT_TRUE(cache.Find(m, 2, &found));
}

}  // namespace
}  // namespace gtgen::core
