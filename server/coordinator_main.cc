// gtgen-coordinator: thin; the logic is in gtgen::server (service.h).
#include "server/service.h"

int main(int argc, char** argv) { return gtgen::server::CoordinatorMain(argc, argv); }
