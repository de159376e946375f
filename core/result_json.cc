#include "core/result_json.h"

#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>
#include <vector>

#include "absl/strings/str_format.h"
#include "core/neighbor_solve.h"

namespace gtgen::core {

namespace {

nlohmann::json VecToJson(const Eigen::VectorXd& y) {
  return std::vector<double>(y.data(), y.data() + y.size());
}

Eigen::VectorXd VecFromJson(const nlohmann::json& j, int n) {
  if (!j.is_array() || j.size() != static_cast<size_t>(n)) {
    throw std::runtime_error(absl::StrFormat("a state vector has %d components, not %d",
                                             j.is_array() ? static_cast<int>(j.size()) : 0, n));
  }
  Eigen::VectorXd y(n);
  for (int i = 0; i < n; ++i) y[i] = j.at(i).get<double>();
  return y;
}

nlohmann::json MatricesToJson(const std::vector<Eigen::MatrixXd>& ms) {
  nlohmann::json out = nlohmann::json::array();
  for (const auto& m : ms) out.push_back(std::vector<double>(m.data(), m.data() + m.size()));
  return out;  // column-major
}

std::vector<Eigen::MatrixXd> MatricesFromJson(const nlohmann::json& j, int n, int arcs,
                                              const char* field) {
  std::vector<Eigen::MatrixXd> out;
  for (const auto& m : j) {
    const std::vector<double> v = m.get<std::vector<double>>();
    if (v.size() != static_cast<size_t>(n * n)) {
      throw std::runtime_error(absl::StrFormat("%s: a matrix is not %dx%d", field, n, n));
    }
    out.push_back(Eigen::Map<const Eigen::MatrixXd>(v.data(), n, n));
  }
  if (out.size() != static_cast<size_t>(arcs)) {
    throw std::runtime_error(absl::StrFormat("%s: not one matrix per arc of the solution", field));
  }
  return out;
}

// A stored document's termination; one this code does not know reads as
// kMaxIterations (not converged).
Termination StoredTermination(const std::string& name) {
  return TerminationFromName(name).value_or(Termination::kMaxIterations);
}


// The system a document states, or `unstated` (nullopt: none) for one
// written before the field existed. Throws naming the field.
SystemKind StatedSystem(const nlohmann::json& j, std::optional<SystemKind> unstated) {
  if (!j.contains("system")) {
    if (!unstated) throw std::runtime_error("system: not stated (and no system given for it)");
    return *unstated;
  }
  auto kind = SystemKindFromName(j.at("system").get<std::string>());
  if (!kind.ok()) throw std::runtime_error(std::string(kind.status().message()));
  return *kind;
}

}  // namespace

nlohmann::json ToJson(const SolveReport& r) {
  return {{"termination", TerminationName(r.termination)},
          {"message", r.message},
          {"iterations", r.iterations},
          {"residual_norm", r.residual_norm},
          {"residual_history", r.residual_history},
          {"worst_node", r.worst_node},
          {"hamiltonian_drift", r.hamiltonian_drift},
          {"wall_s", r.wall_s},
          {"rhs_evaluations", r.rhs_evaluations},
          {"jacobian_evaluations", r.jacobian_evaluations},
          {"integration_steps", r.integration_steps}};
}

SolveReport SolveReportFromJson(const nlohmann::json& j) {
  SolveReport r;
  r.termination = StoredTermination(j.at("termination").get<std::string>());
  r.message = j.value("message", "");
  r.iterations = j.value("iterations", 0);
  r.residual_norm = j.value("residual_norm", 0.0);
  r.residual_history = j.value("residual_history", std::vector<double>());
  r.worst_node = j.value("worst_node", -1);
  r.hamiltonian_drift = j.value("hamiltonian_drift", 0.0);
  r.wall_s = j.value("wall_s", 0.0);
  r.rhs_evaluations = j.value("rhs_evaluations", 0L);
  r.jacobian_evaluations = j.value("jacobian_evaluations", 0L);
  r.integration_steps = j.value("integration_steps", 0L);
  return r;
}

absl::StatusOr<AnySolution> AnySolutionFromJson(const nlohmann::json& j, int dimension) {
  try {
    AnySolution s;
    s.node_times_s = j.at("node_times_s").get<std::vector<double>>();
    for (const auto& y : j.at("nodes")) {
      if (dimension < 0) dimension = y.is_array() ? static_cast<int>(y.size()) : 0;
      s.nodes.push_back(VecFromJson(y, dimension));
    }
    if (s.node_times_s.size() < 2 || s.nodes.size() + 1 != s.node_times_s.size()) {
      return absl::InvalidArgumentError("solution: node count does not match node times");
    }
    return s;
  } catch (const std::exception& e) {
    return absl::InvalidArgumentError(absl::StrFormat("solution: %s", e.what()));
  }
}

nlohmann::json ToJson(const NominalResult& n) {
  nlohmann::json grid = nlohmann::json::array();
  for (size_t k = 0; k < n.grid.size(); ++k) {
    nlohmann::json g = GridPointToJson(n.grid[k]);
    g["state"] = VecToJson(n.grid_states[k]);
    grid.push_back(g);
  }
  return {{"dash", DashPointToJson(n.dash)},
          {"system", SystemName(n.system)},
          {"variable_mass", n.variable_mass()},  // for readers older than `system`
          {"initial_weight_lbf", n.initial_weight_lbf},
          {"final_weight_lbf", n.final_weight_lbf},
          {"liftoff_energy_ft", n.liftoff_energy_ft},
          {"final_time_s", n.final_time_s},
          {"final_load_factor", n.final_load_factor},
          {"range_ft", n.range_ft},
          {"hamiltonian_drift", n.hamiltonian_drift},
          {"table_end_energy_to_go_ft", n.table_end_energy_to_go_ft},
          {"table_end_reason", n.table_end_reason},
          {"solution", ToJson(n.solution)},
          {"arc_transitions", MatricesToJson(n.arc_transitions)},
          {"grid", grid},
          {"energy_grid", ToJson(n.energy_grid)},
          {"reused_from", n.reused_from},
          {"statistics",
           {{"solves", n.statistics.solves},
            {"newton_iterations", n.statistics.newton_iterations},
            {"wall_s", n.statistics.wall_s}}}};
}

absl::StatusOr<NominalResult> NominalResultFromJson(const nlohmann::json& j) {
  try {
    NominalResult n;
    auto dash = DashPointFromJson(j.at("dash"));
    if (!dash.ok()) return dash.status();
    n.dash = *dash;
    n.liftoff_energy_ft = j.at("liftoff_energy_ft").get<double>();
    n.final_time_s = j.at("final_time_s").get<double>();
    n.final_load_factor = j.at("final_load_factor").get<double>();
    n.range_ft = j.at("range_ft").get<double>();
    n.hamiltonian_drift = j.at("hamiltonian_drift").get<double>();
    n.table_end_energy_to_go_ft = j.at("table_end_energy_to_go_ft").get<double>();
    n.table_end_reason = j.at("table_end_reason").get<std::string>();
    // Written before `system`: its variable_mass flag (absent: before variable
    // mass existed, constant weight).
    n.system = StatedSystem(j, j.value("variable_mass", false) ? SystemKind::kVariableMass
                                                              : SystemKind::kConstantWeight);
    const int dim = SystemDimension(n.system);
    n.initial_weight_lbf = j.value("initial_weight_lbf", 0.0);
    n.final_weight_lbf = j.value("final_weight_lbf", n.initial_weight_lbf);
    if (n.variable_mass() && !(n.initial_weight_lbf > 0.0)) {
      throw std::runtime_error("initial_weight_lbf: must be > 0 with variable_mass");
    }
    auto s = AnySolutionFromJson(j.at("solution"), dim);
    if (!s.ok()) return s.status();
    n.solution = *std::move(s);
    for (const auto& g : j.at("grid")) {
      n.grid.push_back(GridPointFromJsonOrThrow(g));
      n.grid_states.push_back(VecFromJson(g.at("state"), dim));
    }
    if (j.contains("arc_transitions")) {
      n.arc_transitions =
          MatricesFromJson(j.at("arc_transitions"), dim, n.solution.arcs(), "arc_transitions");
    }
    n.reused_from = j.value("reused_from", std::string());
    if (j.contains("energy_grid")) {
      auto eg = EnergyGridReportFromJson(j.at("energy_grid"));
      if (!eg.ok()) return eg.status();
      n.energy_grid = *eg;
    } else {  // written before the error-controlled grid: a fixed grid
      n.energy_grid.points = static_cast<int>(n.grid.size());
    }
    const auto& st = j.at("statistics");
    n.statistics.solves = st.value("solves", 0);
    n.statistics.newton_iterations = st.value("newton_iterations", std::vector<int>());
    n.statistics.wall_s = st.value("wall_s", 0.0);
    return n;
  } catch (const std::exception& e) {
    return absl::InvalidArgumentError(absl::StrFormat("nominal result: %s", e.what()));
  }
}

nlohmann::json ToJson(const NeighborTask& t) {
  nlohmann::json j = {{"grid_index", t.grid_index},
                      {"perturbation", PerturbationName(t.perturbation)}};
  if (t.heading_index != 0) j["heading_index"] = t.heading_index;
  return j;
}

absl::StatusOr<NeighborTask> NeighborTaskFromJson(const nlohmann::json& j) {
  try {
    NeighborTask t;
    t.grid_index = j.at("grid_index").get<int>();
    t.heading_index = j.value("heading_index", 0);
    const std::string p = j.at("perturbation").get<std::string>();
    const std::optional<Perturbation> perturbation = PerturbationFromName(p);
    if (!perturbation) {
      return absl::InvalidArgumentError(absl::StrFormat("task: unknown perturbation '%s'", p));
    }
    t.perturbation = *perturbation;
    return t;
  } catch (const std::exception& e) {
    return absl::InvalidArgumentError(absl::StrFormat("task: %s", e.what()));
  }
}

nlohmann::json ToJson(const NeighborResult& r) {
  nlohmann::json attempts = nlohmann::json::array();
  for (const NeighborAttempt& a : r.attempts) {
    attempts.push_back({{"strategy", a.strategy},
                        {"solves", a.solves},
                        {"fraction_reached", a.fraction_reached},
                        {"report", ToJson(a.report)}});
  }
  nlohmann::json j = {{"task", ToJson(r.task)},
          {"system", SystemName(r.system)},
          {"report", ToJson(r.report)},
          {"attempts", attempts},
          {"solution", ToJson(r.solution)},
          {"cl0", r.cl0},
          {"wall_s", r.wall_s},
          {"exact_dcl_dh_per_ft", r.exact_dcl_dh_per_ft},
          {"exact_dcl_dgamma_per_rad", r.exact_dcl_dgamma_per_rad},
          {"exact_dcl_dw_per_lbf", r.exact_dcl_dw_per_lbf}};
  if (r.system == SystemKind::kTurning) {
    j["u_v0"] = r.u_v0;
    j["u_h0"] = r.u_h0;
  }
  return j;
}

namespace {

constexpr size_t kNotFound = std::string_view::npos;

bool IsJsonSpace(char c) { return c == ' ' || c == '\t' || c == '\n' || c == '\r'; }

size_t SkipSpace(std::string_view s, size_t i) {
  while (i < s.size() && IsJsonSpace(s[i])) ++i;
  return i;
}

// s[i] == '"': the index after the closing quote; kNotFound if unterminated.
size_t SkipString(std::string_view s, size_t i) {
  for (++i; i < s.size(); ++i) {
    if (s[i] == '\\') {
      ++i;  // the escaped character
    } else if (s[i] == '"') {
      return i + 1;
    }
  }
  return kNotFound;
}

// The index after the value starting at s[i]; kNotFound if it does not end.
size_t SkipValue(std::string_view s, size_t i) {
  if (i >= s.size()) return kNotFound;
  if (s[i] == '"') return SkipString(s, i);
  if (s[i] != '{' && s[i] != '[') {
    while (i < s.size() && s[i] != ',' && s[i] != '}' && s[i] != ']' && !IsJsonSpace(s[i])) ++i;
    return i;
  }
  int depth = 0;
  while (i < s.size()) {
    const char c = s[i];
    if (c == '"') {
      i = SkipString(s, i);
      if (i == kNotFound) return kNotFound;
      continue;
    }
    if (c == '{' || c == '[') ++depth;
    if (c == '}' || c == ']') --depth;
    ++i;
    if (depth == 0) return i;
  }
  return kNotFound;
}

absl::StatusOr<NeighborResult> NeighborResultFromJsonImpl(
    const nlohmann::json& j, std::optional<SystemKind> system_if_unstated, bool read_solution);

}  // namespace

std::optional<std::string> WithoutTopLevelMember(std::string_view text, std::string_view key) {
  size_t i = SkipSpace(text, 0);
  if (i >= text.size() || text[i] != '{') return std::nullopt;
  size_t previous_comma = kNotFound;  // before the current member
  i = SkipSpace(text, i + 1);
  while (i < text.size() && text[i] == '"') {
    const size_t key_start = i;
    const size_t key_end = SkipString(text, i);
    if (key_end == kNotFound) return std::nullopt;
    i = SkipSpace(text, key_end);
    if (i >= text.size() || text[i] != ':') return std::nullopt;
    const size_t value_end = SkipValue(text, SkipSpace(text, i + 1));
    if (value_end == kNotFound) return std::nullopt;
    i = SkipSpace(text, value_end);
    const bool last = i >= text.size() || text[i] != ',';
    if (text.substr(key_start + 1, key_end - key_start - 2) == key) {
      // The member and one comma beside it: its following one, or for the
      // last member its preceding one.
      size_t from = key_start, to = last ? value_end : i + 1;
      if (last && previous_comma != kNotFound) from = previous_comma;
      std::string out(text.substr(0, from));
      out.append(text.substr(to));
      return out;
    }
    if (last) return std::nullopt;
    previous_comma = i;
    i = SkipSpace(text, i + 1);
  }
  return std::nullopt;
}

absl::StatusOr<NeighborResult> NeighborResultForReduction(
    std::string_view text, std::optional<SystemKind> system_if_unstated) {
  const std::optional<std::string> rest = WithoutTopLevelMember(text, "solution");
  // Without a top-level `solution` (ConvergedNeighborRecord) the text is read as it is.
  const nlohmann::json j = nlohmann::json::parse(rest ? std::string_view(*rest) : text, nullptr,
                                                 /*allow_exceptions=*/false);
  if (j.is_discarded()) return absl::InvalidArgumentError("neighbor result: not valid JSON");
  if (!j.is_object()) return absl::InvalidArgumentError("neighbor result: not a JSON object");
  return NeighborResultFromJsonImpl(j, system_if_unstated, /*read_solution=*/false);
}

std::string ConvergedNeighborRecord(std::string_view text) {
  std::optional<std::string> without = WithoutTopLevelMember(text, "solution");
  return without ? *std::move(without) : std::string(text);
}

absl::StatusOr<NeighborResult> NeighborResultFromJson(const nlohmann::json& j,
                                                      std::optional<SystemKind> system_if_unstated) {
  return NeighborResultFromJsonImpl(j, system_if_unstated, /*read_solution=*/true);
}

namespace {

absl::StatusOr<NeighborResult> NeighborResultFromJsonImpl(
    const nlohmann::json& j, std::optional<SystemKind> system_if_unstated, bool read_solution) {
  try {
    NeighborResult r;
    auto t = NeighborTaskFromJson(j.at("task"));
    if (!t.ok()) return t.status();
    r.task = *t;
    r.system = StatedSystem(j, system_if_unstated);
    // A 3-D lattice's solves are turning ones in a constant-weight job.
    const bool lattice_solve = system_if_unstated && r.system == SystemKind::kTurning &&
                               *system_if_unstated == SystemKind::kConstantWeight;
    if (system_if_unstated && r.system != *system_if_unstated && !lattice_solve) {
      throw std::runtime_error(absl::StrFormat("system: '%s', but the job's is '%s'",
                                               SystemName(r.system),
                                               SystemName(*system_if_unstated)));
    }
    r.report = SolveReportFromJson(j.at("report"));
    if (j.contains("attempts")) {
      for (const auto& a : j.at("attempts")) {
        NeighborAttempt attempt;
        attempt.strategy = a.at("strategy").get<std::string>();
        attempt.solves = a.value("solves", 1);
        attempt.fraction_reached = a.value("fraction_reached", 0.0);
        attempt.report = SolveReportFromJson(a.at("report"));
        r.attempts.push_back(std::move(attempt));
      }
    } else {
      // Written before the retry ladder: one Newton solve, the report's.
      NeighborAttempt attempt;
      attempt.strategy = kStrategyNewton;
      attempt.solves = 1;
      attempt.fraction_reached = r.report.converged() ? 1.0 : 0.0;
      attempt.report = r.report;
      r.attempts.push_back(std::move(attempt));
    }
    if (read_solution && j.contains("solution")) {
      auto s = AnySolutionFromJson(j.at("solution"), SystemDimension(r.system));
      if (!s.ok()) return s.status();
      r.solution = *std::move(s);
    }
    r.cl0 = j.at("cl0").get<double>();
    r.wall_s = j.value("wall_s", 0.0);
    if (!(r.wall_s >= 0.0) || !std::isfinite(r.wall_s)) {
      return absl::InvalidArgumentError(
          absl::StrFormat("task result: wall_s = %g: must be a finite time >= 0 s", r.wall_s));
    }
    r.exact_dcl_dh_per_ft = j.value("exact_dcl_dh_per_ft", 0.0);
    r.exact_dcl_dgamma_per_rad = j.value("exact_dcl_dgamma_per_rad", 0.0);
    r.exact_dcl_dw_per_lbf = j.value("exact_dcl_dw_per_lbf", 0.0);
    r.u_v0 = j.value("u_v0", 0.0);
    r.u_h0 = j.value("u_h0", 0.0);
    return r;
  } catch (const std::exception& e) {
    return absl::InvalidArgumentError(absl::StrFormat("task result: %s", e.what()));
  }
}

}  // namespace

}  // namespace gtgen::core

namespace gtgen::core {

nlohmann::json ToJson(const HeadingMember& m) {
  nlohmann::json gains = nlohmann::json::array();
  for (int r = 0; r < 2; ++r) {
    gains.push_back({m.exact_lift_gains(r, 0), m.exact_lift_gains(r, 1), m.exact_lift_gains(r, 2)});
  }
  nlohmann::json j = {{"heading_index", m.heading_index},
                      {"heading_to_go_deg", m.heading_to_go_deg},
                      {"converged", m.converged},
                      {"clipped", m.clipped},
                      {"note", m.note},
                      {"report", ToJson(m.report)},
                      {"u_v", m.u_v},
                      {"u_h", m.u_h},
                      {"exact_lift_gains", gains},
                      {"start_altitude_ft", m.start_altitude_ft},
                      {"max_energy_fall_ft", m.max_energy_fall_ft},
                      {"hamiltonian_drift", m.hamiltonian_drift}};
  // Only a converged member's path is needed (its neighbor tasks start from it).
  if (m.converged) j["solution"] = ToJson(m.solution);
  return j;
}

absl::StatusOr<HeadingMember> HeadingMemberFromJson(const nlohmann::json& j) {
  try {
    HeadingMember m;
    m.heading_index = j.at("heading_index").get<int>();
    m.heading_to_go_deg = j.at("heading_to_go_deg").get<double>();
    m.converged = j.at("converged").get<bool>();
    m.clipped = j.at("clipped").get<bool>();
    m.note = j.value("note", std::string());
    m.report = SolveReportFromJson(j.at("report"));
    m.u_v = j.at("u_v").get<double>();
    m.u_h = j.at("u_h").get<double>();
    const auto& g = j.at("exact_lift_gains");
    for (int r = 0; r < 2; ++r) {
      for (int c = 0; c < 3; ++c) m.exact_lift_gains(r, c) = g.at(r).at(c).get<double>();
    }
    // Absent (a document before the start rules): NaN, the nominal's h*(e).
    m.start_altitude_ft = j.value("start_altitude_ft", std::numeric_limits<double>::quiet_NaN());
    m.max_energy_fall_ft = j.value("max_energy_fall_ft", 0.0);
    m.hamiltonian_drift = j.value("hamiltonian_drift", 0.0);
    if (m.converged) {
      auto s = AnySolutionFromJson(j.at("solution"), TurningSystem::kDim);
      if (!s.ok()) return s.status();
      m.solution = *std::move(s);
    }
    return m;
  } catch (const std::exception& e) {
    return absl::InvalidArgumentError(absl::StrFormat("heading member: %s", e.what()));
  }
}

nlohmann::json ToJson(const HeadingChainResult& c) {
  nlohmann::json members = nlohmann::json::array();
  for (const HeadingMember& m : c.members) members.push_back(ToJson(m));
  return {{"task", ToJson(NeighborTask{c.grid_index, Perturbation::kHeadingChain, 0})},
          {"system", SystemName(SystemKind::kTurning)},
          {"grid_index", c.grid_index},
          {"members", members},
          {"psi_max_deg", c.psi_max_deg},
          {"psi_max_reason", c.psi_max_reason},
          {"solves", c.solves},
          {"wall_s", c.wall_s}};
}

absl::StatusOr<HeadingChainResult> HeadingChainResultFromJson(const nlohmann::json& j) {
  try {
    HeadingChainResult c;
    c.grid_index = j.at("grid_index").get<int>();
    for (const auto& m : j.at("members")) {
      auto member = HeadingMemberFromJson(m);
      if (!member.ok()) return member.status();
      c.members.push_back(*std::move(member));
    }
    c.psi_max_deg = j.at("psi_max_deg").get<double>();
    c.psi_max_reason = j.value("psi_max_reason", std::string());
    c.solves = j.value("solves", 0);
    c.wall_s = j.value("wall_s", 0.0);
    return c;
  } catch (const std::exception& e) {
    return absl::InvalidArgumentError(absl::StrFormat("heading chain result: %s", e.what()));
  }
}

bool IsHeadingChainResult(const nlohmann::json& j) {
  return j.is_object() && j.contains("members") && j.contains("psi_max_deg");
}

}  // namespace gtgen::core
