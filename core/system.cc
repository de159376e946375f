#include "core/system.h"

#include "absl/strings/str_format.h"
#include "core/turning_dynamics.h"

namespace gtgen::core {

const char* SystemName(SystemKind kind) {
  switch (kind) {
    case SystemKind::kConstantWeight: return "constant_weight";
    case SystemKind::kVariableMass: return "variable_mass";
    case SystemKind::kTurning: return "turning";
  }
  return "unknown";
}

absl::StatusOr<SystemKind> SystemKindFromName(const std::string& name) {
  for (SystemKind k : {SystemKind::kConstantWeight, SystemKind::kVariableMass, SystemKind::kTurning}) {
    if (name == SystemName(k)) return k;
  }
  return absl::InvalidArgumentError(absl::StrFormat(
      "system: '%s' is not a system (constant_weight, variable_mass, turning)", name.substr(0, 64)));
}

int SystemDimension(SystemKind kind) {
  switch (kind) {
    case SystemKind::kVariableMass: return VariableMassSystem::kDim;
    case SystemKind::kTurning: return TurningSystem::kDim;
    case SystemKind::kConstantWeight: break;
  }
  return StateEulerSystem::kDim;
}

}  // namespace gtgen::core
