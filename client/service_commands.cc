// placeholder, being written
#include "client/commands.h"
namespace gtgen::client {
int RunServiceCommand(const std::string&, const std::vector<std::string>&) { return -1; }
std::string ServiceUsage() { return ""; }
}  // namespace gtgen::client
