// Built without the service (GTGEN_BUILD_SERVICE=OFF): no service commands.
#include "client/commands.h"

namespace gtgen::client {
std::vector<Command> ServiceCommands() { return {}; }
}  // namespace gtgen::client
